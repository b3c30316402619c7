"""The robot connection file (docs/robot.md, "The robot file"): where each device is and the safety limits.

Loaded like a mission file: safe YAML with positions, unknown keys are errors, and every problem is
a ``FILE:LINE:COL: error: ...`` line (:class:`~aerohumanoid.mission.errors.MissionInvalid`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)

from aerohumanoid.mission.errors import MissionError, MissionInvalid
from aerohumanoid.mission.yamlnodes import Node, load_nodes, plain
from aerohumanoid.robot.rcb4_bus import (
    GRAMS_FORCE,
    SENSOR_ID_MAX,
    SENSOR_ID_MIN,
    SERVO_ID_MAX,
    SERVO_RANGE_DEG,
    ForceSource,
)

Float = Annotated[float, Field(strict=True)]
"""A number: YAML's text (``"0.5"``) or ``true`` is refused; a whole number is a float too."""
Int = Annotated[int, Field(strict=True)]
"""A whole number: ``30.0``, ``"30"`` and ``true`` are refused."""
Vec3 = tuple[Float, Float, Float]

MOCAP_AGE_MAX = 0.1
"""s: the flight unit's own limit on the mocap pose's age (it arms only with a younger one, and its
estimate runs on the IMU alone past it: worlds/sitl/firmware.py's MOCAP_STALE, docs/robot.md)."""
CAMERA_LAG_MAX = 6.0
"""s, camera.max_age + camera.latency: the oldest moment a pair may show must stay well inside the
backend's 8 s of kept states that pose it (robot/backend.py's HISTORY), 2 s to spare."""
CONTROL_TICK = 0.01
"""s, the 100 Hz control tick of runner and unit."""
LINK_HOLD_MIN = 0.05
"""s: a shorter safety.link_hold would hold the unit at a few late ticks (5 ticks)."""
LINK_LAND_MAX = 30.0
"""s, the longest safety.link_land (so link_hold too): a unit that lost its runner lands within it, not
after the minutes a value meant in ms would make it hover on its own."""
HEARTBEAT_TIMEOUT_MAX = 30.0
"""s, the longest flight_unit.heartbeat_timeout: `mission stop`, the emergency stop, waits that long for a
unit that does not answer before it says so (10 times the default's 3 s)."""
BATTERY_MIN_LOW = 1.0
"""V, the lowest safety.battery_min: a lower one checks nothing, and one under float32's range is sent to
the unit as 0 (AH_BATT_MIN is REAL32), which the unit refuses as the file's check refuses it."""
LAND_SPEED_MIN = 0.05
"""m/s, the slowest descent safety.land_speed may ask (50 s from 2.5 m; a smaller one may be 0 as the
unit's 32-bit float)."""
LAND_SPEED_MAX = 1.5
"""m/s, the fastest descent safety.land_speed may ask of the unit's own landing."""
OBJECT_SIZE_MAX = 2.0
"""m, an object's largest extent along any axis."""
OBJECT_MASS_MAX = 2.0
"""kg, the heaviest object: a payload of this 3 kg robot."""


def _whole(v: Any) -> Any:
    """Before a Literal of ints (which takes ``true`` and ``1.0`` for 1): only a whole number passes."""
    if type(v) is not int:
        raise ValueError(f"must be a whole number, got {v!r}")
    return v


def _source(v: Any) -> Any:
    """A camera source is text or a device index, never ``true`` or a float."""
    if type(v) not in (str, int):
        raise ValueError(f"must be a device index, /dev/videoN or a stream URL, got {v!r}")
    return v


def _within(ok: Callable[[float], bool], message: str) -> AfterValidator:
    """A check of a number after its type and bounds: ``message`` (``{v}`` the value) unless ``ok(v)``;
    for a limit whose likeliest breach is a unit mistake, which the message names."""
    def check(v: float) -> float:
        if not ok(v):
            raise ValueError(message.format(v=v))
        return v

    return AfterValidator(check)


