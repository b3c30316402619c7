"""The SITL's wire on its own: a ground station watching, who may command, pre-flight refusals, and a
lossy, delayed link (docs/robot.md). Real time, short."""

from __future__ import annotations

import json
import os
import random
import socket
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
import yaml

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
from scenario import MISSIONS  # noqa: E402
from sitl_helpers import Watcher, column, hover_mission, sitl  # noqa: E402

from aerohumanoid.behaviors.transform import Transform  # noqa: E402
from aerohumanoid.mission.cli import main  # noqa: E402

pytestmark = pytest.mark.sitl
KEY = "6a" * 32


def _link(profile: Path) -> str:
    return yaml.safe_load(profile.read_text())["flight_unit"]["link"]


def test_ground_station_watches_and_only_the_signed_runner_commands(tmp_path):
    with sitl(tmp_path, "--signing-key", KEY) as s:
        addr = _link(s.profile).removeprefix("udpout:")
        gcs = Watcher(f"udpout:{addr}")  # an unmodified client, no key: it may watch
        rogue = mavutil.mavlink_connection(f"udpout:{addr}", source_system=245)  # the runner's id, unsigned
        other = mavutil.mavlink_connection(f"udpout:{addr}", source_system=250)  # another id, unsigned
        try:
            for _ in range(15):
                for c in (rogue, other):
                    c.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
                time.sleep(0.2)
        finally:
            gcs.close()
        time.sleep(0.2)
    rates = gcs.rates()
    assert rates["HEARTBEAT"] >= 0.9 and rates["ATTITUDE"] >= 50, rates
    assert "COMMAND_ACK" not in gcs.counts  # nobody but the signed runner is answered
    summary = s.summary()
    assert summary["rejected"] >= 30 and summary["accepted"] == 0  # both senders' 15 commands each, counted
    assert not any("armed" == e[1] for e in summary["events"])
    assert all(r["armed"] == "0" for r in s.rows())


def test_preflight_refuses_a_silent_servo_and_an_untracked_robot(tmp_path, capsys):
    with sitl(tmp_path, "--dead-servo", "l_shin", "--untracked", "aerohumanoid") as s:
        rc = main(["run", str(hover_mission(tmp_path)), "--robot", str(s.profile), "--report",
                   str(tmp_path / "r.json"), "--log", str(tmp_path / "r.csv")])
        time.sleep(0.3)
    err = capsys.readouterr().err
    assert rc == 2
    assert "l_shin" in err and "rigid body 'aerohumanoid'" in err and "nothing armed" in err
    rows = s.rows()
    assert all(r["armed"] == "0" and float(r["thrust"]) == 0 for r in rows)
    xyz = column(rows, "x", "y", "z")
    assert np.abs(xyz - xyz[0]).max() < 0.02  # nothing moved (the standing robot settles by some mm)


def test_the_behaviours_are_set_up_before_arming_and_a_failed_setup_arms_nothing(tmp_path, monkeypatch):
    seen: list[bool] = []

    def setup(self, ctx) -> None:
        seen.append(ctx.robot.servos_held is not None or bool(ctx.robot.link.tm.armed))
        raise RuntimeError("no clutch design")

    monkeypatch.setattr(Transform, "setup", setup)
    report = tmp_path / "r.json"
    with sitl(tmp_path) as s:
        rc = main(["run", str(hover_mission(tmp_path)), "--robot", str(s.profile), "--report", str(report),
                   "--log", str(tmp_path / "r.csv")])
        time.sleep(0.3)
    assert seen == [False]  # neither held nor armed while the setup ran
    assert rc == 1
    r = json.loads(report.read_text())
    assert r["error"] == "cannot start: RuntimeError in the setup of transform_0: no clutch design"
    summary = s.summary()
    assert not any(e[1] == "armed" for e in summary["events"]), summary["events"]
    assert not any(e[1] == "held" for e in summary["servo_events"])  # nor were the servos held
    assert all(r["armed"] == "0" and float(r["thrust"]) == 0 for r in s.rows())


def test_preflight_refuses_a_low_battery(tmp_path, capsys):
    with sitl(tmp_path, "--battery", "19.5") as s:
        rc = main(["run", str(hover_mission(tmp_path)), "--robot", str(s.profile), "--report",
                   str(tmp_path / "r.json"), "--log", str(tmp_path / "r.csv")])
    assert rc == 2
    assert "battery: 19.50 V" in capsys.readouterr().err
    assert all(r["armed"] == "0" for r in s.rows())


