"""What a run is made of while it runs, and what it returns: the runner's data (mission/runner.py)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aerohumanoid.behaviors.base import Behavior, Outcome
from aerohumanoid.mission.report import StepRecord
from aerohumanoid.mission.steps import Step

__all__ = ["Frame", "MachineModel", "RunResult"]


@dataclass(eq=False)
class Frame:
    """An active step (the leaf, or a sequence around it)."""

    step: Step
    start: float
    """s, robot time it was entered, moved on by the time spent paused."""
    attempt: int = 1
    behavior: Behavior | None = None
    pending: tuple[Outcome, str] | None = None
    """How ``start`` ended the step (it failed on entry): applied once, at the next tick."""


@dataclass
class RunResult:
    """How a run ended, and what it left."""

    outcome: str
    """'succeeded', 'failed' or 'aborted'."""
    report: dict[str, Any]
    log_path: Path | None = None
    report_path: Path | None = None
    steps: list[StepRecord] = field(default_factory=list)
    output_error: str | None = None
    """Why the log or the report could not (all) be written; the run's exit code is then 1."""


class MachineModel:
    """The object whose ``state`` the transitions machine sets."""

    state: str
