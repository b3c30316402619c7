"""``transform``: change locomotion mode — take off from the feet, land on the feet.

leg → air: the legs take the air posture and the clutch its angle, the rotors spin up holding the
current pose, then the height reference rises to ``height``; the mode becomes air once both heel
sensors read (almost) nothing. air → leg: descend over the landing spot, slow down near the ground,
and at touchdown (heel sensors) ramp the allowed vertical acceleration down to zero so the weight
moves onto the feet; stop the rotors and check that the robot stands upright on both feet.
leg ↔ wheel and the wheel modes come with ground locomotion.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field

from aerohumanoid.behaviors.base import Args, Behavior, Context, Outcome
from aerohumanoid.behaviors.fly import current_reference
from aerohumanoid.control.params import GRAVITY
from aerohumanoid.control.trajectory import Line
from aerohumanoid.control.types import FlightMode, FlightSetpoint, Mode

SPIN_UP = 1.0
"""s, rotors hold the pose on the ground before the climb starts."""
CLIMB_SPEED = 0.3
"""m/s."""
DESCENT_SPEED = 0.3
"""m/s, down to APPROACH above the standing height."""
TOUCHDOWN_SPEED = 0.08
"""m/s, the last part of the descent."""
APPROACH = 0.06
"""m, height above standing where the descent slows down."""
LIFTOFF_FORCE = 1.0
"""N, both heel sensors below this: the feet are off the ground."""
TOUCHDOWN_FRACTION = 0.2
"""of the weight on the heel sensors: touchdown."""
UNLOAD_TIME = 1.5
"""s, the vertical acceleration limit ramps from g to 0 over this."""
STAND_CHECK = 1.0
"""s, with the rotors stopped, before the stance is judged."""
MAX_TILT = 0.2
"""rad, roll or pitch beyond which the robot is not standing upright."""
POSTURE_SPEED = 1.0
"""rad/s, joint speed when changing posture."""


class TransformArgs(Args):
    to: Literal["air", "leg", "wheel"] = Field(description="mode to change to")
    height: float = Field(1.0, gt=0.2, le=5.0, description="takeoff height of the CoG frame (for 'air')",
                          json_schema_extra={"unit": "m"})


def standing_height(ctx: Context) -> float:
    """m, height of the CoG frame above the floor when standing level on the feet (leg posture)."""
    model = ctx.robot.model
    return float(-model.sole_corners(model.postures["leg"])[:, 2].min())


class Transform(Behavior):
    name = "transform"
    Args = TransformArgs
    summary = "Change locomotion mode: leg → air takes off to a height, air → leg lands on the feet."
    phases = ("prepare", "move", "settle")

    @classmethod
    def leaves_mode(cls, args: Args, mode: Mode) -> Mode:
        assert isinstance(args, TransformArgs)
        return Mode(args.to)

    def on_enter(self, ctx: Context) -> None:
        self._from = ctx.state.mode
        self._to = Mode(self.args.to)
        self._t = 0.0
        self._phase_t = 0.0
        self.set_phase(ctx, "prepare")
        robot = ctx.robot
        if self._to == Mode.AIR and self._from == Mode.LEG:
            robot.set_clutch(robot.params.clutch.angle("air"))
            robot.set_joint_targets(robot.model.joint_targets("air"), speed=POSTURE_SPEED)
            s = ctx.state
            self._hold = np.array(s.position, float)
            self._yaw = float(s.rpy[2])
            robot.set_flight(self._setpoint(self._hold, reset=True))
        elif self._to == Mode.LEG and self._from == Mode.AIR:
            robot.set_clutch(robot.params.clutch.angle("leg"))
            robot.set_joint_targets(robot.model.joint_targets("leg"), speed=POSTURE_SPEED)
            start, self._yaw = current_reference(ctx)
            self._stand_z = standing_height(ctx)
            above = np.array([start[0], start[1], self._stand_z + APPROACH])
            self._line = Line(start, above, DESCENT_SPEED)
            self._final = Line(above, above - np.array([0.0, 0.0, APPROACH + 0.05]), TOUCHDOWN_SPEED, accel=0.3)

    def _setpoint(self, pos: np.ndarray, vel: np.ndarray | None = None, reset: bool = False,
                  accel_hi: float | None = None) -> FlightSetpoint:
        limits = None if accel_hi is None else (0.0, accel_hi)
        return FlightSetpoint(FlightMode.POSE, np.array(pos, float), np.zeros(3) if vel is None else vel,
                              np.array([0.0, 0.0, self._yaw]), accel_z_limits=limits, reset_integrators=reset)

    def _next_phase(self, ctx: Context, phase: str) -> None:
        self.set_phase(ctx, phase)
        self._phase_t = 0.0

    def tick(self, ctx: Context) -> Outcome | None:
        self._t += ctx.dt
        self._phase_t += ctx.dt
        if self._from == self._to:
            return Outcome.SUCCEEDED
        if self._to == Mode.AIR and self._from == Mode.LEG:
            return self._takeoff(ctx)
        if self._to == Mode.LEG and self._from == Mode.AIR:
            return self._land(ctx)
        return self.fail(f"transform {self._from.value} → {self._to.value} is not implemented yet "
                         "(ground locomotion)")

    def _takeoff(self, ctx: Context) -> Outcome | None:
        s = ctx.state
        robot = ctx.robot
        if self.phase == "prepare":
            robot.set_flight(self._setpoint(self._hold))
            if self._phase_t >= SPIN_UP:
                top = np.array([self._hold[0], self._hold[1], self.args.height])
                self._line = Line(self._hold, top, CLIMB_SPEED)
                self._next_phase(ctx, "move")
            return None
        pos, vel = self._line.at(self._phase_t if self.phase == "move" else math.inf)
        lifted = s.mode != Mode.AIR and max(s.foot_forces) < LIFTOFF_FORCE and s.position[2] > self._hold[2] + 0.02
        # at liftoff, drop what the integrators gathered while the floor held the robot
        robot.set_flight(self._setpoint(pos, vel, reset=lifted))
        if lifted:
            robot.set_mode(Mode.AIR)
        if self.phase == "move" and self._phase_t >= self._line.profile.duration:
            self._next_phase(ctx, "settle")
        if self.phase == "settle":
            if s.mode != Mode.AIR:
                if self._phase_t > 3.0:
                    return self.fail("did not lift off: the heel sensors still read weight at the takeoff height")
                return None
            if abs(s.position[2] - self.args.height) < 0.03 and np.linalg.norm(s.velocity) < 0.1:
                return Outcome.SUCCEEDED
        return None

    def _land(self, ctx: Context) -> Outcome | None:
        s = ctx.state
        robot = ctx.robot
        weight = robot.params.weight
        if self.phase == "prepare":  # fly down to just above the standing height
            pos, vel = self._line.at(self._phase_t)
            robot.set_flight(self._setpoint(pos, vel))
            if self._phase_t >= self._line.profile.duration:
                self._next_phase(ctx, "move")
            return None
        if self.phase == "move":  # slow final descent until the heels feel the floor
            pos, vel = self._final.at(self._phase_t)
            robot.set_flight(self._setpoint(pos, vel))
            if sum(s.foot_forces) > TOUCHDOWN_FRACTION * weight:
                self._touch = np.array([s.position[0], s.position[1], pos[2]])
                self._next_phase(ctx, "settle")
            elif self._phase_t > self._final.profile.duration + 3.0:
                return self.fail("no touchdown: the heel sensors felt no floor below the landing spot")
            return None
        # settle: hand the weight to the feet, then stop the rotors and check the stance
        if self._phase_t <= UNLOAD_TIME:
            hi = GRAVITY * max(0.0, 1.0 - self._phase_t / UNLOAD_TIME)
            robot.set_flight(self._setpoint(self._touch, accel_hi=hi))
            return None
        if robot.setpoint.mode != FlightMode.OFF:
            robot.set_flight(FlightSetpoint(FlightMode.OFF))
            robot.set_mode(Mode.LEG)
        if self._phase_t < UNLOAD_TIME + STAND_CHECK:
            return None
        left, right = s.foot_forces
        tilt = max(abs(s.rpy[0]), abs(s.rpy[1]))
        if min(left, right) < 0.15 * weight or tilt > MAX_TILT:
            return self.fail(f"not standing on both feet after landing (heel forces {left:.1f} N, "
                             f"{right:.1f} N; tilt {math.degrees(tilt):.0f}°)")
        return Outcome.SUCCEEDED
