"""The robot connection file, the wire's frame conventions, and the robot package's independence from
PyBullet (fast; no SITL)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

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


# ------------------------------------------------------------------ what the file refuses, at its place

BLOCK = """\
flight_unit:
  link: "udpout:127.0.0.1:14550"
  heartbeat_timeout: 3.0
servos:
  driver: sitl
  port: "tcp://127.0.0.1:1"
  joints:
    l_shin: {id: 7, direction: -1, offset: 0.02}
mocap:
  driver: sitl
  hostname: "tcp://127.0.0.1:1"
  robot_body: aerohumanoid
  objects:
    plate: {body: plate, size: [0.16, 0.14, 0.06], mass: 0.06}
"""
"""GOOD in block style: each key on a line of its own, so each error's place is checked exactly."""

RCB4 = BLOCK.replace("driver: sitl\n  port", "driver: rcb4\n  port").replace("mocap:\n", """\
  foot_sensors:
    - {id: 40, source: wrench, scale: 0.00980665}
    - {id: 42, source: force, scale: 0.5}
  gripper_servos:
    l_finger: {id: 30, open: 0.0, closed: 0.6}
mocap:
""")
"""The same robot on the H7 board: the heel sensors and a gripper's servo."""


def _errors(tmp_path: Path, text: str) -> tuple[str, list[str]]:
    f = tmp_path / "robot.yaml"
    f.write_text(text)
    with pytest.raises(MissionInvalid) as e:
        load_robot_file(f)
    return str(f), str(e.value).splitlines()


def _pos(text: str, needle: str) -> str:
    """LINE:COL of the first ``needle`` in ``text`` (1-based)."""
    i = text.index(needle)
    return f"{text.count(chr(10), 0, i) + 1}:{i - text.rfind(chr(10), 0, i)}"


def test_the_rcb4_file_loads_typed_and_whole_numbers_are_numbers(tmp_path: Path) -> None:
    f = tmp_path / "robot.yaml"
    f.write_text(RCB4)
    sv = load_robot_file(f).servos
    assert type(sv.gripper_servos["l_finger"].id) is int  # YAML's 30 stays 30, not 30.0
    assert sv.foot_sensors is not None and [s.source for s in sv.foot_sensors] == ["wrench", "force"]
    f.write_text(BLOCK.replace("heartbeat_timeout: 3.0", "heartbeat_timeout: 3").replace("[0.16,", "[1,"))
    cfg = load_robot_file(f)  # a whole number is fine where a decimal is wanted
    assert cfg.flight_unit.heartbeat_timeout == 3.0 and cfg.mocap.objects["plate"].size[0] == 1.0


