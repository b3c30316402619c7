"""A mission checked against the robot file it is to run with, before anything is reached
(robot/mission_check.py; docs/robot.md, "The robot file")."""

from __future__ import annotations

import pytest
from test_robot_file import GOOD

from aerohumanoid.mission.cli import main


def test_a_mission_the_robot_file_does_not_allow_is_refused_at_its_steps_before_connecting(tmp_path, capsys):
    """A takeoff above and a flight beyond the geofence, a pick of an object motion capture does not
    track, and overrides of the simulated robot's numbers: each an error at its line, exit 2, and
    nothing reached (the ports here answer nothing)."""
    robot = tmp_path / "robot.yaml"
    robot.write_text(GOOD.replace('joints: {l_knee: {id: 7, direction: -1}}', "joints: {}")
                     + "safety: {geofence: {min: [-2, -2, 0], max: [2, 2, 1.5]}}\n")
    mission = tmp_path / "m.yaml"
    mission.write_text("mission: far\nrobot: {payload_mass: 0.05, control: {rate: 200}}\nsteps:\n"
                       "  - pick: {object: crate}\n"
                       "  - transform: {to: air, height: 2.0}\n"
                       "  - fly: {to: [3.0, 0.0, 1.0]}\n"
                       "  - fly: {to: [1.0, 0.0, 1.2]}\n"
                       "  - transform: {to: leg}\n")
    rc = main(["run", str(mission), "--robot", str(robot), "--report", str(tmp_path / "r.json"),
               "--log", str(tmp_path / "r.csv")])
    err = capsys.readouterr().err.splitlines()
    assert rc == 2, err
    assert err[0].startswith(f"{mission}:2:8: error: robot: control.rate of the simulated robot")
    assert err[1].startswith(f"{mission}:4:5: error: pick: motion capture tracks no object 'crate'")
    assert "mocap.objects: plate" in err[1]
    assert err[2].startswith(f"{mission}:5:5: error: transform: a takeoff to 2 m is outside the geofence")
    assert err[3].startswith(f"{mission}:6:5: error: fly: [3.0, 0.0, 1.0] is outside the geofence")
    assert len(err) == 4  # the flight inside the fence and the landing are fine


def test_a_link_that_cannot_be_opened_is_one_line_and_exit_1_in_run_and_stop(tmp_path, capsys):
    """A serial link without pyserial, or to no device; a host that does not resolve: not reachable,
    said in one line (it was an internal error)."""
    mission = tmp_path / "m.yaml"
    mission.write_text("mission: q\nsteps:\n  - wait: {seconds: 0.1}\n")
    for link in ("/dev/nonexistent", "udpin:999.1.1.1:1"):
        robot = tmp_path / "robot.yaml"
        robot.write_text(GOOD.replace('"udpout:127.0.0.1:14550"', f'"{link}"').replace(
            "{l_knee: {id: 7, direction: -1}}", "{}"))
        runs = (["stop", "--robot", str(robot)],
                ["run", str(mission), "--robot", str(robot), "--log", str(tmp_path / "l.csv"),
                 "--report", str(tmp_path / "r.json")])
        for argv in runs:
            assert main(argv) == 1, (link, argv[0])
            err = capsys.readouterr().err
            assert "internal error" not in err and "Traceback" not in err, err
            assert "device libraries" in err or "cannot reach" in err, err


def test_preflight_opens_the_camera_for_the_calibrations_image_size(tmp_path):
    """A camera of another size than its calibration was refused only when a behaviour looked, in
    flight; the capture pre-flight opens now refuses such a pair at its first read."""
    pytest.importorskip("cv2")
    from aerohumanoid.robot.config import load_robot_file
    from aerohumanoid.robot.preflight import _camera

    robot = tmp_path / "robot.yaml"
    robot.write_text(GOOD.replace("{l_knee: {id: 7, direction: -1}}", "{}")
                     + 'camera: {source: "http://127.0.0.1:9/stream.mjpg"}\n')
    stereo, calibration = _camera(load_robot_file(robot))
    assert stereo.size == tuple(calibration.image_size) == (640, 480)


@pytest.mark.parametrize(("position", "quaternion", "problem"), [
    ((0.0, 0.0, None), (0.0, 0.0, 0.0, 1.0), None),  # standing, level, at the origin
    ((0.0, None, 0.0), (0.7071, 0.0, 0.0, 0.7071), "at z 0.00 m, standing it is"),  # a Y-up frame
    ((0.0, 0.0, None), (0.2588, 0.0, 0.0, 0.9659), "leans 30° from upright"),
    ((0.0, 0.0, 1.28), (0.0, 0.0, 0.0, 1.0), "at z 1.28 m"),  # origin a metre below the floor
    ((4.0, 0.0, None), (0.0, 0.0, 0.0, 1.0), "stands at [4.00, 0.00] m, outside safety.geofence"),
])
def test_preflight_refuses_a_motion_capture_frame_the_robot_cannot_be_standing_in(tmp_path, position, quaternion,
                                                                                  problem):
    """Landing aims at the standing height above the frame's floor: a Y-up frame (Motive's default), an
    origin off the floor or a body leaning over is refused before arming."""
    import numpy as np

    from aerohumanoid.control.params import load_robot_params
    from aerohumanoid.robot.config import load_robot_file
    from aerohumanoid.robot.devices import RigidBodyPose
    from aerohumanoid.robot.preflight import _pose_problems

    robot = tmp_path / "robot.yaml"
    robot.write_text(GOOD.replace("{l_knee: {id: 7, direction: -1}}", "{}"))
    stand = 0.28  # the CoG frame's height standing (the log's z of a standing robot)
    pos = np.array([stand if v is None else v for v in position])
    problems = _pose_problems(load_robot_file(robot), load_robot_params(),
                              RigidBodyPose(pos, np.array(quaternion), 0.0))
    if problem is None:
        assert problems == []
    else:
        assert any(problem in p for p in problems), problems  # a Y-up frame: the height and the lean