CameraSource = Annotated[str | int, BeforeValidator(_source)]
Extent = Annotated[float, Field(strict=True, gt=0), _within(
    lambda v: v <= OBJECT_SIZE_MAX, f"{{v:g}} m is over {OBJECT_SIZE_MAX:g} m (extents are in metres)")]
"""m, one extent of a tracked object: over 0, at most OBJECT_SIZE_MAX."""
ServoAngle = Annotated[Float, _within(lambda v: abs(math.degrees(v)) <= SERVO_RANGE_DEG,
                                      f"{{v:g}} rad is beyond the servo's ±{SERVO_RANGE_DEG:g}° "
                                      f"(±{math.radians(SERVO_RANGE_DEG):.3f} rad): positions are in radians, "
                                      "not degrees")]
"""rad, an rcb4 servo's angle: within its range (a value in degrees is the likely breach)."""


class _Problems(ValueError):
    """Problems a model's check found, each at a key below the model (``keys``, relative to it):
    :func:`load_robot_file` puts each at its own place in the file."""

    def __init__(self, items: list[tuple[tuple[str | int, ...], str]]) -> None:
        super().__init__("; ".join(f"{'.'.join(map(str, k))}: {m}" if k else m for k, m in items))
        self.items = items


def _given(what: str) -> AfterValidator:
    """A text field that must name something: empty or blank is refused (it failed later, or silently)."""
    return _within(lambda v: bool(v.strip()), f"empty: {what} is needed")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


LINK = re.compile(r"(?:udpout|udpin|udp|udpbcast|tcp|tcpin):[^:\s]*:[^:\s]+|/dev/\S+|COM\d+")
"""What a flight unit's ``link`` may be: a network address or a serial device, nothing else pymavlink
would open (a program to run, a log to replay, a file)."""


class FlightUnitLink(_Strict):
    """The M5Stack flight unit's MAVLink 2 link."""

    link: Annotated[str, _within(lambda v: bool(v.strip()), "empty: a pymavlink address is needed (a serial device, "
                                 "udpout:HOST:PORT or udpin:HOST:PORT)"), _within(
        lambda v: not v.strip() or bool(LINK.fullmatch(v)), "{v!r} is not a flight unit's address: a serial device "
        "(/dev/ttyUSB0, COM3), udpout:HOST:PORT, udpin:HOST:PORT, udp:, udpbcast:, tcp: or tcpin:HOST:PORT "
        "(pymavlink would take another text for a program to run or a log file to read)")] = Field(
        description="pymavlink address: udpout:HOST:PORT, udpin:HOST:PORT or a serial device")
    baud: Int = Field(921600, gt=0, description="serial only")
    system_id: Int = Field(1, ge=1, le=255, description="the flight unit's MAVLink system id")
    runner_system_id: Int = Field(245, ge=1, le=255, description="the runner's id; the only one obeyed")
    signing_key: str | None = Field(None, description="64 hex digits: MAVLink 2 signing on (None: off)")
    heartbeat_timeout: Annotated[Float, _within(
        lambda v: v <= HEARTBEAT_TIMEOUT_MAX, f"{{v:g}} s is over {HEARTBEAT_TIMEOUT_MAX:g} s, the longest "
        "`mission stop` may wait for the unit (seconds, not milliseconds)")] = Field(
        3.0, gt=0, description="s, pre-flight (and `mission stop`) wait for the first HEARTBEAT")

    @field_validator("signing_key")
    @classmethod
    def _hex_key(cls, v: str | None) -> str | None:
        if v is not None and not re.fullmatch(r"[0-9a-fA-F]{64}", v):
            raise ValueError("signing_key must be 64 hex digits (32 bytes)")
        return v

    @model_validator(mode="after")
    def _two_ids(self) -> FlightUnitLink:
        if self.system_id == self.runner_system_id:  # the unit would take its own messages for the runner's
            key = "runner_system_id" if "runner_system_id" in self.model_fields_set else "system_id"
            raise _Problems([((key,), f"system {self.system_id} is both the flight unit and the runner: "
                                      "runner_system_id must differ from system_id")])
        return self

    def key_bytes(self) -> bytes | None:
        return bytes.fromhex(self.signing_key) if self.signing_key else None


