"""The humanoid's KRS servos and foot force sensors on the STM32H7 board, through JSK's ``rcb4``.

A ``ServoBus`` (see docs/robot.md) over ``rcb4.armh7interface.ARMH7Interface`` (rcb4 0.1.6). The
calls used, and what they do there:

* ``ARMH7Interface(timeout=0.1)``; ``open(port, baudrate=1000000, timeout=0.01)`` (raises
  ``serial.SerialException`` after its retries, ``RuntimeError`` on a firmware mismatch, returns
  True) or ``auto_open()`` (the first FTDI 0403:6001 port; returns False if none opens); ``close()``;
* ``search_servo_ids()``: (N,) array of the servo ids that answered the board's scan;
* ``angle_vector(av=None, servo_ids=None, velocity=127)``: without ``av``, the current angles in
  **degrees** of ``servo_ids`` (in that order); with ``av`` (degrees), the targets, reached in
  ``velocity`` frames of 10 ms (the firmware's FRAME_SCALE; the library clamps it to at most 255).
  Degrees are the library's: pulse = 7500 + deg × 4000/135, so ±135° is the servo's whole range.
  The library drops targets for servos that are free (not held);
* ``hold(servo_ids)`` / ``free(servo_ids)``: stiffness on / off;
* ``read_jointbase_sensor_ids()``: ids of the joint-base sensor boards found;
  ``read_jb_cstruct(id)``: that board's ``SensorbaseStruct`` with ``wrench`` ([Fz in grams-force,
  Mx, My in N·mm], the HSFPAR003A calibration) and ``force`` (4 channels computed from the ADC).

Angles: a joint's angle (rad, the model's convention, control/model.py) is
``q = direction × servo + offset`` with ``servo`` the rcb4 angle in rad, so the target sent is
``servo = direction × (q − offset)``. The servo map (joint name → id, direction ±1, offset rad)
comes from the robot file.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

SERVO_RANGE_DEG = 135.0
"""± degrees the KRS servos reach (rcb4: pulse 7500 ± 4000 = ± 135°)."""
FRAME_TIME = 0.010
"""s per rcb4 velocity frame (the kondoh7 firmware's FRAME_SCALE, 10 ms)."""
MAX_FRAMES = 255
"""Longest move one command can ask for (rcb4 clamps the frame count to 255: 2.55 s)."""
GRAMS_FORCE = 9.80665e-3
"""N per gram-force."""
SERVO_ID_MAX = 35
"""Highest ICS servo id the board drives (ids 0..35)."""
SENSOR_ID_MIN, SENSOR_ID_MAX = 38, 61
"""Joint-base sensor ids as ``read_jointbase_sensor_ids()`` lists them (rcb4: from 38, 24 boards)."""
ForceSource = Literal["wrench", "force"]
"""Which value of a sensor board is its force: ``wrench`` (calibrated Fz) or ``force`` (4 channels)."""


def _whole_in(value: Any, lo: int, hi: int) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, np.integer)) and lo <= value <= hi


class Rcb4Error(RuntimeError):
    """The servo board cannot be reached or refused a command; the message names the port."""


@dataclass(frozen=True)
class ServoSpec:
    """Where a joint's servo is and how its angle maps: q = direction × servo + offset."""

    id: int
    """rcb4 servo id (0–35)."""
    direction: int = 1
    """+1 or −1."""
    offset: float = 0.0
    """rad, joint angle when the servo is at 0."""

    def __post_init__(self) -> None:
        if not _whole_in(self.id, 0, SERVO_ID_MAX):
            raise ValueError(f"servo id must be a whole number 0..{SERVO_ID_MAX}, got {self.id!r}")
        if self.direction not in (1, -1) or isinstance(self.direction, bool):
            raise ValueError(f"servo direction must be +1 or -1, got {self.direction!r}")
        if isinstance(self.offset, bool) or not math.isfinite(float(self.offset)):
            raise ValueError(f"servo offset must be a finite number (rad), got {self.offset!r}")


