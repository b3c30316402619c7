"""Shared fixtures."""

from __future__ import annotations

import pytest

from aerohumanoid.behaviors.base import Args, Behavior
from aerohumanoid.behaviors.registry import BEHAVIORS


class HopArgs(Args):
    height: float = 0.1


class Hop(Behavior):
    """A behaviour the language knows but the version does not run (the state every new one starts in)."""

    name = "hop"
    Args = HopArgs
    summary = "Jump on both feet."
    implemented = False
    issue = "a future issue"


@pytest.fixture
def pending_behavior(monkeypatch: pytest.MonkeyPatch) -> type[Behavior]:
    """Registers ``hop``, a known but not implemented behaviour, for the test's duration."""
    monkeypatch.setitem(BEHAVIORS, "hop", Hop)
    return Hop
