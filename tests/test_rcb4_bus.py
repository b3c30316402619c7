"""Rcb4ServoBus against a fake ``rcb4.armh7interface.ARMH7Interface`` written from rcb4 0.1.6.

The fake keeps what the board keeps (servo pulses, 7500 + deg × 4000/135, on/off state, sensor
structs) and converts with the library's own formula, so the bus's degree/radian, id, direction
and offset handling is checked against what the library would put on the wire. Like the real
``servo_angle_vector``, it drops targets for free servos and clamps velocity to at most 255.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from aerohumanoid.robot.config import RobotFile
from aerohumanoid.robot.rcb4_bus import (
    ForceSensorSpec,
    GripperSpec,
    Rcb4Error,
    Rcb4ServoBus,
    ServoSpec,
)

DEG_TO_SERVOVECTOR = 4000.0 / 135  # rcb4.rcb4interface.deg_to_servovector


class SerialException(OSError):
    """Stands in for serial.SerialException (an IOError subclass in pyserial)."""


class FakeARMH7Interface:
    """The public surface of rcb4.armh7interface.ARMH7Interface that the bus uses."""

    def __init__(self, servo_ids=(0, 1, 2, 5, 7, 20), sensors=None, fail_open=False):
        self.serial = None
        self._ids = np.array(sorted(servo_ids))
        self.pulse = {i: 7500.0 for i in self._ids}
        self.on = {i: False for i in self._ids}
        self.sensors = sensors if sensors is not None else {}
        self.fail_open = fail_open
        self.sent: list[tuple[list[int], list[float], int]] = []
        self.opened_with = None

    def open(self, port="/dev/ttyUSB1", baudrate=1000000, timeout=0.01, max_attempts=3):
        if self.fail_open:
            raise SerialException(f"Failed to connect to {port} after {max_attempts} attempts")
        self.serial = object()
        self.opened_with = (port, baudrate)
        return True

    def auto_open(self, max_attempts=3):
        return False  # no FTDI port on this machine

    def close(self):
        self.serial = None

    def is_opened(self):
        return self.serial is not None

    def search_servo_ids(self):
        return self._ids.copy()

    def read_jointbase_sensor_ids(self):
        return sorted(self.sensors)

    def read_jb_cstruct(self, idx):
        return self.sensors[idx]

    def angle_vector(self, av=None, servo_ids=None, velocity=127):
        if av is not None:
            ids = list(servo_ids)
            if len(av) != len(ids):
                raise ValueError("Length of servo_ids and angle_vector must be the same.")
            pulses = [7500 + a * DEG_TO_SERVOVECTOR for a in av]
            return self.servo_angle_vector(ids, pulses, velocity)
        ids = list(self._ids) if servo_ids is None else list(servo_ids)
        assert all(i in self.pulse for i in ids), "the real library indexes garbage for absent ids"
        return np.array([(self.pulse[i] - 7500) / DEG_TO_SERVOVECTOR for i in ids])

    def servo_angle_vector(self, servo_ids, servo_vector, velocity=127):
        frames = min(255, int(round(velocity)))  # rcb4.asm.rcb4_velocity
        active = [(i, v) for i, v in zip(servo_ids, servo_vector, strict=True) if self.on[i]]
        self.sent.append(([i for i, _ in active], [v for _, v in active], frames))
        for i, v in active:
            self.pulse[i] = v  # the fake servo reaches its target at once

    def hold(self, servo_ids=None):
        for i in servo_ids:
            self.on[i] = True

    def free(self, servo_ids=None):
        for i in servo_ids:
            self.on[i] = False

    def servo_states(self):
        return [i for i in self._ids if self.on[i]]


def sensor(fz_grams=0.0, channels=(0.0, 0.0, 0.0, 0.0), sid=40):
    return SimpleNamespace(port=1, id=sid // 2, wrench=[fz_grams, 0.0, 0.0], force=list(channels),
                           adc=[0, 0, 0, 0], ps=[0, 0, 0, 0])


SERVOS = {
    "l_hip": ServoSpec(0),
    "l_thigh": ServoSpec(5, direction=-1, offset=0.1),
    "l_shin": {"id": 7, "direction": 1, "offset": -0.2},  # a plain mapping works too
    "r_hand": ServoSpec(9),  # not on the bus
}


def make(**kw):
    fake = kw.pop("fake", None) or FakeARMH7Interface(sensors={40: sensor(1000.0), 42: sensor(500.0)})
    bus = Rcb4ServoBus("/dev/ttyUSB0", kw.pop("servo_map", SERVOS), interface_factory=lambda: fake, **kw)
    bus.connect()
    return bus, fake


def test_ids_directions_offsets_round_trip():
    bus, fake = make()
    assert fake.opened_with == ("/dev/ttyUSB0", 1_000_000)
    bus.set_hold(True)
    targets = {"l_hip": 0.3, "l_thigh": 0.6, "l_shin": -0.5}
    bus.send_joints(targets)
    ids, pulses, frames = fake.sent[-1]
    got = dict(zip(ids, pulses, strict=True))
    # servo = direction * (q - offset), in the library's degrees and pulses
    assert got[0] == pytest.approx(7500 + math.degrees(0.3) * DEG_TO_SERVOVECTOR)
    assert got[5] == pytest.approx(7500 + math.degrees(-(0.6 - 0.1)) * DEG_TO_SERVOVECTOR)
    assert got[7] == pytest.approx(7500 + math.degrees(-0.5 + 0.2) * DEG_TO_SERVOVECTOR)
    assert frames == 1  # default_frames: stream at the servos' own speed
    read = bus.read_joints()
    assert set(read) == {"l_hip", "l_thigh", "l_shin"}  # r_hand's servo does not answer
    for name, q in targets.items():
        assert read[name] == pytest.approx(q, abs=1e-9)


def test_missing_servos_and_sensors_are_reported():
    fake = FakeARMH7Interface(sensors={40: sensor()})
    bus, _ = make(fake=fake, grippers={"l_gripper": GripperSpec(20, 0.0, 0.5), "r_gripper": GripperSpec(21, 0.0, 0.5)},
                  foot_sensors=(ForceSensorSpec(40), ForceSensorSpec(42)))
    assert bus.missing() == ["r_gripper", "r_hand"]
    assert bus.missing_sensors() == ["right_foot"]
    bus.set_hold(True)
    with pytest.raises(ValueError, match="joint 'r_hand': servo 9 does not answer"):
        bus.send_joints({"r_hand": 0.1})
    with pytest.raises(ValueError, match="no servo for joint 'nose'"):
        bus.send_joints({"nose": 0.1})
    with pytest.raises(Rcb4Error, match="right foot force sensor 42 was not found"):
        bus.read_foot_forces()


def test_speed_becomes_frames_of_10_ms():
    bus, fake = make()
    bus.set_hold(True)
    bus.send_joints({"l_hip": 0.0, "l_thigh": 0.1})
    # from the last targets: l_hip moves 0.5 rad (the most), at 1 rad/s -> 0.5 s -> 50 frames
    bus.send_joints({"l_hip": 0.5, "l_thigh": 0.3}, speed=1.0)
    assert fake.sent[-1][2] == 50 and bus.last_frames == 50
    # 0.05 rad at 2 rad/s = 25 ms -> 3 frames (rounded up: never faster than asked)
    bus.send_joints({"l_hip": 0.55}, speed=2.0)
    assert fake.sent[-1][2] == 3
    # a 3 rad move at 0.5 rad/s would take 6 s: the library's limit is 255 frames
    bus.send_joints({"l_hip": -2.0, "l_thigh": 1.0}, speed=0.5)
    assert fake.sent[-1][2] == 255
    # after set_hold the start is the measured angle (the fake servos are where they were sent)
    bus.set_hold(True)
    bus.send_joints({"l_hip": -1.9}, speed=1.0)
    assert fake.sent[-1][2] == 10
    with pytest.raises(ValueError, match="speed must be a positive number"):
        bus.send_joints({"l_hip": 0.0}, speed=0.0)


def test_targets_are_checked_before_anything_is_sent():
    bus, fake = make()
    bus.set_hold(True)
    n = len(fake.sent)
    with pytest.raises(ValueError, match=r"beyond its ±135°"):
        bus.send_joints({"l_hip": 0.1, "l_shin": math.radians(140)})
    with pytest.raises(ValueError, match="finite angle"):
        bus.send_joints({"l_hip": float("nan")})
    assert len(fake.sent) == n


def test_free_servos_do_not_move_and_hold_is_per_present_servo():
    bus, fake = make(grippers={"l_gripper": GripperSpec(20, open=0.0, closed=0.8)})
    bus.send_joints({"l_hip": 0.4})  # free after connect: the library drops it
    assert fake.sent[-1][0] == [] and fake.pulse[0] == 7500
    bus.set_hold(True)
    assert fake.servo_states() == [0, 5, 7, 20]  # mapped and present only (1, 2 are not ours)
    bus.set_grippers(True)
    ids, pulses, frames = fake.sent[-1]
    assert ids == [20] and frames == 30
    assert pulses[0] == pytest.approx(7500 + math.degrees(0.8) * DEG_TO_SERVOVECTOR)
    bus.set_hold(False)
    assert fake.servo_states() == []


def test_foot_forces_in_newtons():
    fake = FakeARMH7Interface(sensors={40: sensor(1000.0), 42: sensor(channels=(1.0, 2.0, 3.0, 4.0))})
    bus, _ = make(fake=fake, foot_sensors=(ForceSensorSpec(40), {"id": 42, "source": "force", "scale": 0.5}))
    left, right = bus.read_foot_forces()
    assert left == pytest.approx(9.80665)  # 1 kg-force on the calibrated Fz
    assert right == pytest.approx(5.0)
    bus_no, _ = make()
    with pytest.raises(Rcb4Error, match="no foot force sensors configured"):
        bus_no.read_foot_forces()


def test_connection_errors_name_the_port():
    bus = Rcb4ServoBus("/dev/ttyUSB9", SERVOS, interface_factory=lambda: FakeARMH7Interface(fail_open=True))
    with pytest.raises(Rcb4Error, match=r"servo board /dev/ttyUSB9: open: SerialException: Failed to connect"):
        bus.connect()
    auto = Rcb4ServoBus(None, SERVOS, interface_factory=FakeARMH7Interface)
    with pytest.raises(Rcb4Error, match=r"servo board \(auto\): no ARMH7 board found"):
        auto.connect()
    with pytest.raises(Rcb4Error, match="not connected"):
        auto.read_joints()


def test_close_closes_the_port():
    bus, fake = make()
    assert fake.is_opened()
    bus.close()
    assert not fake.is_opened()
    bus.close()  # twice is fine


@pytest.mark.parametrize(("servo_map", "message"), [
    ({"a": ServoSpec(1), "b": {"id": 1}}, "servo id 1 is given to both 'a' and 'b'"),
    ({"a": {"id": 40}}, "servo id must be a whole number 0..35"),
    ({"a": {"id": 1, "direction": 2}}, "direction must be \\+1 or -1"),
    ({"a": {"id": 1, "offset": float("inf")}}, "offset must be a finite number"),
    ({"a": {"id": True}}, "servo id must be a whole number"),
])
def test_bad_servo_maps(servo_map, message):
    with pytest.raises(ValueError, match=message):
        Rcb4ServoBus("p", servo_map, interface_factory=FakeARMH7Interface)


def test_missing_library_says_how_to_install(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "rcb4", None)
    monkeypatch.setitem(sys.modules, "rcb4.armh7interface", None)
    with pytest.raises(Rcb4Error, match=r"aerohumanoid\[robot\]"):
        Rcb4ServoBus("p", SERVOS).connect()


def test_the_fake_follows_the_installed_library():
    """With the ``robot`` extra installed, every method the fake has exists on the real
    ARMH7Interface and takes the same leading parameters (skipped without rcb4)."""
    import inspect

    real = pytest.importorskip("rcb4.armh7interface").ARMH7Interface
    for name, fn in vars(FakeARMH7Interface).items():
        if name.startswith("_") or not callable(fn):
            continue
        assert hasattr(real, name), name
        fake_params = list(inspect.signature(fn).parameters)
        real_params = list(inspect.signature(getattr(real, name)).parameters)
        assert real_params[: len(fake_params)] == fake_params, (name, real_params, fake_params)
    from rcb4.rcb4interface import deg_to_servovector

    assert deg_to_servovector == pytest.approx(DEG_TO_SERVOVECTOR)


# ------------------------------------------------------------------ the backend holds and frees them


class FakeLink:
    """The FlightLink surface the backend and the arming use; records the servos' state at each command."""

    def __init__(self, fake: FakeARMH7Interface) -> None:
        from aerohumanoid.robot.flight_link import Telemetry

        self.tm = Telemetry()
        self.fake = fake
        self.commands: list[tuple[int, tuple[float, ...], bool]] = []
        self.sent = self.received = self.resent = 0

    def command_wait(self, command, *params, timeout=2.0, during=None):
        from aerohumanoid.robot.wire import mavlink

        self.commands.append((command, params, all(self.fake.on.values())))
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            self.tm.armed = params[0] == 1.0
        return mavlink.MAV_RESULT_ACCEPTED

    def poll(self):
        pass

    send_setpoint = send_mocap = heartbeat = service = set_mode = command = close = lambda self, *a: None


