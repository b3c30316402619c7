"""``walk``: thrust-assisted walking on the feet (paper III-B, eq. 14–16; IV-B).

The gait is generated beforehand by inverse kinematics from the robot model (control/gait.py) and
the leg joints follow it. Flight control stays on in pose mode and helps: at each footstep its roll
and yaw targets are set to the flight unit's attitude that puts the new support foot level on the
ground (eq. 14–15); its x-y target follows the current position (with the gait's planned body speed
as velocity feed-forward, so the D term does not brake the walk); its z target is set above the
current position, so the vertical command rides on the eq. 16 clamp α_stable g < r̈_z < ``assist`` g
(control/ground.py): thrust carries ``assist`` of the weight, the feet the rest — never all of it,
so the robot never lifts off. With ``thrust: false`` the rotors stay off (the paper's robot fell).

Ends ``failed`` if the robot falls (tilt, height), both feet leave the floor, or it covered less than
:data:`WALKED_SHORT` of ``distance`` (measured by motion capture along its heading); ``succeeded`` once
the walk is done, the rotors are stopped and it has stood upright on both feet for STAND_HOLD s on end
(behaviors/transform_common.py, HeldJudge).
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from aerohumanoid.behaviors.base import ENDS, Args, Behavior, Context, Metric, Outcome
from aerohumanoid.behaviors.contact import off_the_ground, standing_problem, tilt
from aerohumanoid.behaviors.posture import clutch_angle
from aerohumanoid.behaviors.transform_common import STAND_HOLD, HeldJudge
from aerohumanoid.control import gait, ground
from aerohumanoid.control.types import FlightMode, FlightSetpoint, Mode

Z_ABOVE = 0.05
"""m, the z target's height above the current position (paper: "above the flight unit")."""
SPIN_UP = 1.0
"""s, thrust support settles before the first step."""
UNLOAD_TIME = 1.0
"""s, after the walk the upper clamp ramps to 0 over this before the rotors stop."""
STAND_CHECK = 1.0
"""s, with the rotors stopped, before the stance is judged."""
FALL_TILT = 0.5
"""rad, roll or pitch beyond which the robot has fallen."""
FALL_DROP = 0.06
"""m, the CoG frame this far below its standing height: fallen."""
WALKED_SHORT = 0.5
"""A walk that covered less than this fraction of its distance (measured, along the heading) failed:
the feet slipped, a servo did not follow, or something held the robot back."""
AIRBORNE_TIME = 0.1
"""s, both heel sensors reading nothing this long: lifted off."""
MAX_WALK = 20.0
"""m, the longest walk one step may ask (7-8 min at the gait's 0.044 m/s): the gait is planned whole
before the first step, ~3 samples a millimetre."""


class WalkArgs(Args):
    distance: float = Field(ge=-MAX_WALK, le=MAX_WALK, description="distance to walk forward (negative: "
                            "backward)", json_schema_extra={"unit": "m"})
    step_length: float = Field(0.03, gt=0, le=0.06, description="length of one step",
                               json_schema_extra={"unit": "m"})
    thrust: bool = Field(True, description="thrust assistance (false: walk on the legs alone)")
    assist: float = Field(0.45, gt=0, lt=1, description="share of the weight thrust carries (top of the "
                          "eq. 16 clamp, must exceed alpha_stable)")


