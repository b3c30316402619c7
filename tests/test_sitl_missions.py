"""Missions over the wire: `mission run --robot` against `mission sitl` in another process, judged on the
SITL's ground truth (docs/robot.md). Real time: each takes as long as the mission does."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from scenario import MISSIONS, STAND_Z, WEIGHT
from sitl_helpers import Watcher, column, hover_mission, place_mission, sitl

from aerohumanoid.mission.cli import main

pytestmark = pytest.mark.sitl


def _standing(rows: list[dict[str, str]]) -> None:
    last = rows[-50:]
    assert all(r["armed"] == "0" for r in last[-20:])  # disarmed at the end
    feet = column(last, "contact_left", "contact_right")
    assert feet.sum(axis=1).mean() == pytest.approx(WEIGHT, rel=0.1)
    assert np.abs(column(last, "roll", "pitch")).max() < 0.1
    assert np.abs(column(last, "z") - STAND_Z).max() < 0.02


def _longest_hover(rows: list[dict[str, str]], height: float, tol: float = 0.05) -> list[dict[str, str]]:
    """The longest run of ticks with the true CoG frame within ``tol`` m of (0, 0, height)."""
    best, start = (0, 0), 0
    for i, r in enumerate(rows):
        ok = r["flight"] == "pose" and np.linalg.norm([float(r["x"]), float(r["y"]), float(r["z"]) - height]) < tol
        if not ok:
            start = i + 1
        elif i + 1 - start > best[1] - best[0]:
            best = (start, i + 1)
    return rows[best[0]:best[1]]


def test_hover_over_the_wire(tmp_path):
    with sitl(tmp_path) as s:
        report = tmp_path / "r.json"
        link = yaml.safe_load(s.profile.read_text())["flight_unit"]["link"]
        gcs = Watcher(link)  # a ground station watching the same flight, from its own address
        try:
            rc = main(["run", str(hover_mission(tmp_path)), "--robot", str(s.profile), "--report", str(report),
                       "--log", str(tmp_path / "r.csv")])
        finally:
            gcs.close()
        time.sleep(0.5)
    r = json.loads(report.read_text())
    assert rc == 0, r
    assert r["messages"][0]["message"].startswith("armed")  # after the setups, before the first step
    rates = gcs.rates()
    assert rates["HEARTBEAT"] >= 0.9 and rates["ATTITUDE"] >= 50 and rates["LOCAL_POSITION_NED"] >= 50, rates
    link = r["link"]
    assert link["ticks"] > 1000 and link["period_p50"] == pytest.approx(0.01, abs=0.002)
    rows = s.rows()
    hover = _longest_hover(rows, 1.0)
    assert len(hover) >= 450  # 4.5 s of the 5 s hover within 5 cm of the target, in the simulated world
    xyz = column(hover, "x", "y", "z")
    assert np.sqrt(np.mean((xyz - [0.0, 0.0, 1.0]) ** 2, axis=0)).max() < 0.02
    _standing(rows)
    assert s.summary()["rejected"] == 0


def test_walk_over_the_wire(tmp_path):
    with sitl(tmp_path) as s:
        rc = main(["run", str(MISSIONS / "walk.yaml"), "--robot", str(s.profile), "--report", str(tmp_path / "r.json"),
                   "--log", str(tmp_path / "r.csv")])
        time.sleep(0.5)
    assert rc == 0
    rows = s.rows()
    x = column(rows, "x")
    assert x[-1] - x[0] > 0.15  # walked forward (the mission asks 0.3 m; in-process it covers > 0.25 m)
    _standing(rows)


MARKER = (1.0, 0.0, 1.2)
"""m, the wall's marker in the place test: the shipped wall's 1.5 m nearer by 0.5 m (in-process the place
step then takes 14 s of robot time, not 18.5; the robot lands 0.2 m beyond the plate's stand)."""


def test_place_on_wall_over_the_wire(tmp_path):
    """Pick, take off, find the marker through the SITL's MJPEG camera (real renders, OpenCV detection),
    press the plate on the wall, land; judged on the SITL's truth. The robot file asks for the servos
    to be freed at the end: they are, once the unit has disarmed on the ground. The wall stands at
    MARKER's x, nearer than the shipped 1.5 m: the flight to it is real time the test waits."""
    with sitl(tmp_path, "--camera-fps", "3", "--world-param", f"marker.position={list(MARKER)}", world="wall") as s:
        doc = yaml.safe_load(s.profile.read_text())
        doc["servos"]["at_end"] = "free"
        robot = tmp_path / "robot-free.yaml"
        robot.write_text(yaml.safe_dump(doc))
        report = tmp_path / "r.json"
        rc = main(["run", str(place_mission(tmp_path)), "--robot", str(robot), "--report", str(report),
                   "--log", str(tmp_path / "r.csv")])
        time.sleep(0.5)
    r = json.loads(report.read_text())
    assert rc == 0, (r.get("error"), r.get("camera"), r.get("link"))
    assert r["camera"]["used"] >= 6 and r["camera"]["stale"] == 0  # it looked through the stream
    summary = s.summary()
    plate = summary["objects"]["plate"]
    face = np.array(plate["position"]) + np.array(plate["x_axis"]) * plate["size"][0] / 2
    marker = np.array(MARKER)
    assert plate["on_wall"]  # the adhesive took it: pressed face-on
    assert np.linalg.norm(face[1:] - marker[1:]) < 0.03  # where the marker is (in-process: 3-6 mm)
    assert abs(face[0] - marker[0]) < 0.01  # on the wall's face
    _standing(s.rows())
    events = {text: t for t, text in summary["events"]}
    held, freed = (next(t for t, e in summary["servo_events"] if e == k) for k in ("held", "free"))
    assert held < events["armed"] and freed > max(t for t, e in summary["events"] if e.startswith("disarmed"))
    assert summary["servo_commands_dropped"] == 0


def test_world_params_set_the_sitls_world(tmp_path, capsys):
    """``--world-param KEY=VALUE`` gives the SITL's world the parameters a mission's ``world_params:``
    would (the place test above moves the wall with it); a bad one exits 2 before anything starts."""
    for bad, said in [("marker.position=[1.0, 0.0]", "marker.position.2: Field required"),
                      ("marker.colour=red", "marker.colour: Extra inputs are not permitted"),
                      ("marker.id={a: 1}", "give a scalar or a list, not a mapping"),
                      ("marker", "--world-param takes KEY=VALUE"),
                      ("plate.size=[2.5, 0.14, 0.06]", "plate.size.0: Input should be less than or equal to 2")]:
        assert main(["sitl", "--world", "wall", "--world-param", bad, "--duration", "0"]) == 2
        assert said in capsys.readouterr().err
    truth = tmp_path / "truth.csv"
    assert main(["sitl", "--world", "wall", "--world-param", "plate.position=[0.25, 0.05, 0.189]",
                 "--world-param", "plate.size=[0.15, 0.13, 0.06]", "--listen", "udp:127.0.0.1:0", "--truth", str(truth),
                 "--duration", "0.3"]) == 0
    plate = json.loads(Path(str(truth) + ".json").read_text())["objects"]["plate"]
    assert np.asarray(plate["position"]) == pytest.approx([0.25, 0.05, 0.189], abs=0.002)  # on its stand there
    assert plate["size"] == [0.15, 0.13, 0.06]  # both keys into the one plate mapping