class StillMocap:
    def poses(self):
        import time

        from aerohumanoid.robot.devices import RigidBodyPose

        return {"aerohumanoid": RigidBodyPose(np.array([0.0, 0.0, 0.28]), np.array([0.0, 0.0, 0.0, 1.0]),
                                              time.monotonic())}

    def close(self):
        pass


def backend(at_end="hold"):
    from aerohumanoid.control.params import load_robot_params
    from aerohumanoid.robot.backend import RobotBackend
    from aerohumanoid.robot.config import RobotFile

    cfg = RobotFile.model_validate({
        "flight_unit": {"link": "udpout:127.0.0.1:1"},
        "servos": {"driver": "rcb4", "port": "/dev/ttyUSB0", "at_end": at_end,
                   "joints": {"head": {"id": 7}, "neck": {"id": 5, "direction": -1}},
                   "foot_sensors": [{"id": 40}, {"id": 42}]},
        "mocap": {"driver": "vicon", "hostname": "h", "robot_body": "aerohumanoid"}})
    fake = FakeARMH7Interface(servo_ids=(5, 7), sensors={40: sensor(1000.0), 42: sensor(1000.0)})
    bus = Rcb4ServoBus("/dev/ttyUSB0", cfg.servos.joints, foot_sensors=cfg.servos.foot_sensors,
                       interface_factory=lambda: fake)
    bus.connect()
    return RobotBackend(cfg, load_robot_params(), FakeLink(fake), bus, StillMocap()), fake