CASES = [
    # text and booleans are not numbers; an id is a whole number
    ("heartbeat_timeout: 3.0", 'heartbeat_timeout: "0.5"', "heartbeat_timeout",
     "flight_unit.heartbeat_timeout: Input should be a valid number"),
    ("heartbeat_timeout: 3.0", "heartbeat_timeout: true", "heartbeat_timeout",
     "flight_unit.heartbeat_timeout: Input should be a valid number"),
    ("{id: 7,", "{id: 7.0,", "id: 7.0", "servos.joints.l_shin.id: Input should be a valid integer"),
    ("direction: -1", "direction: true", "direction", "servos.joints.l_shin.direction: must be a whole number"),
    ("mass: 0.06", 'mass: "0.06"', "mass", "mocap.objects.plate.mass: Input should be a valid number"),
    ("  heartbeat_timeout: 3.0\n", "  heartbeat_timeout: 3.0\n  baud: true\n", "baud",
     "flight_unit.baud: Input should be a valid integer"),
    # 1: ages in seconds, bounded by what consumes them
    ("robot_body: aerohumanoid\n", "robot_body: aerohumanoid\n  max_age: 100\n", "max_age",
     "mocap.max_age: 100 s is over the flight unit's own 0.1 s limit"),
    ("mocap:\n", "camera:\n  source: 0\n  max_age: 100\nmocap:\n", "max_age",
     "camera.max_age: max_age + latency is 100 s, over 6 s"),
    ("mocap:\n", "camera:\n  source: true\nmocap:\n", "source", "camera.source: must be a device index"),
    # 2: offsets in radians
    ("offset: 0.02", "offset: 90", "offset", "servos.joints.l_shin.offset: 90 rad is beyond ±π"),
    # 3: tracked objects: a real size and mass, a body of their own
    ("[0.16, 0.14, 0.06]", "[0.16, 0.0, 0.06]", "0.0, 0.06",
     "mocap.objects.plate.size.1: Input should be greater than 0"),
    ("[0.16, 0.14, 0.06]", "[0.16, 14, 0.06]", "14, 0.06", "mocap.objects.plate.size.1: 14 m is over 2 m"),
    ("mass: 0.06", "mass: 60", "mass", "mocap.objects.plate.mass: 60 kg is over 2 kg"),
    ("{body: plate,", "{body: aerohumanoid,", "body: aerohumanoid,",
     "mocap.objects.plate.body: rigid body 'aerohumanoid' is the robot's (mocap.robot_body) already"),
    ("mass: 0.06}\n", "mass: 0.06}\n    box: {body: plate, size: [0.1, 0.1, 0.1], mass: 0.1}\n",
     "body: plate, size: [0.1,",
     "mocap.objects.box.body: rigid body 'plate' is plate's already"),
    # 4: the unit's and the runner's ids differ; safety limits in SI units
    ("heartbeat_timeout: 3.0", "system_id: 245", "system_id",
     "flight_unit.system_id: system 245 is both the flight unit and the runner"),
    ("heartbeat_timeout: 3.0", "runner_system_id: 1", "runner_system_id",
     "flight_unit.runner_system_id: system 1 is both the flight unit and the runner"),
    ("mocap:\n", "safety:\n  link_hold: 0.001\nmocap:\n", "link_hold", "safety.link_hold: 0.001 s is under 0.05 s"),
    ("mocap:\n", "safety:\n  land_speed: 70\nmocap:\n", "land_speed", "safety.land_speed: 70 m/s is over 1.5 m/s"),
    # 7: waits in seconds, bounded: a value meant in ms would stall `mission stop` or the unit's failsafes
    ("heartbeat_timeout: 3.0", "heartbeat_timeout: 3000", "heartbeat_timeout",
     "flight_unit.heartbeat_timeout: 3000 s is over 30 s"),
    ("heartbeat_timeout: 3.0", "heartbeat_timeout: 1.0e17", "heartbeat_timeout",
     "flight_unit.heartbeat_timeout: 1e+17 s is over 30 s"),
    ("mocap:\n", "safety:\n  link_land: 3000\nmocap:\n", "link_land", "safety.link_land: 3000 s is over 30 s"),
    ("mocap:\n", "safety:\n  link_hold: 500\nmocap:\n", "link_hold",
     "safety.link_hold: 500 s is over 30 s"),
    # 8: a link that names something; a battery limit the unit's 32-bit float holds and that checks something
    ('link: "udpout:127.0.0.1:14550"', 'link: ""', "link", "flight_unit.link: empty"),
    ('link: "udpout:127.0.0.1:14550"', 'link: "  "', "link", "flight_unit.link: empty"),
    # pymavlink runs a program for a path with /bin/ in it, and replays a log for csv: or a file's path
    ('link: "udpout:127.0.0.1:14550"', 'link: "/usr/bin/true"', "link",
     "flight_unit.link: '/usr/bin/true' is not a flight unit's address"),
    ('link: "udpout:127.0.0.1:14550"', 'link: "csv:flight.csv"', "link",
     "flight_unit.link: 'csv:flight.csv' is not a flight unit's address"),
    ('link: "udpout:127.0.0.1:14550"', 'link: "udpout:127.0.0.1"', "link",
     "flight_unit.link: 'udpout:127.0.0.1' is not a flight unit's address"),
    ("mocap:\n", "safety:\n  battery_min: 1.0e-50\nmocap:\n", "battery_min",
     "safety.battery_min: 1e-50 V is under 1 V"),
    ("mocap:\n", "safety:\n  battery_min: 0\nmocap:\n", "battery_min", "safety.battery_min: 0 V is under 1 V"),
    # 10: names that name something; a land speed the unit's 32-bit float holds and that lands
    ("robot_body: aerohumanoid\n", 'robot_body: " "\n', "robot_body", "mocap.robot_body: empty"),
    ('  port: "tcp://127.0.0.1:1"', '  port: ""', "port", "servos.port: empty"),
    ('  hostname: "tcp://127.0.0.1:1"', '  hostname: ""', "hostname", "mocap.hostname: empty"),
    ("{body: plate,", '{body: "",', 'body: "",', "mocap.objects.plate.body: empty"),
    ("mocap:\n", "safety:\n  land_speed: 1.0e-50\nmocap:\n", "land_speed",
     "safety.land_speed: 1e-50 m/s is under 0.05 m/s"),
    # 9: the loader's own `file` is no key of the file
    ("mocap:\n", "file: whatever\nmocap:\n", "file: whatever", "file: Extra inputs are not permitted"),
]