class LossyRelay:
    """UDP relay on loopback between the runner and the flight unit: drops ``loss`` of the datagrams each
    way and delays the rest by ``delay`` s (the test's injected link, docs/robot.md "Testing over the wire")."""

    def __init__(self, target: tuple[str, int], loss: float, delay: float, seed: int = 1) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.up = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.up.bind(("127.0.0.1", 0))
        self.address = self.sock.getsockname()
        self.target, self.loss, self.delay = target, loss, delay
        self.rng = random.Random(seed)
        self.client: tuple[str, int] | None = None
        self.queue: list[tuple[float, socket.socket, bytes, tuple[str, int]]] = []
        self.dropped = self.passed = 0
        self.stop = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        import selectors

        sel = selectors.DefaultSelector()
        sel.register(self.sock, selectors.EVENT_READ, "down")
        sel.register(self.up, selectors.EVENT_READ, "up")
        while not self.stop:
            for key, _ in sel.select(timeout=0.001):
                data, addr = key.fileobj.recvfrom(65536)
                if key.data == "down":
                    self.client = addr
                    out, dest = self.up, self.target
                elif self.client is None:
                    continue
                else:
                    out, dest = self.sock, self.client
                if self.rng.random() < self.loss:
                    self.dropped += 1
                    continue
                self.queue.append((time.monotonic() + self.delay, out, data, dest))
            now = time.monotonic()
            due = [q for q in self.queue if q[0] <= now]
            self.queue = [q for q in self.queue if q[0] > now]
            for _, out, data, dest in due:
                out.sendto(data, dest)
                self.passed += 1

    def close(self) -> None:
        self.stop = True
        self.thread.join(2)
        self.sock.close()
        self.up.close()


def test_hover_through_a_lossy_delayed_link(tmp_path):
    with sitl(tmp_path) as s:
        host, port = _link(s.profile).removeprefix("udpout:").split(":")
        relay = LossyRelay((host, int(port)), loss=0.2, delay=0.05)
        doc = yaml.safe_load(s.profile.read_text())
        doc["flight_unit"]["link"] = f"udpout:{relay.address[0]}:{relay.address[1]}"
        doc["flight_unit"]["heartbeat_timeout"] = 10.0  # a lossy link: 3 s can miss every 1 Hz heartbeat
        lossy = tmp_path / "lossy.yaml"
        lossy.write_text(yaml.safe_dump(doc))
        try:
            rc = main(["run", str(hover_mission(tmp_path)), "--robot", str(lossy), "--report",
                       str(tmp_path / "r.json"), "--log", str(tmp_path / "r.csv")])
            time.sleep(1.0)
        finally:
            relay.close()
    report = json.loads((tmp_path / "r.json").read_text())
    rows = s.rows()
    assert relay.dropped > 0.15 * (relay.dropped + relay.passed)
    last = rows[-20:]
    assert all(r["armed"] == "0" for r in last)  # on the ground, disarmed, either way
    assert column(last, "z").max() < 0.35 and np.abs(column(last, "roll", "pitch")).max() < 0.1  # on its feet
    if rc == 0:  # it flew the mission: the hover held within 10 cm
        z = column([r for r in rows if r["flight"] == "pose"], "z")
        assert z.max() < 1.1
    else:
        assert report["outcome"] in ("failed", "aborted")


def test_preflight_refuses_a_mission_that_looks_without_a_camera(tmp_path, capsys):
    with sitl(tmp_path, world="wall") as s:  # no --camera-fps: the profile names no camera (the plate it has)
        rc = main(["run", str(MISSIONS / "place_on_wall.yaml"), "--robot", str(s.profile), "--report",
                   str(tmp_path / "r.json"), "--log", str(tmp_path / "r.csv")])
    assert rc == 2
    assert "camera: the mission looks through the camera but the robot file has none" in capsys.readouterr().err
    assert all(r["armed"] == "0" for r in s.rows())