@dataclass(frozen=True)
class GripperSpec:
    """A gripper's servo and its two positions (rad, rcb4 servo angle)."""

    id: int
    open: float
    closed: float

    def __post_init__(self) -> None:
        ServoSpec(self.id)  # same id check
        for name in ("open", "closed"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or abs(math.degrees(v)) > SERVO_RANGE_DEG:
                raise ValueError(f"gripper {name} must be within ±{SERVO_RANGE_DEG}° (rad), got {v}")


@dataclass(frozen=True)
class ForceSensorSpec:
    """A foot's force sensor board: its joint-base sensor id and which value gives the force."""

    id: int
    """Sensor id as ``read_jointbase_sensor_ids()`` lists it (38..61)."""
    source: ForceSource = "wrench"
    """``wrench``: the calibrated Fz (grams-force); ``force``: the sum of the 4 channels."""
    scale: float = GRAMS_FORCE
    """N per unit of ``source`` (for ``wrench``: 9.80665e-3, grams-force to newtons)."""

    def __post_init__(self) -> None:
        if not _whole_in(self.id, SENSOR_ID_MIN, SENSOR_ID_MAX):
            raise ValueError(f"force sensor id must be a whole number {SENSOR_ID_MIN}..{SENSOR_ID_MAX}, "
                             f"got {self.id!r}")
        if self.source not in ("wrench", "force"):
            raise ValueError(f"force sensor source must be 'wrench' or 'force', got {self.source!r}")
        if isinstance(self.scale, bool) or not (math.isfinite(float(self.scale)) and self.scale > 0):
            raise ValueError(f"force sensor scale must be positive (N per unit), got {self.scale!r}")


def _coerce(value: Any, cls: type, fields: Sequence[str]) -> Any:
    """``cls`` from an instance, a mapping of those fields or any object with those attributes (the
    robot file's typed models, robot/config.py). A mapping's other keys are refused, never dropped:
    a typo (``sorce:``) would leave its field at the default."""
    if isinstance(value, cls):
        return value
    if isinstance(value, Mapping):
        unknown = sorted(str(k) for k in value if k not in fields)
        if unknown:
            raise ValueError(f"{cls.__name__}: unknown key(s) {', '.join(unknown)} (known: {', '.join(fields)})")
        return cls(**dict(value))
    return cls(**{k: getattr(value, k) for k in fields if hasattr(value, k)})


def _default_factory() -> Any:
    try:
        from rcb4.armh7interface import ARMH7Interface
    except ImportError as e:
        raise Rcb4Error("the rcb4 library is not installed (pip install 'aerohumanoid[robot]')") from e
    return ARMH7Interface()


class Rcb4ServoBus:
    """``ServoBus`` over an rcb4 ``ARMH7Interface`` on ``port`` (None: ``auto_open``).

    ``servo_map``: joint name → :class:`ServoSpec` (or an object with ``id``, ``direction``,
    ``offset``, as the robot file's ``JointMap``, or a mapping of exactly those keys); ``grippers``:
    name → :class:`GripperSpec` (or ``GripperServo``); ``foot_sensors``: (left, right)
    :class:`ForceSensorSpec` (or ``FootSensor``). The robot file's models (robot/config.py) are
    taken as they are: their whole-number ids stay whole. ``default_frames``: frames of a move sent without a
    speed (1 = 10 ms: the servo goes at its own top speed, right for 100 Hz streaming);
    ``gripper_frames``: frames of a gripper move. ``interface_factory`` builds the interface
    (default: ``rcb4.armh7interface.ARMH7Interface()``, imported on :meth:`connect`).
    """

    def __init__(self, port: str | None, servo_map: Mapping[str, Any], *,
                 grippers: Mapping[str, Any] | None = None,
                 foot_sensors: tuple[Any, Any] | None = None, baudrate: int = 1_000_000,
                 default_frames: int = 1, gripper_frames: int = 30,
                 interface_factory: Callable[[], Any] | None = None) -> None:
        self.port = port
        self.servos: dict[str, ServoSpec] = {
            str(k): _coerce(v, ServoSpec, ("id", "direction", "offset")) for k, v in servo_map.items()}
        self.grippers: dict[str, GripperSpec] = {
            str(k): _coerce(v, GripperSpec, ("id", "open", "closed")) for k, v in (grippers or {}).items()}
        self.foot_sensors = None if foot_sensors is None else tuple(
            _coerce(s, ForceSensorSpec, ("id", "source", "scale")) for s in foot_sensors)
        if self.foot_sensors is not None and len(self.foot_sensors) != 2:
            raise ValueError("foot_sensors must be a (left, right) pair")
        owners: dict[int, str] = {}
        for name, spec in [*self.servos.items(), *self.grippers.items()]:
            if spec.id in owners:
                raise ValueError(f"servo id {spec.id} is given to both {owners[spec.id]!r} and {name!r}")
            owners[spec.id] = name
        for frames, what in ((default_frames, "default_frames"), (gripper_frames, "gripper_frames")):
            if isinstance(frames, bool) or not isinstance(frames, int) or not 1 <= frames <= MAX_FRAMES:
                raise ValueError(f"{what} must be a whole number 1..{MAX_FRAMES}, got {frames!r}")
        self.baudrate = int(baudrate)
        self.default_frames = default_frames
        self.gripper_frames = gripper_frames
        self._factory = interface_factory or _default_factory
        self._iface: Any = None
        self._present: set[int] = set()
        self._sensors: set[int] = set()
        self._last: dict[str, float] = {}
        self.last_frames: int | None = None
        """Frames of the last joint command sent (after clamping to 1..255)."""

    # -- connection ----------------------------------------------------------------------------
    @property
    def _where(self) -> str:
        return f"servo board {self.port or '(auto)'}"

    def _call(self, what: str, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except Rcb4Error:
            raise
        except Exception as e:  # serial.SerialException (timeouts), RuntimeError (firmware) …
            raise Rcb4Error(f"{self._where}: {what}: {type(e).__name__}: {e}") from None

    def connect(self) -> None:
        """Open the board and scan its servos and sensor boards; :class:`Rcb4Error` if it fails."""
        iface = self._factory()
        if self.port is None:
            ok = self._call("auto_open", iface.auto_open)
        else:
            ok = self._call("open", iface.open, self.port, baudrate=self.baudrate)
        if ok is not True:
            raise Rcb4Error(f"{self._where}: no ARMH7 board found" if self.port is None
                            else f"{self._where}: open failed")
        self._iface = iface
        self._present = {int(i) for i in self._call("search_servo_ids", iface.search_servo_ids)}
        self._sensors = {int(i) for i in self._call("read_jointbase_sensor_ids", iface.read_jointbase_sensor_ids)}
        self._last = {}

    def _need(self) -> Any:
        if self._iface is None:
            raise Rcb4Error(f"{self._where}: not connected")
        return self._iface

    def missing(self) -> list[str]:
        """Joint and gripper names whose servo did not answer the scan (sorted)."""
        self._need()
        return sorted(n for n, s in [*self.servos.items(), *self.grippers.items()] if s.id not in self._present)

    def missing_sensors(self) -> list[str]:
        """``left_foot`` / ``right_foot`` when that force sensor board was not found."""
        self._need()
        if self.foot_sensors is None:
            return []
        return [side for side, s in zip(("left_foot", "right_foot"), self.foot_sensors, strict=True)
                if s.id not in self._sensors]

    # -- joints --------------------------------------------------------------------------------
    def read_joints(self) -> dict[str, float]:
        """rad by joint name, of every mapped joint whose servo answers."""
        iface = self._need()
        names = [n for n, s in self.servos.items() if s.id in self._present]
        if not names:
            return {}
        ids = np.array([self.servos[n].id for n in names], dtype=int)
        deg = np.asarray(self._call("angle_vector", iface.angle_vector, servo_ids=ids), dtype=float)
        if deg.shape != (len(names),):
            raise Rcb4Error(f"{self._where}: angle_vector returned {deg.shape[0] if deg.ndim else 0} "
                            f"angles for {len(names)} servos")
        return {n: self.servos[n].direction * math.radians(d) + self.servos[n].offset
                for n, d in zip(names, deg.tolist(), strict=True)}

    def servo_degrees(self, targets: Mapping[str, float]) -> dict[str, float]:
        """rcb4 degrees of joint targets (rad); ValueError for unknown, missing, non-finite or
        out-of-range (±135°) targets."""
        out: dict[str, float] = {}
        for name, q in targets.items():
            spec = self.servos.get(name)
            if spec is None:
                raise ValueError(f"no servo for joint {name!r} in the servo map")
            if spec.id not in self._present:
                raise ValueError(f"joint {name!r}: servo {spec.id} does not answer")
            if isinstance(q, bool) or not math.isfinite(float(q)):
                raise ValueError(f"joint {name!r}: target must be a finite angle (rad), got {q!r}")
            deg = math.degrees(spec.direction * (float(q) - spec.offset))
            if abs(deg) > SERVO_RANGE_DEG + 1e-9:
                raise ValueError(f"joint {name!r}: target {float(q):.3f} rad is servo {deg:.1f}°, "
                                 f"beyond its ±{SERVO_RANGE_DEG:.0f}°")
            out[name] = deg
        return out

    def frames_for(self, targets: Mapping[str, float], speed: float | None) -> int:
        """rcb4 frames for a move to ``targets`` (rad) at ``speed`` (rad/s, the fastest joint's):
        ceil(max |Δq| / speed / 10 ms), clamped to 1..255; None: ``default_frames``.

        Δq is from the last target sent to each joint, or from its measured angle when none was
        sent since :meth:`connect` / :meth:`set_hold`.
        """
        if speed is None:
            return self.default_frames
        if isinstance(speed, bool) or not (math.isfinite(float(speed)) and speed > 0):
            raise ValueError(f"speed must be a positive number (rad/s), got {speed!r}")
        unknown = [n for n in targets if n not in self._last]
        start = dict(self._last)
        if unknown:
            start.update(self.read_joints())
        dq = max((abs(float(q) - start[n]) for n, q in targets.items() if n in start), default=0.0)
        return int(min(MAX_FRAMES, max(1, math.ceil(dq / float(speed) / FRAME_TIME - 1e-9))))

    def send_joints(self, targets: Mapping[str, float], speed: float | None = None) -> None:
        """Send joint targets (rad); ``speed`` rad/s for the joint that moves most (all arrive
        together), None for ``default_frames``. Moves longer than 2.55 s are sent as 2.55 s
        (the library's limit): ask in steps. Held servos only move (a free one ignores it)."""
        iface = self._need()
        if not targets:
            return
        deg = self.servo_degrees(targets)
        frames = self.frames_for(targets, speed)
        names = list(deg)
        ids = np.array([self.servos[n].id for n in names], dtype=int)
        self._call("angle_vector", iface.angle_vector, np.array([deg[n] for n in names]), ids, velocity=frames)
        self.last_frames = frames
        self._last.update({n: float(targets[n]) for n in names})

    def set_hold(self, hold: bool) -> None:
        """Every answering servo (grippers too) stiff (True) or free (False)."""
        iface = self._need()
        ids = sorted(s.id for s in [*self.servos.values(), *self.grippers.values()] if s.id in self._present)
        if ids:
            self._call("hold" if hold else "free", iface.hold if hold else iface.free, ids)
        self._last = {}  # held where they stand: the next move starts from the measured angles

    def set_grippers(self, closed: bool) -> None:
        """Both grippers to their closed (True) or open position, in ``gripper_frames``."""
        iface = self._need()
        specs = [s for s in self.grippers.values() if s.id in self._present]
        if not specs:
            return
        deg = np.array([math.degrees(s.closed if closed else s.open) for s in specs])
        self._call("angle_vector", iface.angle_vector, deg, np.array([s.id for s in specs], dtype=int),
                   velocity=self.gripper_frames)

    # -- sensors -------------------------------------------------------------------------------
    def read_foot_forces(self) -> tuple[float, float]:
        """N (left, right) normal force on each foot's sensor."""
        iface = self._need()
        if self.foot_sensors is None:
            raise Rcb4Error(f"{self._where}: no foot force sensors configured")
        out = []
        for side, spec in zip(("left", "right"), self.foot_sensors, strict=True):
            if spec.id not in self._sensors:
                raise Rcb4Error(f"{self._where}: {side} foot force sensor {spec.id} was not found")
            s = self._call("read_jb_cstruct", iface.read_jb_cstruct, spec.id)
            raw = float(s.wrench[0]) if spec.source == "wrench" else float(np.sum(s.force))
            out.append(raw * spec.scale)
        return out[0], out[1]

    def close(self) -> None:
        """Close the serial port (the servos keep their last state)."""
        if self._iface is not None:
            try:
                self._iface.close()
            finally:
                self._iface = None


__all__ = ["FRAME_TIME", "GRAMS_FORCE", "MAX_FRAMES", "SENSOR_ID_MAX", "SENSOR_ID_MIN", "SERVO_ID_MAX",
           "SERVO_RANGE_DEG", "ForceSensorSpec", "ForceSource", "GripperSpec", "Rcb4Error", "Rcb4ServoBus", "ServoSpec"]
