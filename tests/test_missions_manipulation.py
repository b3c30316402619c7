"""The manipulation missions end to end in PyBullet (headless), judged on what physically happened:
the plate on the wall at the marker, face-on; the box carried with the robot; the robot landed upright
on its feet; and the failure paths (marker absent, object out of reach, no wall)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rich.console import Console
from scenario import assert_standing, col

from aerohumanoid.mission.compiler import compile_mission
from aerohumanoid.mission.language import load_mission
from aerohumanoid.mission.runner import Runner
from aerohumanoid.perception import load_calibration
from aerohumanoid.worlds.world import create

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
GOAL = 0.03
"""m, plate centre to marker centre (the paper reached < 0.15 m)."""
FACE_ON = math.radians(3.0)
"""rad, the plate's face within this of the wall's."""

pytestmark = pytest.mark.scenario


def _run(name: str, tmp_path: Path, seed: int, **sets: Any) -> tuple[dict, list[dict[str, str]], dict[str, Any]]:
    """(report, log rows, truth at the end) of a mission run with ``--set`` style overrides."""
    mission = load_mission(MISSIONS / f"{name}.yaml", {k: str(v).lower() if isinstance(v, bool) else str(v)
                                                       for k, v in sets.items()})
    compiled = compile_mission(mission)
    robot = create(mission.world, mission.world_params, mission.robot, seed=seed, camera=load_calibration())
    report_path, log_path = tmp_path / f"{name}.json", tmp_path / f"{name}.csv"
    try:
        Runner(compiled, robot, log_path=log_path, report_path=report_path, console=Console(quiet=True)).run()
        truth: dict[str, Any] = {"holding": robot.state().holding, "weight": robot.params.weight,
                                 "objects": {n: o.true_pose() for n, o in robot.world_objects.items()}}
        adhesive = robot.scene.get("adhesive")
        truth["bonded"] = adhesive is not None and adhesive.bond is not None
        if adhesive is not None:
            truth["face"] = adhesive.face()
    finally:
        robot.close()
    with open(log_path, newline="") as f:
        rows = list(csv.DictReader(f))
    return json.loads(report_path.read_text()), rows, truth


def _assert_standing(rows: list[dict[str, str]], weight: float) -> None:
    """Standing on the feet at the end (scenario.assert_standing), the weight possibly with the plate."""
    assert_standing(rows, weight, min_share=0.15, weight_tol=0.1, z_tol=0.015)


def _step(report: dict, name: str) -> dict:
    return next(s for s in report["steps"] if s["name"] == name)


@pytest.mark.parametrize("marker,seed", [((1.5, 0.0, 1.2), 2), ((1.9, 0.3, 0.9), 5)])
def test_place_on_wall_attaches_the_plate_at_the_marker(tmp_path: Path, marker, seed) -> None:
    x, y, z = marker
    report, rows, truth = _run("place_on_wall", tmp_path, seed, marker_x=x, marker_y=y, marker_z=z)
    assert report["outcome"] == "succeeded", report
    assert [s["name"] for s in report["steps"]] == ["pick_0", "takeoff", "place", "home", "land"]
    # the plate is on the wall, bonded where it was pressed, face-on, at the marker
    assert truth["bonded"]
    assert truth["holding"] is None
    centre, normal = truth["face"]
    err = float(np.linalg.norm(centre - np.array(marker)))
    assert err < GOAL, err
    assert math.acos(min(1.0, float(normal @ [1.0, 0.0, 0.0]))) < FACE_ON
    # the robot's own figure (its mocap of the plate, its camera's marker) agrees within the sensors' errors
    assert abs(report["metrics"]["placement_error"] - err) < 0.015
    assert report["metrics"]["placement_pitch_error"] < math.radians(3)
    # the camera saw it: contact came from a push towards the marker, and the robot went home and landed
    place = [r for r in rows if r["state"].startswith("place/")]
    assert {r["state"] for r in place} >= {f"place/{p}" for p in
                                           ("search", "approach", "push", "hold", "release", "back_away")}
    hold = [r for r in place if r["state"] == "place/hold"]
    assert len(hold) >= 290  # 3 s of pressing
    assert np.all(col(hold, "true_contact_left", "true_contact_right") == 0)  # in the air while pressing
    _assert_standing(rows, truth["weight"])
    assert np.linalg.norm(col(rows[-1:], "x", "y")[0]) < 0.1  # home


def test_marker_absent_search_times_out_and_lands_still_holding(tmp_path: Path) -> None:
    report, rows, truth = _run("place_on_wall", tmp_path, 3, wall_marker=3)
    assert report["outcome"] == "failed"
    place = _step(report, "place")
    assert place["outcome"] == "failed" and "not seen" in place["message"]
    assert place["end"] - place["start"] < 25  # a bounded search: one turn at 20°/s
    assert not truth["bonded"]
    assert truth["holding"] == "plate"
    plate = truth["objects"]["plate"]
    assert plate[2, 3] > 0.2  # held up in the hands, not dropped
    assert rows[-1]["holding"] == "plate"
    _assert_standing(rows, truth["weight"])


def test_wall_missing_push_never_stalls_backs_away_and_lands(tmp_path: Path) -> None:
    report, rows, truth = _run("place_on_wall", tmp_path, 4, wall=False)
    assert report["outcome"] == "failed"
    place = _step(report, "place")
    assert place["outcome"] == "failed" and "no contact" in place["message"]
    states = [r["state"] for r in rows]
    assert "place/push" in states and "place/back_away" in states and "place/hold" not in states
    # it backed away from where the wall should have been before landing
    back = col([r for r in rows if r["state"] == "place/back_away"], "x")[:, 0]
    assert back[-1] < back[0] - 0.25
    assert truth["holding"] == "plate" and not truth["bonded"]
    _assert_standing(rows, truth["weight"])


def test_plate_out_of_reach_pick_fails_before_lifting(tmp_path: Path) -> None:
    report, rows, truth = _run("place_on_wall", tmp_path, 6, plate_x=0.45)
    assert report["outcome"] == "failed"
    pick = _step(report, "pick_0")
    assert pick["outcome"] == "failed" and "out of reach" in pick["message"]
    assert "takeoff" not in [s["name"] for s in report["steps"]]  # straight to the fallback
    plate = truth["objects"]["plate"]
    np.testing.assert_allclose(plate[:3, 3], [0.45, 0.0, 0.189], atol=0.002)  # untouched
    assert truth["holding"] is None
    assert all(r["flight_mode"] == "off" for r in rows)  # never took off
    feet = col(rows[-50:], "true_contact_left", "true_contact_right")
    assert feet.min() > 0.15 * truth["weight"]


def test_transport_carries_the_box_on_wheels_and_stands(tmp_path: Path) -> None:
    report, rows, truth = _run("transport", tmp_path, 1)
    assert report["outcome"] == "succeeded", report
    assert [s["name"] for s in report["steps"]] == ["pick_0", "to_wheels", "turn", "forward", "to_feet"]
    box = truth["objects"]["box"]
    assert truth["holding"] == "box"
    # the robot turned 90° and drove 1 m: the box went with it, held in front, off the floor
    end = col(rows[-1:], "x", "y", "yaw")[0]
    assert np.linalg.norm(end[:2] - [0.0, 1.0]) < 0.1
    assert abs(math.degrees(end[2]) - 90) < 8
    ahead = box[:2, 3] - end[:2]
    assert np.linalg.norm(box[:2, 3] - [0.19, 0.0]) > 1.0  # it travelled
    assert 0.12 < float(ahead @ [math.cos(end[2]), math.sin(end[2])]) < 0.25  # in front of the robot
    assert box[2, 3] > 0.11 + 0.02  # lifted clear of the floor (standing centre 0.11 m)
    wheels = [r for r in rows if r["mode"] == "wheel"]
    assert wheels and all(r["holding"] == "box" for r in wheels)
    assert np.all(col(wheels, "box_z")[:, 0] > 0.11 + 0.005)  # carried, never dragged
    _assert_standing(rows, truth["weight"])
