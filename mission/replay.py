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


def _err(message: str) -> None:
    print(f"mission: error: {message}", file=sys.stderr)


def apply(args: argparse.Namespace) -> int | None:
    """Fill ``args`` (file, seed, set) from the report of ``args.replay``; an exit code (2) after saying
    why it cannot be done, else None."""
    path = Path(args.replay)
    if args.file is not None or args.set or args.seed is not None:
        _err("--replay takes the mission file, --seed and --set from the report: give none of them")
        return 2
    try:
        report = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        _err(f"cannot read the report {path}: {getattr(e, 'strerror', None) or e}")
        return 2
    except json.JSONDecodeError as e:
        print(f"{path}:{e.lineno}:{e.colno}: error: not a JSON report: {e.msg}", file=sys.stderr)
        return 2
    run = report.get(SECTION) if isinstance(report, dict) else None
    if not isinstance(run, dict) or not isinstance(run.get("seed"), int) or not isinstance(run.get("set"), list):
        _err(f"{path} has no '{SECTION}' section with the seed and overrides (a report of an older version, "
             "or not a run's report)")
        return 2
    file = next((f for f in (run.get("file"), run.get("file_absolute")) if isinstance(f, str) and Path(f).is_file()),
                None)
    if file is None:
        _err(f"the mission file of {path} is gone: {run.get('file')} ({run.get('file_absolute')})")
        return 2
    if file_sha256(file) != run.get("file_sha256"):
        print(f"mission: warning: {file} has changed since the run of {path}: replaying it as it is now",
              file=sys.stderr)
    if run.get("robot") and not getattr(args, "robot", None):
        print(f"mission: note: the run of {path} was on the robot ({run['robot']}); this replay runs in "
              "simulation", file=sys.stderr)
    args.file, args.seed, args.set = file, run["seed"], [str(s) for s in run["set"]]
    return None