class Walk(HeldJudge, Behavior[WalkArgs]):
    name = "walk"
    Args = WalkArgs
    summary = "Thrust-assisted walking on the feet (paper III-B)."
    needs_modes = frozenset({Mode.LEG})
    phases = ("prepare", "walk", "settle")
    outcomes = ENDS
    metrics = (
        Metric("walk_speed", "m/s", "|walk_distance| over the gait's duration"),
        Metric("walk_distance", "m", "distance walked along the heading (negative: backwards)"),
    )

    def setup(self, ctx: Context) -> None:
        clutch = clutch_angle(ctx, "leg")  # the clutch design's (eq. 13), as transform uses
        self._clutch = clutch
        self._gait = gait.walk_gait(ctx.robot.model, self.args.distance, self.args.step_length, clutch)

    def on_enter(self, ctx: Context) -> Outcome | None:
        a = self.args
        robot = ctx.robot
        s = ctx.state
        self._limits = ground.leg_accel_limits(robot.params, a.assist) if a.thrust else None
        self._roll, self._yaw = gait.support_attitude(robot.model, s.joints, "l", s.rpy)
        self._start = np.array(s.position, float)
        self._z_stand = float(s.position[2])
        self._support = "both"
        self._airborne = 0.0
        self._steps = 0
        self._walked = 0.0
        robot.set_clutch(self._clutch)
        if ctx.metrics is not None:
            ctx.metrics.segment = "walk"
        if a.thrust:
            robot.set_flight(self._setpoint(ctx, reset=True))
        return None

    def _setpoint(self, ctx: Context, speed: float = 0.0, reset: bool = False,
                  limits: tuple[float, float] | None = None) -> FlightSetpoint:
        s = ctx.state
        pos = np.array([s.position[0], s.position[1], s.position[2] + Z_ABOVE])
        vel = speed * np.array([math.cos(self._yaw), math.sin(self._yaw), 0.0])
        return FlightSetpoint(FlightMode.POSE, pos, vel, np.array([self._roll, 0.0, self._yaw]),
                              accel_z_limits=limits or self._limits, reset_integrators=reset)

    def tick(self, ctx: Context) -> Outcome | None:
        robot = ctx.robot
        why = self._fallen(ctx)
        if why:
            if robot.setpoint.mode != FlightMode.OFF:
                robot.set_flight(FlightSetpoint(FlightMode.OFF))
            return self.fail(why)
        thrust = self._limits is not None
        if self.phase == "prepare":
            if thrust:
                robot.set_flight(self._setpoint(ctx))
            if self.phase_elapsed >= (SPIN_UP if thrust else 0.0):
                self.set_phase("walk")
            return None
        if self.phase == "walk":
            self._walk(ctx, thrust)
            return None
        # settle: thrust ramps out, rotors stop, then the stance is judged
        t = self.phase_elapsed
        if thrust and t <= UNLOAD_TIME:
            lo, hi = self._limits  # type: ignore[misc]
            robot.set_flight(self._setpoint(ctx, limits=(0.0, hi * max(0.0, 1.0 - t / UNLOAD_TIME))))
            return None
        if robot.setpoint.mode != FlightMode.OFF:
            robot.set_flight(FlightSetpoint(FlightMode.OFF))
        stood = self.judge(ctx, 0.0, standing_problem, "not standing on both feet after the walk",
                           start=(UNLOAD_TIME if thrust else 0.0) + STAND_CHECK, hold=STAND_HOLD)
        if stood is not Outcome.SUCCEEDED:
            return stood
        asked = self.args.distance
        if self._walked * math.copysign(1.0, asked) < WALKED_SHORT * abs(asked):
            return self.fail(f"walked {self._walked:.3f} m of the {asked:.3f} m asked")
        return Outcome.SUCCEEDED

    def _walk(self, ctx: Context, thrust: bool) -> None:
        """One tick of the gait: the joints follow it; at each footstep the flight unit's roll and yaw
        targets level the new support foot (eq. 14–15); at the end the walk is measured."""
        s = ctx.state
        robot = ctx.robot
        g = self._gait
        t = self.phase_elapsed
        q = g.joints.at(t)
        q.pop("torso", None)
        robot.set_joint_targets(q)
        support = g.support_at(t)
        if support != self._support and support != "both":
            self._roll, self._yaw = gait.support_attitude(robot.model, s.joints, support, s.rpy)
            self._steps += 1
        self._support = support
        if thrust:
            robot.set_flight(self._setpoint(ctx, g.speed_at(t)))
        if t >= g.duration:
            walked = float(np.dot(s.position[:2] - self._start[:2], [math.cos(self._yaw), math.sin(self._yaw)]))
            self._walked = walked
            if ctx.metrics is not None:
                ctx.metrics.put("walk_speed", abs(walked) / g.duration)
                ctx.metrics.put("walk_distance", walked)
            self.set_phase("settle")

    def _fallen(self, ctx: Context) -> str | None:
        s = ctx.state
        if tilt(s) > FALL_TILT:
            return f"fell: tilted {math.degrees(tilt(s)):.0f}° after {self._steps} steps"
        if s.position[2] < self._z_stand - FALL_DROP:
            return f"fell: the body dropped {self._z_stand - s.position[2]:.2f} m after {self._steps} steps"
        self._airborne = self._airborne + ctx.dt if off_the_ground(s) else 0.0
        if self._airborne >= AIRBORNE_TIME:
            return "lifted off: both heel sensors read nothing"
        return None

    def pause(self, ctx: Context) -> None:
        """Hold the posture where the gait is (the joints keep their targets), thrust support on at
        the current position without the walk's speed feed-forward."""
        if self._limits is not None and ctx.robot.setpoint.mode != FlightMode.OFF:
            ctx.robot.set_flight(self._setpoint(ctx, limits=ctx.robot.setpoint.accel_z_limits))

    def on_exit(self, ctx: Context, outcome: Outcome) -> None:
        if ctx.metrics is not None:
            ctx.metrics.segment = None
