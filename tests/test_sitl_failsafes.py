"""The failsafes over the wire: a runner killed mid-hover, `mission stop`, and a second SIGTERM each
leave the unit landing by itself, judged on the SITL's ground truth (docs/robot.md, "Failsafes"). Real
time: each takes as long as the hover and the landing do."""

from __future__ import annotations

import json
import signal
import subprocess
import time

import numpy as np
import pytest
import yaml
from sitl_helpers import column, hover_mission, mission_cmd, sitl

pytestmark = pytest.mark.sitl


def _hovering_runner(s, tmp_path, robot=None) -> subprocess.Popen:
    """``mission run --robot`` of a 30 s hover in a subprocess, returned once it has hovered at 1 m for 1 s
    (``robot``: the robot file, default the SITL's profile)."""
    runner = subprocess.Popen(mission_cmd("run", str(hover_mission(tmp_path, 30)), "--robot", str(robot or s.profile),
                                          "--report", str(tmp_path / "r.json"), "--log", str(tmp_path / "r.csv")),
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    end = time.monotonic() + 90  # generous: a loaded machine starts Python slowly
    while time.monotonic() < end:
        rows = s.rows()[-100:]
        if len(rows) == 100 and all(float(r["z"]) > 0.95 and r["flight"] == "pose" for r in rows):
            return runner
        time.sleep(0.2)
    runner.kill()
    pytest.fail("never hovered")


def _rows_at_rest(s, since: float, timeout: float = 20.0) -> list[dict[str, str]]:
    """The SITL's truth rows once the unit, disarmed after ``since`` (monotonic), has stood 1.5 s so
    (what :func:`_down_and_disarmed` judges), polled rather than slept for; after ``timeout`` s
    whatever there is (the assertions then say what is missing). The row being written is left out."""
    end = time.monotonic() + timeout
    while True:
        rows = s.rows()[:-1]
        disarmed = next((float(r["monotonic"]) for r in rows if float(r["monotonic"]) > since and r["armed"] == "0"),
                        None)
        if (disarmed is not None and float(rows[-1]["monotonic"]) > disarmed + 1.5) or time.monotonic() > end:
            return rows
        time.sleep(0.1)


def _down_and_disarmed(rows: list[dict[str, str]], since: float, within: float) -> None:
    """Disarmed within ``within`` s after ``since`` (monotonic), then on the floor at rest, rotors off."""
    after = [r for r in rows if float(r["monotonic"]) > since]
    disarmed = next(float(r["monotonic"]) for r in after if r["armed"] == "0")
    assert disarmed - since < within
    rest = [r for r in after if float(r["monotonic"]) > disarmed + 1.0]
    assert rest and all(float(r["thrust"]) < 0.5 for r in rest)
    assert column(rest, "z").max() < 0.5  # down on the floor
    assert np.abs(column(rest, "vx", "vy", "vz")).max() < 0.2  # and at rest


def test_runner_killed_mid_hover_lands_by_itself_after_the_robot_files_link_land(tmp_path):
    """The robot file's link_hold and link_land (0.3 s and 1.2 s, the unit's own defaults being 0.5 s and
    3 s) reach the unit as parameters at pre-flight: it holds, then lands, on those."""
    with sitl(tmp_path) as s:
        doc = yaml.safe_load(s.profile.read_text())
        doc["safety"] = {**doc.get("safety", {}), "link_hold": 0.3, "link_land": 1.2}
        robot = tmp_path / "robot-quick.yaml"
        robot.write_text(yaml.safe_dump(doc))
        runner = _hovering_runner(s, tmp_path, robot)
        killed = time.monotonic()
        runner.send_signal(signal.SIGKILL)
        runner.wait(5)
        rows = _rows_at_rest(s, killed)
    after = [r for r in rows if float(r["monotonic"]) > killed]
    modes = [r["flight"] for r in after]
    assert "hold" in modes and "land" in modes  # held the position, then landed by itself
    land = next(float(r["monotonic"]) for r in after if r["flight"] == "land") - killed
    assert 1.0 < land < 2.0, land  # at the file's 1.2 s of silence (+ the last setpoint's age), not the unit's 3 s
    assert s.summary()["safety"]["AH_LINK_LAND"] == pytest.approx(1.2)
    _down_and_disarmed(rows, killed, 5.0)


def test_mission_stop_lands_now(tmp_path):
    with sitl(tmp_path) as s:
        runner = _hovering_runner(s, tmp_path)
        try:
            stopped = time.monotonic()
            assert subprocess.run(mission_cmd("stop", "--robot", str(s.profile)), timeout=60).returncode == 0
            acked = time.monotonic()  # `mission stop` returns once the unit acknowledged the landing
            assert runner.wait(60) == 1  # the mission ends failed: the unit landed by itself
        finally:
            if runner.poll() is None:
                runner.kill()
        rows = _rows_at_rest(s, stopped)
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["outcome"] == "failed" and "landing by itself" in report["error"]
    land = next(float(r["monotonic"]) for r in rows if float(r["monotonic"]) > stopped and r["flight"] == "land")
    assert land < acked + 0.05  # now: landing by the time the command was acknowledged
    assert all(float(r["z"]) > 0.9 for r in rows if stopped < float(r["monotonic"]) < land)  # hovering till then
    _down_and_disarmed(rows, land, 3.0)


def test_sigterm_twice_skips_the_fallback_and_lands_now(tmp_path):
    with sitl(tmp_path) as s:
        runner = _hovering_runner(s, tmp_path)
        try:
            runner.send_signal(signal.SIGTERM)  # as Ctrl-C: abort the hover, start the fallback (land on the feet)
            time.sleep(1.0)
            second = time.monotonic()
            runner.send_signal(signal.SIGTERM)  # again: skip the fallback; the runner lands the unit now
            assert runner.wait(60) == 1
        finally:
            if runner.poll() is None:
                runner.kill()
        rows = _rows_at_rest(s, second)
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["outcome"] == "aborted"
    assert any(r["flight"] == "land" for r in rows if float(r["monotonic"]) > second)
    _down_and_disarmed(rows, second, 5.0)
