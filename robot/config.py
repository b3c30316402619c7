"""The robot connection file (docs/robot.md, "The robot file"): where each device is and the safety limits.

Loaded like a mission file: safe YAML with positions, unknown keys are errors, and every problem is
a ``FILE:LINE:COL: error: ...`` line (:class:`~aerohumanoid.mission.errors.MissionInvalid`).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, field_validator, model_validator

from aerohumanoid.mission.errors import MissionError, MissionInvalid
from aerohumanoid.mission.yamlnodes import Node, load_nodes, plain

Vec3 = tuple[float, float, float]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class FlightUnitLink(_Strict):
    """The M5Stack flight unit's MAVLink 2 link."""

    link: str = Field(description="pymavlink address: udpout:HOST:PORT, udpin:HOST:PORT or a serial device")
    baud: int = Field(921600, gt=0, description="serial only")
    system_id: int = Field(1, ge=1, le=255, description="the flight unit's MAVLink system id")
    runner_system_id: int = Field(245, ge=1, le=255, description="the runner's id; the only one obeyed")
    signing_key: str | None = Field(None, description="64 hex digits: MAVLink 2 signing on (None: off)")
    heartbeat_timeout: float = Field(3.0, gt=0, description="s, pre-flight wait for the first HEARTBEAT")

    @field_validator("signing_key")
    @classmethod
    def _hex_key(cls, v: str | None) -> str | None:
        if v is not None and not re.fullmatch(r"[0-9a-fA-F]{64}", v):
            raise ValueError("signing_key must be 64 hex digits (32 bytes)")
        return v

    def key_bytes(self) -> bytes | None:
        return bytes.fromhex(self.signing_key) if self.signing_key else None


class JointMap(_Strict):
    """One KRS servo: its ICS id, direction and zero offset (joint = direction × servo + offset)."""

    id: int = Field(ge=0, le=35)
    direction: Literal[1, -1] = 1
    offset: float = Field(0.0, description="rad")


class Servos(_Strict):
    """The STM32H7 board with the KRS servos and the foot force sensors."""

    driver: Literal["rcb4", "sitl"] = "rcb4"
    port: str = Field(description="serial device (rcb4) or tcp://HOST:PORT (sitl)")
    baud: int = Field(1250000, gt=0)
    joints: dict[str, JointMap] = Field(default_factory=dict, description="joint name → servo")
    grippers: tuple[str, ...] = Field(("l_finger", "r_finger"),
                                      description="finger joints whose stall says an object is held")
    gripper_servos: dict[str, dict[str, float]] = Field(
        default_factory=dict, description="rcb4: gripper name → {id, open, closed} (robot/rcb4_bus.py)")
    foot_sensors: tuple[dict[str, Any], dict[str, Any]] | None = Field(
        None, description="rcb4: (left, right) force sensors {id, source, scale} (robot/rcb4_bus.py)")
    at_end: Literal["hold", "free"] = Field(
        "hold", description="servos after the run, once the unit is disarmed on the ground: hold (a standing "
        "robot stays standing) or free (torque off: it folds where it stands)")


class Camera(_Strict):
    """The head stereo camera, opened with cv2.VideoCapture."""

    source: str | int = Field(description="device index, /dev/videoN or a stream URL")
    layout: Literal["side_by_side", "two_devices"] = "side_by_side"
    right: str | int | None = Field(None, description="the right camera's source (two_devices)")
    calibration: str | None = Field(None, description="stereo calibration file (docs/calibration.md)")
    max_age: float = Field(0.5, gt=0, description="s, an older newest pair fails the look (a stale camera)")
    latency: float = Field(0.0, ge=0, le=1.0, description="s from exposure to the pair's arrival: a pair is "
                           "posed by the robot's state that long before it arrived")


class MocapObject(_Strict):
    """An object tracked by motion capture, as behaviours see it (``ctx.world_objects``)."""

    body: str = Field(description="its rigid-body name in the motion-capture system")
    size: Vec3 = Field(description="m, full extents along the object's x, y, z")
    mass: float = Field(gt=0, description="kg")


class Mocap(_Strict):
    """The external motion-capture system."""

    driver: str = Field("vicon", description="motioncapture's system type (vicon, optitrack, qualisys, ...) "
                                             "or sitl")
    hostname: str = Field(description="the mocap server (motioncapture) or tcp://HOST:PORT (sitl)")
    robot_body: str = Field(description="the robot's rigid-body name")
    objects: dict[str, MocapObject] = Field(default_factory=dict, description="object name → rigid body")
    max_age: float = Field(0.1, gt=0, description="s, a pose older than this is not tracked")


