"""Ground locomotion numerics (paper III-B, III-C): the vertical-acceleration clamps, the wheel contact
target, and contact checks from the pose. Pure functions of the parameters, the model and the state.

r̈_z is the commanded vertical acceleration of flight control, gravity included (g = hover):

- leg mode (eq. 16): α_stable g < r̈_z < g — thrust unloads the legs but never lifts the robot off;
- wheel mode (eq. 19): β_stable g < r̈_z < g, with the contact force feedback of eq. 17–18 on.
"""

from __future__ import annotations

import math

import numpy as np

from aerohumanoid.control.model import FEET_AND_WHEELS, RobotModel, rotation
from aerohumanoid.control.params import GRAVITY, RobotParams

CONTACT_TARGET_FRACTION = 0.15
"""of the robot's weight: the wheels' target contact force f_thresh (eq. 18), ≈ 4.9 N of 32.8 N.
It must lie below 1 − β_stable = 0.25 of the weight, which is all that the clamp leaves to the wheels."""
LIFT_MARGIN = 0.02
"""of g: the upper clamp stays this much below g, so noise and a stance leg's push cannot lift off."""


def leg_accel_limits(params: RobotParams, assist: float) -> tuple[float, float]:
    """(lo, hi) m/s², the leg-mode clamp of eq. 16: lo = α_stable g, hi = ``assist`` g ≤ (1 − margin) g.

    ``assist``: the share of the weight thrust carries when the z reference is above (the clamp's top).
    """
    lo = params.control.alpha_stable * GRAVITY
    hi = min(assist, 1.0 - LIFT_MARGIN) * GRAVITY
    if not lo < hi:
        raise ValueError(f"assist {assist} must exceed alpha_stable {params.control.alpha_stable}")
    return lo, hi


def wheel_accel_limits(params: RobotParams) -> tuple[float, float]:
    """(lo, hi) m/s², the wheel-mode clamp of eq. 19: β_stable g < r̈_z < (1 − margin) g."""
    return params.control.beta_stable * GRAVITY, (1.0 - LIFT_MARGIN) * GRAVITY


def contact_target(params: RobotParams) -> float:
    """N, f_thresh: the total wheel contact force that eq. 18 holds."""
    return CONTACT_TARGET_FRACTION * params.weight


def world_rotation(rpy: np.ndarray) -> np.ndarray:
    """(3, 3) CoG frame → world, Z-Y-X Euler ``rpy`` rad."""
    r, p, y = (float(v) for v in rpy)
    return rotation((0, 0, 1), y) @ rotation((0, 1, 0), p) @ rotation((1, 0, 0), r)


def sole_clearance(model: RobotModel, joints: dict[str, float], rpy: np.ndarray) -> float:
    """m, how far the soles' lowest corner is above the wheels' lowest point, with the joints at
    ``joints`` and the CoG frame at attitude ``rpy``. On a flat floor the lowest points touch: > 0
    means only the wheels can, ≈ 0 that the soles are down (wheels and sole bottom are level then)."""
    r, p, _ = (float(v) for v in rpy)  # world_rotation(rpy)'s bottom row: yaw moves no height
    cp = math.cos(p)
    rows = model.heights_of(FEET_AND_WHEELS, joints, (-math.sin(p), cp * math.sin(r), cp * math.cos(r)))
    g, index = model.geometry, model.index
    soles = []
    for side in ("l", "r"):  # as RobotModel.sole_corners, heights only
        (a, b, c), h = rows[index[f"{side}_foot"]]
        for dx in (-g.foot[0] / 2, g.foot[0] / 2):
            for dy in (-g.foot[1] / 2, g.foot[1] / 2):
                soles.append(h + a * (g.foot_forward + dx) + b * dy - c * g.ankle_height)
    wheels = min(rows[index[n]][1] for n in FEET_AND_WHEELS[2:])  # as RobotModel.wheel_contacts
    return min(soles) - (wheels - model.params.humanoid.heel_height)


def sole_tilt(model: RobotModel, joints: dict[str, float], rpy: np.ndarray) -> float:
    """rad, the larger of the two soles' tilt from horizontal (0: both flat)."""
    Ts = model.link_transforms(joints)
    R = world_rotation(rpy)
    tilts = []
    for side in ("l", "r"):
        z = R @ Ts[model.index[f"{side}_foot"]][:3, 2]
        tilts.append(math.acos(min(1.0, max(-1.0, float(z[2])))))
    return max(tilts)


class RollBalance:
    """Shares the contact force equally between the left and right heel (wheel mode).

    On the wheels the ground resists roll, so the attitude loop's roll integrator, chasing an IMU
    bias of a few mrad, would push one side's wheels down and lift the other's. This slow feedback
    moves the roll target until both heel sensors read the same: roll += gain dt (f_l − f_r)/(f_l + f_r).
    A positive roll raises the left (+y) side, unloading it. Units: rad, N, s.
    """

    def __init__(self, roll: float = 0.0, gain: float = 0.05, limit: float = 0.05) -> None:
        self.roll = float(roll)
        self.gain = gain
        """rad/s at a full imbalance (all of the force on one side)."""
        self.limit = limit
        """rad, bound on the roll target."""

    def update(self, left: float, right: float, dt: float) -> float:
        """rad, the roll target after one tick with heel forces ``left``, ``right`` N."""
        total = left + right
        if total > 0.5:
            self.roll = min(max(self.roll + self.gain * dt * (left - right) / total, -self.limit), self.limit)
        return self.roll
