"""argparse ``type`` functions the commands share: an option's value checked where it is parsed, so a
bad one is argparse's one-line usage error (exit 2), never a traceback later."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

SEED_MAX = 2**32 - 1
"""The largest seed of a run (numpy's seeds are 32-bit here): `--seed`, a scenario's, a replayed report's."""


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


def real_number(lo: float, hi: float | None, rule: str) -> Callable[[str], float]:
    """A finite number from ``lo`` to ``hi`` (inclusive; None: no top); ``rule`` says the range in the
    error."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not (math.isfinite(value) and value >= lo and (hi is None or value <= hi)):
            raise argparse.ArgumentTypeError(f"{rule}, got {text}")
        return value

    return parse


seed = whole_number(0, SEED_MAX, rule="must be between 0 and 2**32 - 1")
"""``--seed`` of every command that takes one."""


def path_text(text: str) -> str:
    """A path option's value: refused when empty (``-o=``), which had meant the current folder (a sweep
    writing its table over a results.csv there) or nothing at all (``--junit=`` ignored)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("the path is empty")
    return text


def parse_args(parser: argparse.ArgumentParser, argv: list[str]) -> argparse.Namespace:
    """``parser.parse_args``, but an optional positional after an option is taken: argparse fills one
    (``nargs="?"``) with nothing when an option follows the positionals before it, so that ``mission ctl
    status --json hover`` left 'hover' unrecognised. A command names such a positional with
    ``set_defaults(late_positional=NAME)``."""
    args, extra = parser.parse_known_args(argv)
    late = getattr(args, "late_positional", None)
    if extra and late and getattr(args, late, None) is None and len(extra) == 1 and not extra[0].startswith("-"):
        setattr(args, late, extra.pop())
    if extra:
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    return args
