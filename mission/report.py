"""The run's JSON report: what the runner records of each step, and in what state it left the robot.

Fields are described in docs/missions.md ("Log and report").
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from aerohumanoid.control.types import FlightMode, FlightSetpoint

STANDING_FORCE = 2.0
"""N, heel force above which a foot counts as loaded when the report says where the robot was left."""


@dataclass
class StepRecord:
    """One attempt of one step, as the report lists it (times in s of robot time)."""

    name: str
    behavior: str
    start: float
    end: float
    outcome: str
    message: str = ""
    attempt: int = 1

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "behavior": self.behavior, "start": round(self.start, 6),
                "end": round(self.end, 6), "outcome": self.outcome, "message": self.message,
                "attempt": self.attempt}


def robot_left(robot: Any) -> dict[str, Any]:
    """Where the run left the robot: mode, on its feet or not, rotors commanded or off, position."""
    try:
        s = robot.state()
        setpoint = robot.setpoint
    except Exception as e:  # the link or simulation is gone: say so rather than guess
        return {"known": False, "why": f"{type(e).__name__}: {e}"}
    left, right = (float(f) for f in s.foot_forces)
    on_feet = left > STANDING_FORCE and right > STANDING_FORCE
    rotors = setpoint.mode is not FlightMode.OFF
    return {"known": True, "mode": s.mode.value, "on_feet": on_feet, "rotors": "on" if rotors else "off",
            "thrust": round(float(np.sum(s.thrusts)), 3), "position": [round(float(v), 4) for v in s.position],
            "foot_forces": [round(left, 3), round(right, 3)]}


def leave_safe(robot: Any, outcome: str) -> dict[str, Any]:
    """Cut the rotors of a robot a failed or aborted run left standing on its feet; where it is left."""
    left = robot_left(robot)
    if left.get("known") and left["on_feet"] and left["rotors"] == "on" and outcome != "succeeded":
        try:
            robot.set_flight(FlightSetpoint(mode=FlightMode.OFF))
            robot.step()
            left = robot_left(robot)
            left["rotors_cut_by_runner"] = True
        except Exception as e:
            left["rotors_cut_error"] = f"{type(e).__name__}: {e}"
    return left


def describe_left(left: dict[str, Any]) -> str:
    """One line for the console."""
    if not left.get("known"):
        return f"robot state unknown ({left.get('why')})"
    where = "standing on its feet" if left["on_feet"] else f"not on its feet ({left['mode']} mode)"
    return (f"robot left {where}, rotors {left['rotors']} ({left['thrust']:.1f} N), at "
            f"[{', '.join(f'{v:.2f}' for v in left['position'])}] m")


def write_report(path: Path, report: dict[str, Any]) -> str | None:
    """Write ``report`` to ``path`` atomically (:func:`write_whole`); the error, or None."""
    e = write_whole(path, json.dumps(report, indent=2, default=_json_default) + "\n")
    return None if e is None else f"writing the report {path} failed: {e.strerror or e}"


def write_whole(path: Path, data: str | bytes) -> OSError | None:
    """Write ``data`` (text: UTF-8) to ``path`` whole or not at all (a temporary file beside it, then a
    rename: a full disk, a kill or a failing writer never leaves half a file where a reader looks); the
    error, or None. A device or pipe is written directly, and so is a path that cannot be renamed onto
    (a bind mount)."""
    raw = data.encode("utf-8") if isinstance(data, str) else data
    if path.exists() and not path.is_file():  # a device or pipe: never replace it by a file
        try:
            path.write_bytes(raw)
        except OSError as e:
            return e
        return None
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_bytes(raw)
        os.replace(tmp, path)
    except OSError as e:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
        # the rename may be impossible where the file itself is writable (a device, a bind mount)
        try:
            path.write_bytes(raw)
        except OSError:
            return e
    return None


def _json_default(o: Any) -> Any:
    if hasattr(o, "tolist"):
        return o.tolist()
    if hasattr(o, "value"):
        return o.value
    return str(o)