class JointMap(_Strict):
    """One KRS servo: its ICS id, direction and zero offset (joint = direction × servo + offset)."""

    id: Int = Field(ge=0, le=SERVO_ID_MAX)
    direction: Annotated[Literal[1, -1], BeforeValidator(_whole)] = 1
    offset: Annotated[Float, _within(lambda v: abs(v) <= math.pi, "{v:g} rad is beyond ±π: an offset is in "
                                     "radians, not degrees")] = Field(0.0, description="rad, |offset| ≤ π")


class GripperServo(_Strict):
    """A gripper's own servo (rcb4): its ICS id and its open and closed positions (rad, servo angle)."""

    id: Int = Field(ge=0, le=SERVO_ID_MAX)
    open: ServoAngle = Field(description="rad, rcb4 servo angle")
    closed: ServoAngle = Field(description="rad, rcb4 servo angle")


class FootSensor(_Strict):
    """A heel's force sensor board (rcb4): its id as the board lists it and which value is the force."""

    id: Int = Field(ge=SENSOR_ID_MIN, le=SENSOR_ID_MAX, description="joint-base sensor id")
    source: ForceSource = Field("wrench", description="wrench: calibrated Fz (gram-force); force: 4 channels' sum")
    scale: Float = Field(GRAMS_FORCE, gt=0, description="N per unit of source")


class Servos(_Strict):
    """The STM32H7 board with the KRS servos and the foot force sensors."""

    driver: Literal["rcb4", "sitl"] = "rcb4"
    port: Annotated[str, _given("a serial device or tcp://HOST:PORT")] = Field(
        description="serial device (rcb4) or tcp://HOST:PORT (sitl)")
    baud: Int = Field(1250000, gt=0)
    joints: dict[str, JointMap] = Field(default_factory=dict, description="joint name → servo")
    grippers: tuple[str, ...] = Field(("l_finger", "r_finger"),
                                      description="finger joints whose stall says an object is held")
    gripper_servos: dict[str, GripperServo] = Field(
        default_factory=dict, description="rcb4: gripper name (of grippers) → {id, open, closed} (robot/rcb4_bus.py)")
    foot_sensors: tuple[FootSensor, FootSensor] | None = Field(
        None, description="rcb4: (left, right) heel force sensors {id, source, scale} (robot/rcb4_bus.py)")
    at_end: Literal["hold", "free"] = Field(
        "hold", description="servos after the run, once the unit is disarmed on the ground: hold (a standing "
        "robot stays standing) or free (torque off: it folds where it stands)")

    @model_validator(mode="after")
    def _rcb4_parts(self) -> Servos:
        out: list[tuple[tuple[str | int, ...], str]] = []
        if self.driver == "rcb4" and self.foot_sensors is None:  # the backend reads them every tick
            key = "foot_sensors" if "foot_sensors" in self.model_fields_set else "driver"
            out.append(((key,), "driver rcb4 needs the two heel sensors: foot_sensors [left, right] of "
                                "{id, source, scale}"))
        if self.foot_sensors is not None and self.foot_sensors[0].id == self.foot_sensors[1].id:
            out.append((("foot_sensors", 1, "id"), f"sensor {self.foot_sensors[1].id} is the left heel's already"))
        for name in self.gripper_servos:
            if name not in self.grippers:
                out.append((("gripper_servos", name), f"no such gripper in servos.grippers "
                                                      f"({', '.join(self.grippers) or 'none'})"))
        if out:
            raise _Problems(out)
        return self


