"""The robot connection file, the wire's frame conventions, and the robot package's independence from
PyBullet (fast; no SITL)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scenario import MISSIONS

from aerohumanoid.mission.cli import main
from aerohumanoid.mission.errors import MissionInvalid
from aerohumanoid.robot import wire
from aerohumanoid.robot.config import load_robot_file

GOOD = """\
flight_unit: {link: "udpout:127.0.0.1:14550"}
servos: {driver: sitl, port: "tcp://127.0.0.1:1", joints: {l_knee: {id: 7, direction: -1}}}
mocap: {driver: sitl, hostname: "tcp://127.0.0.1:1", robot_body: aerohumanoid,
        objects: {plate: {body: plate, size: [0.16, 0.14, 0.06], mass: 0.06}}}
"""


def test_a_good_file_loads_with_safe_defaults(tmp_path):
    f = tmp_path / "robot.yaml"
    f.write_text(GOOD)
    cfg = load_robot_file(f)
    assert cfg.servos.joints["l_knee"].direction == -1
    assert cfg.safety.link_hold == 0.5 and cfg.safety.link_land == 3.0
    assert cfg.flight_unit.key_bytes() is None and cfg.mocap.objects["plate"].mass == 0.06


def test_errors_are_file_line_col(tmp_path, capsys):
    f = tmp_path / "bad.yaml"
    f.write_text(GOOD.replace("direction: -1", "direction: 2") + "safety: {link_hold: 4.0}\nextra: 1\n")
    with pytest.raises(MissionInvalid) as e:
        load_robot_file(f)
    text = str(e.value)
    assert f"{f}:2:" in text and "direction" in text
    assert f"{f}:5:" in text and "link_land must be longer" in text
    assert f"{f}:6:1: error: extra" in text
    rc = main(["run", str(MISSIONS / "hover.yaml"), "--robot", str(f), "--report", str(tmp_path / "r.json"),
               "--log", str(tmp_path / "r.csv")])
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err and f"{f}:2:" in err
    assert main(["stop", "--robot", str(tmp_path / "missing.yaml")]) == 2


def test_a_servo_map_typo_or_a_shared_servo_id_is_refused_at_its_place_before_connecting(tmp_path, capsys):
    """``l_knee`` is no joint of the model (the leg's are l_hip, l_thigh, l_shin, l_foot): a typo that
    would leave the real joint unmapped; two joints on servo 7 would both drive it. Each is a
    FILE:LINE:COL error, exit 2, and nothing is reached (the ports here answer nothing)."""
    f = tmp_path / "robot.yaml"
    f.write_text(GOOD.replace("joints: {l_knee: {id: 7, direction: -1}}",
                              "joints: {\n  l_knee: {id: 7},\n  l_shin: {id: 8},\n  r_shin: {id: 8}}"))
    rc = main(["run", str(MISSIONS / "hover.yaml"), "--robot", str(f), "--report", str(tmp_path / "r.json"),
               "--log", str(tmp_path / "r.csv")])
    err = capsys.readouterr().err.splitlines()
    assert rc == 2
    assert err[0].startswith(f"{f}:3:3: error: servos.joints.l_knee: the model has no such joint")
    assert "l_shin" in err[0]
    assert err[1] == f"{f}:5:12: error: servos.joints.r_shin.id: servo 8 is l_shin's already"
    assert len(err) == 2 and not (tmp_path / "r.csv").exists()


def test_sitl_refuses_an_unknown_world(capsys):
    assert main(["sitl", "--world", "moon"]) == 2
    assert "unknown world 'moon'" in capsys.readouterr().err


@pytest.mark.parametrize("rpy", [(0.1, -0.2, 0.3), (-0.4, 0.5, -2.9), (0.0, 0.0, 3.1)])
def test_attitudes_cross_the_wire_unchanged(rpy):
    frd = wire.rpy_to_frd(np.array(rpy))
    back = wire.rpy_to_frd(np.array(wire.euler_of(wire.quaternion_wxyz(*frd))))
    assert np.allclose(back, rpy)
    assert np.allclose(wire.xyzw_to_rpy(wire.rpy_to_xyzw(np.array(rpy))), rpy)
    assert np.allclose(wire.from_ned(*wire.to_ned(np.array([1.0, 2.0, 3.0]))), [1.0, 2.0, 3.0])
    assert wire.split_mode(wire.custom_mode(wire.FLIGHT_POSE, wire.Mode.AIR)) == (wire.FLIGHT_POSE, wire.Mode.AIR)


def test_the_robot_package_does_not_import_pybullet():
    code = ("import sys; import aerohumanoid.robot.backend, aerohumanoid.robot.preflight, "
            "aerohumanoid.robot.sitl_channel, aerohumanoid.mission.robot_cli; print('pybullet' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