RCB4_CASES = [
    # 5: the heel sensors are typed: a misspelt key is an error, not dropped
    ("- {id: 40, source: wrench,", "- {id: 40, sorce: force,", "sorce", "servos.foot_sensors.0.sorce: Extra inputs"),
    ("source: force, scale: 0.5}", "source: force, scael: 0.5}", "scael", "servos.foot_sensors.1.scael: Extra inputs"),
    ("source: force,", "source: forces,", "source: forces", "servos.foot_sensors.1.source: Input should be 'wrench'"),
    ("scale: 0.5}", "scale: 0}", "scale: 0}", "servos.foot_sensors.1.scale: Input should be greater than 0"),
    ("{id: 40,", "{id: 4,", "id: 4,", "servos.foot_sensors.0.id: Input should be greater than or equal to 38"),
    ("{id: 42,", "{id: 40,", "id: 40, source: force", "servos.foot_sensors.1.id: sensor 40 is the left heel's already"),
    ("  foot_sensors:\n    - {id: 40, source: wrench, scale: 0.00980665}\n    - {id: 42, source: force, scale: 0.5}\n",
     "  foot_sensors: null\n", "foot_sensors", "servos.foot_sensors: driver rcb4 needs the two heel sensors"),
    ("  foot_sensors:\n    - {id: 40, source: wrench, scale: 0.00980665}\n    - {id: 42, source: force, scale: 0.5}\n",
     "", "driver: rcb4", "servos.driver: driver rcb4 needs the two heel sensors"),
    # 6: the gripper servos are typed: a whole id, open and closed, nothing else, for a gripper of grippers
    ("{id: 30, open", "{id: 30.0, open", "id: 30.0",
     "servos.gripper_servos.l_finger.id: Input should be a valid integer"),
    ("closed: 0.6}", "closed: 0.6, speed: 1}", "speed", "servos.gripper_servos.l_finger.speed: Extra inputs"),
    ("closed: 0.6}", "closed: 60}", "closed: 60", "servos.gripper_servos.l_finger.closed: 60 rad is beyond"),
    ("    l_finger: {id: 30", "    l_fingr: {id: 30", "l_fingr",
     "servos.gripper_servos.l_fingr: no such gripper in servos.grippers (l_finger, r_finger)"),
]


@pytest.mark.parametrize(("base", "old", "new", "at", "message"),
                         [("sitl", *c) for c in CASES] + [("rcb4", *c) for c in RCB4_CASES])
def test_a_bad_value_is_refused_at_its_key(tmp_path: Path, base: str, old: str, new: str, at: str,
                                           message: str) -> None:
    """A file of each driver (``BLOCK``: sitl, ``RCB4``) with one value changed: that one error, at its key."""
    block = BLOCK if base == "sitl" else RCB4
    assert old in block
    text = block.replace(old, new, 1)
    f, lines = _errors(tmp_path, text)
    assert len(lines) == 1 and lines[0].startswith(f"{f}:{_pos(text, at)}: error: {message}"), lines


@pytest.mark.parametrize(("old", "new", "at", "message"), [
    ("{id: 30, open", "{id: 7, open", "id: 7, open", "servos.gripper_servos.l_finger.id: servo 7 is l_shin's already"),
    ("    l_finger: {id: 30, open: 0.0, closed: 0.6}\n",
     "    l_finger: {id: 30, open: 0.0, closed: 0.6}\n    r_finger: {id: 30, open: 0.0, closed: -0.6}\n",
     "id: 30, open: 0.0, closed: -0.6", "servos.gripper_servos.r_finger.id: servo 30 is l_finger's already"),
    ("  gripper_servos:\n", "  grippers: [l_finger, l_hand]\n  gripper_servos:\n", "l_hand]",
     "servos.grippers.1: l_hand is no finger joint of the model (its fingers: l_finger, r_finger)"),
])
def test_gripper_servos_and_grippers_are_checked_against_the_model_before_anything_is_reached(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], old: str, new: str, at: str, message: str) -> None:
    """Like the joints' map (above): exit 2 with the error at its place, nothing reached or logged."""
    assert old in RCB4
    text = RCB4.replace(old, new, 1)
    f = tmp_path / "robot.yaml"
    f.write_text(text)
    rc = main(["run", str(MISSIONS / "hover.yaml"), "--robot", str(f), "--report", str(tmp_path / "r.json"),
               "--log", str(tmp_path / "r.csv")])
    err = capsys.readouterr().err.splitlines()
    assert rc == 2 and err == [f"{f}:{_pos(text, at)}: error: {message}"], err
    assert not (tmp_path / "r.csv").exists()