class Camera(_Strict):
    """The head stereo camera, opened with cv2.VideoCapture."""

    source: CameraSource = Field(description="device index, /dev/videoN or a stream URL")
    layout: Literal["side_by_side", "two_devices"] = "side_by_side"
    right: CameraSource | None = Field(None, description="the right camera's source (two_devices)")
    calibration: str | None = Field(None, description="stereo calibration file (docs/calibration.md)")
    max_age: Float = Field(0.5, gt=0, description="s, an older newest pair fails the look (a stale camera)")
    latency: Float = Field(0.0, ge=0, le=1.0, description="s from exposure to the pair's arrival: a pair is "
                           "posed by the robot's state that long before it arrived")

    @model_validator(mode="after")
    def _posable(self) -> Camera:
        if self.max_age + self.latency > CAMERA_LAG_MAX:
            key = "max_age" if "max_age" in self.model_fields_set else "latency"
            raise _Problems([((key,), f"max_age + latency is {self.max_age + self.latency:g} s, over "
                                      f"{CAMERA_LAG_MAX:g} s: a pair that old could not be posed by the state it was "
                                      "taken in (the backend keeps 8 s); both are in seconds")])
        return self


class MocapObject(_Strict):
    """An object tracked by motion capture, as behaviours see it (``ctx.world_objects``)."""

    body: Annotated[str, _given("its rigid-body name")] = Field(
        description="its rigid-body name in the motion-capture system")
    size: tuple[Extent, Extent, Extent] = Field(description="m, full extents along the object's x, y, z")
    mass: Annotated[Float, _within(lambda v: v <= OBJECT_MASS_MAX, f"{{v:g}} kg is over {OBJECT_MASS_MAX:g} kg, "
                                   "more than this robot could carry (kilograms, not grams)")] = Field(
        gt=0, description="kg")


class Mocap(_Strict):
    """The external motion-capture system."""

    driver: str = Field("vicon", description="motioncapture's system type (vicon, optitrack, qualisys, ...) "
                                             "or sitl")
    hostname: Annotated[str, _given("the mocap server's host name")] = Field(
        description="the mocap server (motioncapture) or tcp://HOST:PORT (sitl)")
    robot_body: Annotated[str, _given("the robot's rigid-body name")] = Field(description="the robot's rigid-body name")
    objects: dict[str, MocapObject] = Field(default_factory=dict, description="object name → rigid body")
    max_age: Annotated[Float, _within(lambda v: v <= MOCAP_AGE_MAX, f"{{v:g}} s is over the flight unit's own "
                                      f"{MOCAP_AGE_MAX:g} s limit on a pose's age (seconds, not milliseconds)")] = (
        Field(0.1, gt=0, description="s, a pose older than this is not tracked"))

    @model_validator(mode="after")
    def _bodies(self) -> Mocap:
        owner = {self.robot_body: "the robot's (mocap.robot_body)"}
        out: list[tuple[tuple[str | int, ...], str]] = []
        for name, obj in self.objects.items():  # one body's pose would be given to both
            if obj.body in owner:
                out.append((("objects", name, "body"), f"rigid body '{obj.body}' is {owner[obj.body]} already"))
            else:
                owner[obj.body] = f"{name}'s"
        if out:
            raise _Problems(out)
        return self


class Geofence(_Strict):
    min: Vec3 = (-3.0, -3.0, 0.0)
    """m, world frame (x forward, y left, z up)."""
    max: Vec3 = (3.0, 3.0, 2.5)

    @model_validator(mode="after")
    def _ordered(self) -> Geofence:
        if any(lo >= hi for lo, hi in zip(self.min, self.max, strict=True)):
            raise ValueError(f"geofence min {self.min} must be below max {self.max} on every axis")
        return self

    def contains(self, point: Sequence[float]) -> bool:
        """Whether ``point`` is inside, bounds included: (x, y, z), or (x, y) for the ground plan."""
        return all(lo <= float(v) <= hi for v, lo, hi in zip(point, self.min, self.max, strict=False))