def test_arming_holds_the_servos_first_so_the_mission_can_move_them():
    from aerohumanoid.robot.preflight import _arm
    from aerohumanoid.robot.wire import mavlink

    b, fake = backend()
    assert not any(fake.on.values())  # the board's servos start free: rcb4 drops their targets
    assert _arm(b) == []
    arm = [c for c in b.link.commands if c[0] == mavlink.MAV_CMD_COMPONENT_ARM_DISARM]
    assert arm and arm[0][2]  # every servo held by the time the unit was told to arm
    assert all(c[2] for c in b.link.commands)  # ... and before the mode command too
    b.set_joint_targets({"head": 0.5})
    assert fake.pulse[7] == pytest.approx(7500 + math.degrees(0.5) * DEG_TO_SERVOVECTOR)  # it moved


def test_servos_are_freed_at_the_end_only_if_asked_and_the_unit_is_disarmed():
    from aerohumanoid.robot.preflight import _arm

    b, fake = backend("hold")
    _arm(b)
    b.link.tm.armed = False
    assert b.end_servos() == "servos: held (servos.at_end: hold)" and all(fake.on.values())
    b, fake = backend("free")
    _arm(b)
    assert b.link.tm.armed
    assert "still armed" in b.end_servos() and all(fake.on.values())  # never free in the air
    b.link.tm.armed = False
    assert b.end_servos() == "servos: freed (servos.at_end: free)"
    assert not any(fake.on.values())