def test_the_head_camera_streams_over_mjpeg(tmp_path):
    pytest.importorskip("aerohumanoid.worlds.mjpeg")
    pytest.importorskip("aerohumanoid.robot.camera")
    from aerohumanoid.perception import load_calibration
    from aerohumanoid.robot.camera import VideoCaptureStereo

    with sitl(tmp_path, "--camera-fps", "5") as s:
        camera = yaml.safe_load(s.profile.read_text())["camera"]
        with urllib.request.urlopen(camera["source"].replace("stream.mjpg", "frame.jpg"), timeout=60) as r:
            assert r.headers["Content-Type"] == "image/jpeg"  # one frame by plain HTTP: the loop renders
        stereo = VideoCaptureStereo(camera["source"], layout=camera["layout"], open_timeout=30, read_timeout=30)
        stereo.open()  # the first frame is rendered once a client asks: slow on a loaded machine
        try:
            left, right = stereo.read()
        finally:
            stereo.close()
    w, h = load_calibration().image_size
    assert left.shape == right.shape == (h, w, 3)
    assert left.dtype == np.uint8 and 50 < left.mean() < 250  # a rendered scene, not a blank frame


def test_the_unit_takes_sound_safety_parameters_and_answers_the_value_it_holds(tmp_path):
    """PARAM_SET → PARAM_VALUE (MAVLink's parameter protocol): a sound limit is taken, one that would
    leave link_land below link_hold is refused (the answer is the value kept), and a name the unit does
    not have gets no answer, which pre-flight reports as a firmware keeping its own limits."""
    from aerohumanoid.robot.config import load_robot_file
    from aerohumanoid.robot.flight_link import FlightLink

    with sitl(tmp_path) as s:
        link = FlightLink(load_robot_file(s.profile).flight_unit)
        try:
            assert link.wait_heartbeat(30)
            assert link.set_param("AH_LINK_LAND", 2.0) == pytest.approx(2.0)
            assert link.set_param("AH_LINK_LAND", 0.1) == pytest.approx(2.0)  # under link_hold 0.5: kept
            assert link.set_param("AH_FENCE_MAX_Z", 1.5) == pytest.approx(1.5)
            assert link.set_param("AH_NO_SUCH", 1.0, timeout=0.5) is None
            # a file whose link_hold is past the unit's link_land, and whose fence starts past the unit's
            # end: each sound, each refused alone at first; pre-flight sends them again as others move
            from aerohumanoid.robot.preflight import _safety_problems

            doc = yaml.safe_load(s.profile.read_text())
            doc["safety"] = {"link_hold": 4.0, "link_land": 6.0, "geofence": {"min": [3.5, -3, 0], "max": [8, 3, 2.5]}}
            moved = tmp_path / "robot-moved.yaml"
            moved.write_text(yaml.safe_dump(doc))
            assert _safety_problems(load_robot_file(moved), link) == []
        finally:
            link.close()
    assert s.summary()["safety"]["AH_LINK_LAND"] == pytest.approx(6.0)
    assert s.summary()["safety"]["AH_FENCE_MIN_X"] == pytest.approx(3.5)


def _run_with_unit(s, tmp_path: Path, name: str, change) -> int:
    """``mission run --robot`` of a short hover against SITL ``s``, with its profile changed by ``change``."""
    doc = yaml.safe_load(s.profile.read_text())
    change(doc["flight_unit"])
    robot = tmp_path / f"robot-{name}.yaml"
    robot.write_text(yaml.safe_dump(doc))
    return main(["run", str(hover_mission(tmp_path)), "--robot", str(robot), "--report", str(tmp_path / "r.json"),
                 "--log", str(tmp_path / "r.csv")])


def test_a_signing_key_on_one_side_only_is_said_at_pre_flight(tmp_path, capsys):
    """The unit signs and the robot file has no key: its commands would be ignored (it said 'no answer to
    PARAM_SET'); the robot file has a key and the unit does not sign: nothing it sends is heard."""
    with sitl(tmp_path, "--signing-key", KEY) as s:
        assert _run_with_unit(s, tmp_path, "unsigned", lambda fu: fu.pop("signing_key")) == 2
    assert "it signs its messages (MAVLink 2 signing)" in capsys.readouterr().err
    (tmp_path / "b").mkdir()
    with sitl(tmp_path / "b") as s:  # a folder of its own: a new profile, not the first SITL's
        assert _run_with_unit(s, tmp_path, "signed", lambda fu: fu.update(signing_key=KEY, heartbeat_timeout=1.0)) == 2
    assert "its messages fail the signature check" in capsys.readouterr().err
    assert all(r["armed"] == "0" for r in s.rows())