def test_the_sitls_camera_is_within_the_bound_and_the_bound_within_the_backends_history() -> None:
    from aerohumanoid.robot.backend import HISTORY
    from aerohumanoid.robot.config import CAMERA_LAG_MAX, CONTROL_TICK, Camera
    from aerohumanoid.worlds.sitl.render import LATENCY
    from aerohumanoid.worlds.sitl.server import CAMERA_MAX_AGE

    assert CAMERA_LAG_MAX <= HISTORY * CONTROL_TICK - 2.0  # 2 s to spare for the frame period and the work
    assert Camera(source="http://x/stream.mjpg", max_age=CAMERA_MAX_AGE, latency=LATENCY).max_age == CAMERA_MAX_AGE


def _load_in_thread(path: Path) -> Exception | None:
    """What load_robot_file(path) raises, from a thread given 10 s: a FIFO read without a writer would
    block for ever, so one still blocked is released by opening the FIFO's write end (then it fails)."""
    import os
    import threading

    out: list[Exception | None] = []

    def load() -> None:
        try:
            load_robot_file(path)
            out.append(None)
        except Exception as e:  # handed to the test
            out.append(e)

    t = threading.Thread(target=load, daemon=True)
    t.start()
    t.join(10)
    if t.is_alive():
        os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))  # a writer that closes: the reader sees EOF
        t.join(10)
        pytest.fail(f"load_robot_file({path}) blocked on the FIFO")
    return out[0]


@pytest.mark.skipif(not hasattr(__import__("os"), "mkfifo"), reason="no FIFOs here")
def test_a_fifo_or_a_device_is_refused_unread(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A FIFO would wait for a writer for ever (`mission stop` hung), /dev/zero would be read until memory
    ran out: a robot file is read as a mission file is, a regular file of bounded size or an error."""
    import os

    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    refused = f"{fifo}:1:1: error: not a regular file (a robot file is a YAML text file)"
    e = _load_in_thread(fifo)
    assert isinstance(e, MissionInvalid) and str(e) == refused, e
    assert main(["stop", "--robot", str(fifo)]) == 2
    rc = main(["run", str(MISSIONS / "hover.yaml"), "--robot", str(fifo), "--report", str(tmp_path / "r.json"),
               "--log", str(tmp_path / "r.csv")])
    err = capsys.readouterr().err.splitlines()
    assert rc == 2 and err == [refused] * 2, err
    with pytest.raises(MissionInvalid, match="not a regular file"):
        load_robot_file(os.devnull)  # a device (/dev/zero is one too)


def test_a_robot_file_over_the_size_bound_is_refused(tmp_path: Path) -> None:
    from aerohumanoid.mission.checkutil import MAX_FILE_BYTES

    f = tmp_path / "robot.yaml"
    f.write_text(GOOD + "#" * MAX_FILE_BYTES + "\n")
    with pytest.raises(MissionInvalid) as e:
        load_robot_file(f)
    assert str(e.value) == f"{f}:1:1: error: the file is larger than 1024 KiB (a robot file is a YAML text file)"


def test_the_limits_the_sitl_tests_and_profile_write_still_load(tmp_path: Path) -> None:
    """The upper bounds on the waits leave room for what tests/test_sitl_*.py write (a 10 s heartbeat
    wait, link_hold 4 s with link_land 6 s) and for worlds/sitl/server.py's profile."""
    from types import SimpleNamespace

    import yaml

    from aerohumanoid.worlds.sitl.server import SitlOptions, profile_text

    f = tmp_path / "robot.yaml"
    mav = SimpleNamespace(address=("127.0.0.1", 14550))
    channel = SimpleNamespace(address=("127.0.0.1", 5760), servo_names=["l_shin", "r_shin"])
    objects = {"plate": {"body": "plate", "size": [0.16, 0.14, 0.06], "mass": 0.06}}
    f.write_text(profile_text(SitlOptions(signing_key="ab" * 32), mav, channel, objects, "http://127.0.0.1:1/s"))
    cfg = load_robot_file(f)
    assert cfg.file == str(f) and cfg.safety.battery_min == 20.0 and cfg.camera is not None
    doc = yaml.safe_load(f.read_text())
    doc["flight_unit"]["heartbeat_timeout"] = 10.0
    doc["safety"].update(link_hold=4.0, link_land=6.0, battery_min=1)
    f.write_text(yaml.safe_dump(doc))
    cfg = load_robot_file(f)
    assert (cfg.flight_unit.heartbeat_timeout, cfg.safety.link_land, cfg.safety.battery_min) == (10.0, 6.0, 1.0)
