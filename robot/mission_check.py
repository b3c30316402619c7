"""What a mission asks of the real robot that its robot file does not allow, said before anything is
reached (docs/robot.md, "The robot file"): a point outside the geofence, an object motion capture does
not track, numbers of the simulated robot that the real one does not have."""

from __future__ import annotations

from typing import Any

from aerohumanoid.mission.errors import MissionError
from aerohumanoid.mission.steps import Mission
from aerohumanoid.robot.config import RobotFile

ROBOT_OVERRIDES = frozenset({"payload_mass"})
"""The mission ``robot:`` overrides that hold on the real robot: what it carries. The rest (masses,
thrust, rates, gains, noise) are the simulated robot's numbers; the runner would plan with values
the real robot's hardware and firmware do not have."""


def _paths(d: dict[str, Any], prefix: str = "") -> list[str]:
    out = []
    for k, v in d.items():
        out += _paths(v, f"{prefix}{k}.") if isinstance(v, dict) and v else [f"{prefix}{k}"]
    return out


def mission_robot_errors(cfg: RobotFile, mission: Mission) -> list[MissionError]:
    """Each of the mission's asks the robot file ``cfg`` refuses, at its place in the mission file."""
    fence = cfg.safety.geofence
    lo, hi = fence.min, fence.max
    where = f"{cfg.file} safety.geofence {list(lo)}..{list(hi)}"
    out = []
    if extra := [p for p in _paths(mission.robot_overrides) if p.split(".")[0] not in ROBOT_OVERRIDES]:
        out.append(MissionError(f"robot: {', '.join(extra)} of the simulated robot; the real one does not take "
                                f"them (with --robot only {', '.join(sorted(ROBOT_OVERRIDES))} holds)",
                                mission.file, *mission.robot_at))

    for step in mission.walk():
        a = step.args
        if a is None:
            continue
        problem = None
        if step.key == "fly" and not fence.contains(a.to):
            problem = f"fly: {list(a.to)} is outside the geofence ({where})"
        elif step.key == "transform" and a.to == "air" and not lo[2] <= a.height <= hi[2]:
            problem = f"transform: a takeoff to {a.height:g} m is outside the geofence's heights ({where})"
        elif step.key == "drive" and a.to is not None and not fence.contains(a.to):
            problem = f"drive: {list(a.to)} is outside the geofence ({where})"
        elif step.key == "pick" and a.object not in cfg.mocap.objects:
            known = ", ".join(sorted(cfg.mocap.objects)) or "none"
            problem = f"pick: motion capture tracks no object '{a.object}' ({cfg.file} mocap.objects: {known})"
        if problem:
            out.append(MissionError(problem, mission.file, step.line, step.col))
    return out
