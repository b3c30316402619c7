"""The flight unit's MAVLink 2 wire, shared by the runner's link and the SITL (docs/robot.md, "Messages").

Frames: MAVLink's LOCAL_NED (x forward, y right, z down) and FRD body axes; the missions' world frame
is x forward, y left, z up (docs/missions.md). Both pairs differ by a half turn about x, so a
position (x, y, z) is (x, −y, −z) on the wire and an attitude (roll, pitch, yaw) is (roll, −pitch, −yaw).
"""

from __future__ import annotations

import math
import os

os.environ.setdefault("MAVLINK20", "1")  # pymavlink reads it at import: MAVLink 2 framing (and signing)

import numpy as np  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from aerohumanoid.control.types import FlightMode, Mode  # noqa: E402

FLIGHT_UNIT_SYSID = 1
FLIGHT_UNIT_COMPID = mavlink.MAV_COMP_ID_AUTOPILOT1
RUNNER_SYSID = 245
"""The runner's system id by default (a ground-control id); the only one the flight unit obeys."""
RUNNER_COMPID = mavlink.MAV_COMP_ID_MISSIONPLANNER

# custom_mode of HEARTBEAT and MAV_CMD_DO_SET_MODE's param2: flight mode | locomotion mode << 8
FLIGHT_OFF, FLIGHT_POSE, FLIGHT_LAND = 0, 1, 2
"""Rotors stopped; pose control on the runner's setpoint; the flight unit's own landing (failsafe, stop)."""
FLIGHT_HOLD = 3
"""Link lost (no setpoint for 0.5 s): the flight unit holds the position where it lost it."""
LOCOMOTION = {Mode.LEG: 0, Mode.WHEEL: 1, Mode.AIR: 2}
LOCOMOTION_OF = {v: k for k, v in LOCOMOTION.items()}
FLIGHT_NAMES = {FLIGHT_OFF: "off", FLIGHT_POSE: "pose", FLIGHT_LAND: "land", FLIGHT_HOLD: "hold"}

# The small dialect (docs/robot.md): command ids in MAVLink's user range, and named debug values.
CMD_SET_CLUTCH = mavlink.MAV_CMD_USER_1
"""param1: 1 lock / 0 release; param2: rad, clutch angle (torso pitch − flight-unit pitch)."""
CMD_RESET_INTEGRATORS = mavlink.MAV_CMD_USER_2
"""param1: a request number; the flight unit resets its integrators once per new number."""
LIMITS_NAME = "AH_LIMITS"
"""DEBUG_VECT with the setpoint's extras: x, y = a_z limits (m/s², NaN: none), z = contact target (N, NaN)."""
CONTACT_NAME = "AH_FOOT"
"""NAMED_VALUE_FLOAT: N, the heel sensors' total (wheel-mode contact feedback, paper eq. 18)."""
ACTUATORS = 7
"""ACTUATOR_OUTPUT_STATUS.actuator[0:7]: thrust 1–3 (N), vectoring angle 1–3 (rad), clutch angle (rad)."""

POSITION_TYPE_MASK = (mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
                      | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)
"""SET_POSITION_TARGET_LOCAL_NED: position, velocity and yaw are given."""
ATTITUDE_TYPE_MASK = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                      | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                      | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
                      | mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE)
"""SET_ATTITUDE_TARGET: the attitude quaternion only (the unit is fully actuated)."""


def custom_mode(flight: int, mode: Mode) -> int:
    return flight | LOCOMOTION[mode] << 8


def split_mode(custom: int) -> tuple[int, Mode]:
    return custom & 0xFF, LOCOMOTION_OF.get(custom >> 8 & 0xFF, Mode.LEG)


def flight_of(mode: FlightMode) -> int:
    return FLIGHT_POSE if mode is FlightMode.POSE else FLIGHT_OFF


def to_ned(v: np.ndarray) -> tuple[float, float, float]:
    """World (x fwd, y left, z up) → NED (also for velocities)."""
    return float(v[0]), -float(v[1]), -float(v[2])


def from_ned(x: float, y: float, z: float) -> np.ndarray:
    return np.array([x, -y, -z], float)


def rpy_to_frd(rpy: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of the CoG frame (world z up) → the same attitude in NED/FRD (and back)."""
    return float(rpy[0]), -float(rpy[1]), -float(rpy[2])


def quaternion_wxyz(roll: float, pitch: float, yaw: float) -> list[float]:
    """MAVLink's quaternion order (w, x, y, z) of Z-Y-X Euler angles."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


def euler_of(q: list[float] | np.ndarray) -> tuple[float, float, float]:
    """Z-Y-X Euler angles (roll, pitch, yaw) of a (w, x, y, z) quaternion."""
    w, x, y, z = (float(v) for v in q)
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def xyzw_to_rpy(q: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) of an (x, y, z, w) quaternion (motion capture's order)."""
    return np.array(euler_of([q[3], q[0], q[1], q[2]]))


def rpy_to_xyzw(rpy: np.ndarray) -> np.ndarray:
    w, x, y, z = quaternion_wxyz(float(rpy[0]), float(rpy[1]), float(rpy[2]))
    return np.array([x, y, z, w])


def nan_or(value: float | None) -> float:
    return math.nan if value is None else float(value)


def value_or_none(v: float) -> float | None:
    return None if math.isnan(v) else float(v)


def text_of(field: str | bytes) -> str:
    """A MAVLink char[N] field (pymavlink gives str or bytes, NUL-padded) as text."""
    text = field if isinstance(field, str) else bytes(field).decode(errors="replace")
    return text.split("\x00", 1)[0]