class Safety(_Strict):
    """The limits the runner checks and the flight unit enforces, sent to it as parameters at pre-flight
    (:meth:`params`; docs/robot.md, "Failsafes")."""

    battery_min: Annotated[Float, _within(lambda v: v >= BATTERY_MIN_LOW, f"{{v:g}} V is under {BATTERY_MIN_LOW:g} V: "
                                          "no battery the unit flies on is that low, so arming would not "
                                          "check it (volts)")] = Field(20.0, description="V, no arming below")
    geofence: Geofence = Geofence()
    link_hold: Annotated[Float, _within(lambda v: v >= LINK_HOLD_MIN, f"{{v:g}} s is under {LINK_HOLD_MIN:g} s: "
                                        f"the unit would hold at a few late {CONTROL_TICK * 1000:g} ms ticks "
                                        "(seconds, not milliseconds)"), _within(
        lambda v: v <= LINK_LAND_MAX, f"{{v:g}} s is over {LINK_LAND_MAX:g} s, the longest link_land (seconds, not "
        "milliseconds)")] = Field(0.5, gt=0, description="s without a setpoint before the unit holds position")
    link_land: Annotated[Float, _within(lambda v: v <= LINK_LAND_MAX, f"{{v:g}} s is over {LINK_LAND_MAX:g} s: the "
                                        "unit would hover on its own that long before it lands (seconds, not "
                                        "milliseconds)")] = Field(
        3.0, gt=0, description="s without a setpoint before it lands and disarms")
    land_speed: Annotated[Float, _within(lambda v: v <= LAND_SPEED_MAX, f"{{v:g}} m/s is over {LAND_SPEED_MAX:g} "
                                         "m/s (metres per second, not cm/s)"), _within(
        lambda v: v >= LAND_SPEED_MIN, f"{{v:g}} m/s is under {LAND_SPEED_MIN:g} m/s: the unit's own landing "
        "from the fence's top would take minutes")] = Field(0.7, description="m/s, descent of the flight unit's own "
                                                                     "landing")

    @model_validator(mode="after")
    def _order(self) -> Safety:
        if self.link_land <= self.link_hold:
            raise ValueError("link_land must be longer than link_hold")
        return self

    def params(self) -> dict[str, float]:
        """The flight unit's parameters that hold these limits (PARAM_SET at pre-flight, docs/robot.md
        "Failsafes"): name (at most 16 characters, MAVLink's) → value, SI units."""
        lo, hi = self.geofence.min, self.geofence.max
        fence = {f"AH_FENCE_{end}_{a}": float(v) for end, vs in (("MIN", lo), ("MAX", hi))
                 for a, v in zip("XYZ", vs, strict=True)}
        return {"AH_LINK_HOLD": self.link_hold, "AH_LINK_LAND": self.link_land, "AH_LAND_SPEED": self.land_speed,
                "AH_BATT_MIN": self.battery_min, **fence}

    def with_params(self, values: Mapping[str, float]) -> Safety:
        """These limits with the parameters ``values`` (names of :meth:`params`) changed, checked as the
        robot file's are; raises ValidationError (or KeyError for a name that is none of them)."""
        current = self.params()
        p = {**current, **values}
        if unknown := set(p) - set(current):
            raise KeyError(", ".join(sorted(unknown)))
        return Safety.model_validate({
            "battery_min": p["AH_BATT_MIN"], "link_hold": p["AH_LINK_HOLD"], "link_land": p["AH_LINK_LAND"],
            "land_speed": p["AH_LAND_SPEED"], "geofence": {"min": [p[f"AH_FENCE_MIN_{a}"] for a in "XYZ"],
                                                         "max": [p[f"AH_FENCE_MAX_{a}"] for a in "XYZ"]}})


class RobotFile(_Strict):
    """A robot connection file."""

    robot: str = Field("aerohumanoid", description="a name for the report")
    flight_unit: FlightUnitLink
    servos: Servos
    mocap: Mocap
    camera: Camera | None = None
    safety: Safety = Safety()
    _file: str = PrivateAttr("<robot>")
    """The file it was loaded from (:func:`load_robot_file`): no key of the file, so a ``file:`` key is an
    unknown key like any other."""
    _root: Node | None = PrivateAttr(None)
    """The file's YAML nodes, for the positions of the checks made after loading (:func:`servo_map_errors`)."""

    @property
    def file(self) -> str:
        return self._file

    @property
    def base_dir(self) -> Path:
        return Path(self.file).parent


SERVO_GROUPS = ("neck", "arm", "leg", "gripper")
"""The model's link groups whose joints are driven by a servo of the robot file's map."""


