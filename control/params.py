"""The robot's parameters (control/robot.yaml) as frozen pydantic models loaded from YAML.

Unknown keys are errors, so a typo in a mission's ``robot:`` override is reported, not ignored.
:class:`FrozenModel` and :func:`deep_merge` are shared with the flight gains (control/flight.py).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from aerohumanoid.control.types import Mode
from aerohumanoid.control.yamlio import safe_load

DEFAULT_ROBOT_FILE = Path(__file__).with_name("robot.yaml")
GRAVITY = 9.80665  # m/s²

M = TypeVar("M", bound="FrozenModel")


def deep_merge(base: dict[str, Any], new: dict[str, Any]) -> dict[str, Any]:
    """A copy of ``base`` with ``new`` applied: nested mappings merge key by key, anything else is replaced."""
    out = dict(base)
    for key, value in new.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = value
    return out


class FrozenModel(BaseModel):
    """Base of the parameter and gain models: frozen, unknown keys are errors."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    def with_overrides(self: M, overrides: dict[str, Any]) -> M:
        """A copy with ``overrides`` (nested dict, same keys as the YAML) applied and re-validated."""
        return self.model_validate(deep_merge(self.model_dump(), overrides))


MASS_MAX = 100.0
"""kg, the most any of the robot's masses may be: a small humanoid's, not a mistaken unit (1e17 kg
passed the checks and failed building the world, its inertia out of float range)."""


class FlightUnitParams(FrozenModel):
    """The flight unit: its rotor layout (CoG frame, paper eq. 2) and its actuators' limits, the one
    source of both for the allocation, the flight controller and the orientation design."""

    mass: float = Field(gt=0, le=MASS_MAX)
    size: tuple[float, float, float]
    l: float = Field(gt=0, description="m, lateral offset of rotors 1, 2")
    d_f: float = Field(gt=0, description="m, front rotors ahead of the CoG")
    d_r: float = Field(gt=0, description="m, rear rotor behind the CoG")
    h: float = Field(description="m, rotor plane above the CoG")
    rotor_mass: float = Field(ge=0, le=MASS_MAX)
    thrust_min: float = Field(ge=0, description="N, least thrust of a rotor")
    thrust_max: float = Field(gt=0, allow_inf_nan=False, description="N, greatest thrust of a rotor")
    thrust_time_constant: float = Field(ge=0)
    thrust_noise: float = Field(ge=0, description="1σ relative thrust fluctuation")
    thrust_noise_time: float = Field(gt=0, description="s, its correlation time")
    reaction_torque_ratio: float
    rotor_spin: tuple[int, int, int]
    servo_torque: float = Field(gt=0)
    servo_speed: float = Field(gt=0)
    alpha_min: float = Field(allow_inf_nan=False, description="rad, vectoring servo range, atan2(par, perp)")
    alpha_max: float = Field(allow_inf_nan=False)

    @model_validator(mode="after")
    def _ordered_limits(self) -> FlightUnitParams:
        if not self.thrust_min <= self.thrust_max:
            raise ValueError(f"need 0 <= thrust_min <= thrust_max, got {self.thrust_min}, {self.thrust_max}")
        if not -math.pi <= self.alpha_min < 0.0 < self.alpha_max <= math.pi:  # what the allocation needs
            raise ValueError(f"need -π <= alpha_min < 0 < alpha_max <= π (rad), got {self.alpha_min:g}, "
                             f"{self.alpha_max:g}")
        return self

    def rotor_positions(self) -> np.ndarray:
        """(3, 3) m, rotor centres in the CoG frame (paper eq. 2)."""
        return np.array(
            [[self.d_f, self.l, self.h], [self.d_f, -self.l, self.h], [-self.d_r, 0.0, self.h]]
        )


class HumanoidParams(FrozenModel):
    mass: float = Field(gt=0, le=MASS_MAX)
    size: tuple[float, float, float]
    leg_joint_torque: float = Field(gt=0)
    arm_joint_torque: float = Field(gt=0)
    joint_speed: float = Field(gt=0)
    heel_height: float = Field(gt=0)


class ClutchParams(FrozenModel):
    """The clutch. ``angle_*`` rad are the paper's angles (IV-B) for reference: the ``transform``
    behaviour takes its angles from the clutch design (:func:`aerohumanoid.control.clutch.clutch_design`);
    ``angle_air`` is the posture :func:`~aerohumanoid.control.model.build_model` places the clutch pivot
    for, ``angle_leg`` the ``walk`` behaviour's."""

    angle_air: float = Field(description="rad, paper's air-mode clutch angle; the model's design posture")
    angle_leg: float = Field(description="rad, paper's leg-mode clutch angle (walk)")
    angle_wheel: float = Field(description="rad, paper's wheel-mode clutch angle (reference only)")
    torque: float = Field(gt=0, description="N·m, holding torque when locked")

    def angle(self, mode: Mode | str) -> float:
        """rad, the paper's clutch angle of locomotion mode ``mode`` ('air', 'leg', 'wheel')."""
        return float(getattr(self, f"angle_{Mode(mode).value}"))


class ControlParams(FrozenModel):
    rate: float = Field(ge=50.0, le=500.0, description="Hz, the control loop (the gains are the paper's, at "
                        "100 Hz; a tick of 1/rate s must stay within what they hold)")
    alpha_stable: float = Field(gt=0, lt=1)
    beta_stable: float = Field(gt=0, lt=1)

    @property
    def dt(self) -> float:
        return 1.0 / self.rate


class SensingParams(FrozenModel):
    position_noise: float = Field(ge=0)
    position_bias: float = Field(ge=0)
    velocity_filter: float = Field(gt=0, le=1)
    position_latency: float = Field(ge=0, description="s, mocap delay (whole control ticks)")
    attitude_noise: float = Field(ge=0)
    attitude_bias: float = Field(ge=0)
    gyro_noise: float = Field(ge=0)
    gyro_bias: float = Field(ge=0)
    force_noise: float = Field(ge=0)


class RobotParams(FrozenModel):
    flight_unit: FlightUnitParams
    humanoid: HumanoidParams
    clutch: ClutchParams
    control: ControlParams
    sensing: SensingParams
    payload_mass: float = Field(ge=0, le=MASS_MAX, default=0.0)

    @property
    def mass(self) -> float:
        """kg, whole robot including payload."""
        return self.flight_unit.mass + self.humanoid.mass + self.payload_mass

    @property
    def weight(self) -> float:
        """N."""
        return self.mass * GRAVITY


def load_robot_params(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> RobotParams:
    """Load the robot parameters from ``path`` (default: the packaged ``robot.yaml``)."""
    with open(path or DEFAULT_ROBOT_FILE, encoding="utf-8") as f:
        data = safe_load(f)
    params = RobotParams.model_validate(data)
    return params.with_overrides(overrides) if overrides else params

