"""What a run needs to be run again, kept in its report, and ``mission run --replay REPORT``
(docs/missions.md, "Running a run again").

Every ``mission run`` report has a ``run`` section: the seed, the ``--set`` overrides, the mission
file as given and as an absolute path, and the file's SHA-256. ``--replay`` reads it back and runs
the same mission file with the same seed and overrides, in simulation, to new outputs: the same log
to the last bit while neither the mission file nor the code has changed. A mission file that has
changed since is run as it is now, after a warning that says so.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from aerohumanoid.mission.argtypes import SEED_MAX

SECTION = "run"


def file_sha256(path: str | Path) -> str | None:
    """The file's SHA-256 in hex, None if it cannot be read."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


class RunArgs:
    """An observer that adds the ``run`` section to the report before it is written (and recorded)."""

    def __init__(self, file: str, seed: int, sets: Sequence[str], robot: str | None) -> None:
        self.section: dict[str, Any] = {
            "seed": seed, "set": list(sets), "file": file, "file_absolute": str(Path(file).resolve()),
            "file_sha256": file_sha256(file), "robot": robot,
        }

    def on_end(self, report: dict[str, Any]) -> None:
        report[SECTION] = self.section


REPORT_MAX_BYTES = 64 << 20
"""The largest report --replay reads: a report holds every step's record and message, so a long run's
is larger than a mission file may be (1 MiB), but not without bound."""


def _err(message: str) -> None:
    print(f"mission: error: {message}", file=sys.stderr)


def apply(args: argparse.Namespace) -> int | None:
    """Fill ``args`` (file, seed, set) from the report of ``args.replay``; an exit code (2) after saying
    why it cannot be done, else None."""
    from aerohumanoid.mission.checkutil import read_text
    from aerohumanoid.mission.errors import MissionInvalid

    path = Path(args.replay)
    if args.file is not None or args.set or args.seed is not None:
        _err("--replay takes the mission file, --seed and --set from the report: give none of them")
        return 2
    try:
        report = json.loads(read_text(path, "a run's report is a JSON file", REPORT_MAX_BYTES))
    except MissionInvalid as e:
        print(e, file=sys.stderr)
        return 2
    except json.JSONDecodeError as e:
        print(f"{path}:{e.lineno}:{e.colno}: error: not a JSON report: {e.msg}", file=sys.stderr)
        return 2
    except (RecursionError, ValueError) as e:  # nested too deep, an integer of thousands of digits
        _err(f"{path}: not a run's report ({type(e).__name__}: {str(e)[:120]})")
        return 2
    run = report.get(SECTION) if isinstance(report, dict) else None
    if not isinstance(run, dict):
        _err(f"{path} has no '{SECTION}' section with the seed and overrides (a report of an older version, "
             "or not a run's report)")
        return 2
    seed, sets = run.get("seed"), run.get("set")
    if type(seed) is not int or not 0 <= seed <= SEED_MAX:
        _err(f"{path}: '{SECTION}.seed' must be a whole number from 0 to 2**32 - 1 (got {seed!r:.40})")
        return 2
    if not isinstance(sets, list) or not all(isinstance(x, str) for x in sets):
        _err(f"{path}: '{SECTION}.set' must be a list of KEY=VALUE texts (got {sets!r:.60})")
        return 2
    named = [f for f in (run.get("file"), run.get("file_absolute")) if isinstance(f, str) and f]
    file = next((f for f in named if Path(f).is_file()), None)
    if file is None:
        there = next((f for f in named if Path(f).exists()), None)
        why = f"{there} is not a regular file" if there else f"is gone: {' ('.join(named) + ')' * (len(named) > 1)}"
        _err(f"the mission file of {path} {why}" if named else f"{path}: '{SECTION}' names no mission file")
        return 2
    if file_sha256(file) != run.get("file_sha256"):
        print(f"mission: warning: {file} has changed since the run of {path}: replaying it as it is now",
              file=sys.stderr)
    if run.get("robot") and not getattr(args, "robot", None):
        print(f"mission: note: the run of {path} was on the robot ({run['robot']}); this replay runs in "
              "simulation", file=sys.stderr)
    args.file, args.seed, args.set = file, run["seed"], [str(s) for s in run["set"]]
    return None