def servo_joints(params: Any) -> dict[str, str]:
    """The joints of ``params``'s model (a ``RobotParams``) that need a servo in ``servos.joints``, in
    the model's order, each with its link group (one of :data:`SERVO_GROUPS`; ``gripper``: a finger)."""
    from aerohumanoid.control.model import build_model

    return {lk.name: lk.group for lk in build_model(params).links[1:] if lk.group in SERVO_GROUPS}


def servo_map_errors(cfg: RobotFile, joints: Mapping[str, str]) -> list[MissionError]:
    """The servo map's mistakes, each at its place in the file: a joint name the model (``joints``:
    :func:`servo_joints`) does not have, which a typo makes (the real joint is then unmapped, and
    this entry would be ignored); a servo id given to two joints, or to a gripper's servo and a joint
    or another gripper (both would drive one servo); a name in ``servos.grippers`` that is no finger
    of the model (a typo: the held-object check would watch one finger, or none)."""
    root = cfg._root

    def error(message: str, *keys: str | int) -> MissionError:
        line, col = (1, 1) if root is None else _locate(root, ("servos", *keys))
        return MissionError(message, cfg.file, line, col)

    out = []
    owner: dict[int, str] = {}
    for name, servo in cfg.servos.joints.items():
        if name not in joints:
            out.append(error(f"servos.joints.{name}: the model has no such joint with a servo (its joints: "
                             f"{', '.join(joints)})", "joints", name))
        if servo.id in owner:
            out.append(error(f"servos.joints.{name}.id: servo {servo.id} is {owner[servo.id]}'s already",
                             "joints", name, "id"))
        else:
            owner[servo.id] = name
    fingers = [n for n, group in joints.items() if group == "gripper"]
    for i, name in enumerate(cfg.servos.grippers):
        if name not in fingers:
            out.append(error(f"servos.grippers.{i}: {name} is no finger joint of the model (its fingers: "
                             f"{', '.join(fingers) or 'none'})", "grippers", i))
    for name, grip in cfg.servos.gripper_servos.items():
        if grip.id in owner:
            out.append(error(f"servos.gripper_servos.{name}.id: servo {grip.id} is {owner[grip.id]}'s already",
                             "gripper_servos", name, "id"))
        else:
            owner[grip.id] = name
    return out


def _locate(root: Node, loc: tuple[Any, ...]) -> tuple[int, int]:
    node = root
    pos = (root.line, root.col)
    for part in loc:
        if node.kind == "map" and isinstance(part, str) and part in node.value:
            pos = node.key_pos(part)
            node = node.value[part]
        elif node.kind == "seq" and isinstance(part, int) and part < len(node.value):
            node = node.value[part]
            pos = (node.line, node.col)
        else:
            break
    return pos


def load_robot_file(path: str | Path) -> RobotFile:
    """Read and check a robot file; raises MissionInvalid with every problem at its line. Read as a
    mission file is (mission/checkutil.py's read_text): a FIFO or a device is refused unread, a file
    over its size bound too."""
    from aerohumanoid.mission.checkutil import read_text

    file = str(path)
    root = load_nodes(read_text(path, "a robot file is a YAML text file"), file)
    data = plain(root)
    if not isinstance(data, dict):
        raise MissionInvalid([MissionError("a robot file is a mapping", file, root.line, root.col)])
    try:
        cfg = RobotFile.model_validate(data)
        cfg._file, cfg._root = file, root
        return cfg
    except ValidationError as e:
        errors = []
        for err in e.errors():
            loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p.startswith("function-")))
            cause = err.get("ctx", {}).get("error")
            found = cause.items if isinstance(cause, _Problems) else [((), err["msg"].removeprefix("Value error, "))]
            for keys, msg in found:  # a model's check: each problem at the key it names
                line, col = _locate(root, (*loc, *keys))
                where = ".".join(str(p) for p in (*loc, *keys))
                errors.append(MissionError(f"{where}: {msg}" if where else msg, file, line, col))
        raise MissionInvalid(errors) from None
