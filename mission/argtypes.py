"""argparse ``type`` functions the commands share: an option's value checked where it is parsed, so a
bad one is argparse's one-line usage error (exit 2), never a traceback later."""

from __future__ import annotations

import argparse
from collections.abc import Callable


def whole_number(lo: int, hi: int | None = None, rule: str = "") -> Callable[[str], int]:
    """A whole number from ``lo`` to ``hi`` (inclusive; None: no top); ``rule`` says the range in the
    error (default: "must be at least LO" or "must be between LO and HI")."""
    said = rule or (f"must be at least {lo}" if hi is None else f"must be between {lo} and {hi}")

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
        if value < lo or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"{said}, got {value}")
        return value

    return parse