# ------------------------------------------------------------------ the robot file's typed values


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"foot_sensors": ({"id": 40, "sorce": "force"}, {"id": 42})}, r"ForceSensorSpec: unknown key\(s\) sorce"),
    ({"foot_sensors": ({"id": 40}, {"id": 42, "scael": 2.0})}, r"ForceSensorSpec: unknown key\(s\) scael"),
    ({"grippers": {"l_finger": {"id": 30, "open": 0.0, "close": 0.5}}}, r"GripperSpec: unknown key\(s\) close"),
    ({"servo_map": {"a": {"id": 1, "ofset": 0.1}}}, r"ServoSpec: unknown key\(s\) ofset"),
    ({"foot_sensors": (ForceSensorSpec(40), {"id": 3})}, "force sensor id must be a whole number 38..61"),
])
def test_a_misspelt_key_is_refused_not_dropped(kwargs: dict, message: str) -> None:
    """A mapping's unknown key would have left its field at the default (a `sorce: force` read the
    wrench): refused, whoever builds the bus."""
    servo_map = kwargs.pop("servo_map", SERVOS)
    with pytest.raises(ValueError, match=message):
        Rcb4ServoBus("p", servo_map, interface_factory=FakeARMH7Interface, **kwargs)


def _rcb4_file() -> RobotFile:
    return RobotFile.model_validate({
        "flight_unit": {"link": "udpout:127.0.0.1:1"},
        "servos": {"driver": "rcb4", "port": "/dev/ttyUSB0", "joints": {"l_shin": {"id": 7, "offset": 0.1}},
                   "gripper_servos": {"l_finger": {"id": 30, "open": 0.0, "closed": 0.6}},
                   "foot_sensors": [{"id": 40}, {"id": 42, "source": "force", "scale": 0.5}]},
        "mocap": {"driver": "sitl", "hostname": "tcp://127.0.0.1:1", "robot_body": "aerohumanoid"}})