class Geofence(_Strict):
    min: Vec3 = (-3.0, -3.0, 0.0)
    """m, world frame (x forward, y left, z up)."""
    max: Vec3 = (3.0, 3.0, 2.5)

    @model_validator(mode="after")
    def _ordered(self) -> Geofence:
        if any(lo >= hi for lo, hi in zip(self.min, self.max, strict=True)):
            raise ValueError(f"geofence min {self.min} must be below max {self.max} on every axis")
        return self


class Safety(_Strict):
    """The limits the runner checks and the flight unit enforces (docs/robot.md, "Failsafes")."""

    battery_min: float = Field(20.0, gt=0, description="V, no arming below")
    geofence: Geofence = Geofence()
    link_hold: float = Field(0.5, gt=0, description="s without a setpoint before the unit holds position")
    link_land: float = Field(3.0, gt=0, description="s without a setpoint before it lands and disarms")
    land_speed: float = Field(0.7, gt=0, description="m/s, descent of the flight unit's own landing")

    @model_validator(mode="after")
    def _order(self) -> Safety:
        if self.link_land <= self.link_hold:
            raise ValueError("link_land must be longer than link_hold")
        return self


class RobotFile(_Strict):
    """A robot connection file."""

    robot: str = Field("aerohumanoid", description="a name for the report")
    flight_unit: FlightUnitLink
    servos: Servos
    mocap: Mocap
    camera: Camera | None = None
    safety: Safety = Safety()
    file: str = Field("<robot>", exclude=True)
    _root: Node | None = PrivateAttr(None)
    """The file's YAML nodes, for the positions of the checks made after loading (:func:`servo_map_errors`)."""

    @property
    def base_dir(self) -> Path:
        return Path(self.file).parent


SERVO_GROUPS = ("neck", "arm", "leg", "gripper")
"""The model's link groups whose joints are driven by a servo of the robot file's map."""


def servo_joints(params: Any) -> list[str]:
    """The joints of ``params``'s model (a ``RobotParams``) that need a servo in ``servos.joints``."""
    from aerohumanoid.control.model import build_model

    return [lk.name for lk in build_model(params).links[1:] if lk.group in SERVO_GROUPS]


def servo_map_errors(cfg: RobotFile, joints: list[str]) -> list[MissionError]:
    """The servo map's mistakes, each at its place in the file: a joint name the model (``joints``:
    :func:`servo_joints`) does not have, which a typo makes (the real joint is then unmapped, and
    this entry would be ignored), and a servo id given to two joints (both would drive one servo)."""
    root = cfg._root
    node = None if root is None else root.get("servos")
    node = None if node is None else node.get("joints")

    def at(*keys: str) -> tuple[int, int]:
        n = node
        pos = (0, 0) if n is None else (n.line, n.col)
        for key in keys:
            if n is None or n.kind != "map":
                break
            pos, n = n.key_pos(key), n.get(key)
        return pos

    out = []
    known = set(joints)
    owner: dict[int, str] = {}
    for name, servo in cfg.servos.joints.items():
        if name not in known:
            out.append(MissionError(f"servos.joints.{name}: the model has no such joint with a servo (its joints: "
                                    f"{', '.join(joints)})", cfg.file, *at(name)))
        if servo.id in owner:
            out.append(MissionError(f"servos.joints.{name}.id: servo {servo.id} is {owner[servo.id]}'s already",
                                    cfg.file, *at(name, "id")))
        else:
            owner[servo.id] = name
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
    """Read and check a robot file; raises MissionInvalid with every problem at its line."""
    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise MissionInvalid([MissionError(f"cannot read the robot file: {e}", file)]) from None
    root = load_nodes(text, file)
    data = plain(root)
    if not isinstance(data, dict):
        raise MissionInvalid([MissionError("a robot file is a mapping", file, root.line, root.col)])
    try:
        cfg = RobotFile.model_validate({**data, "file": file})
        cfg._root = root
        return cfg
    except ValidationError as e:
        errors = []
        for err in e.errors():
            loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p.startswith("function-")))
            line, col = _locate(root, loc)
            where = ".".join(str(p) for p in loc)
            msg = err["msg"].removeprefix("Value error, ")
            errors.append(MissionError(f"{where}: {msg}" if where else msg, file, line, col))
        raise MissionInvalid(errors) from None