def test_the_preflight_builds_the_bus_from_the_files_typed_values() -> None:
    """The robot file's `id: 30` reaches the bus as 30 (a dict of floats made it 30.0, which the bus
    refused at connect time, with no place in the file) and every sensor field as written."""
    from aerohumanoid.robot.preflight import _devices

    bus, _ = _devices(_rcb4_file())
    assert isinstance(bus, Rcb4ServoBus)
    assert bus.servos == {"l_shin": ServoSpec(7, 1, 0.1)}
    assert bus.grippers == {"l_finger": GripperSpec(30, 0.0, 0.6)}
    assert bus.foot_sensors == (ForceSensorSpec(40), ForceSensorSpec(42, "force", 0.5))


def test_a_driver_that_cannot_be_built_leaves_no_link_open(monkeypatch: pytest.MonkeyPatch) -> None:
    """The bus's constructor used to run before connect's try: its failure left the FlightLink open."""
    import aerohumanoid.robot.preflight as preflight
    from aerohumanoid.control.params import load_robot_params
    from aerohumanoid.robot import rcb4_bus

    links: list[Link] = []

    class Link:
        def __init__(self, cfg: object) -> None:
            self.closed = False
            links.append(self)

        def close(self) -> None:
            self.closed = True

    def broken(*args: object, **kwargs: object) -> None:
        raise ValueError("servo id 30 is given to both 'l_finger' and 'r_finger'")

    monkeypatch.setattr(preflight, "FlightLink", Link)
    monkeypatch.setattr(rcb4_bus, "Rcb4ServoBus", broken)
    with pytest.raises(ValueError, match="given to both"):
        preflight.connect(_rcb4_file(), load_robot_params(), None)
    assert len(links) == 1 and links[0].closed
