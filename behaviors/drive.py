"""``drive``: move on the heel wheels, propelled and steered by thrust (paper III-C, eq. 17–19).

The passive wheels roll along the feet's x; flight control's x-y position loop pushes the robot along
a straight reference at the commanded speed (velocity feed-forward), its yaw loop steers, and its z
loop keeps the wheels on the floor: the eq. 19 clamp β_stable g < r̈_z < g with the contact force
feedback of eq. 18 holding the heel sensors' total at its target (control/ground.py).

Goals: ``yaw`` alone turns on the spot; ``distance`` drives along the heading (after turning to
``yaw`` if given); ``to`` turns to face the point, drives there, then turns to ``yaw`` if given.
While driving, the wheels must stay loaded and the soles clear of the floor, else ``failed``.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field, model_validator

from aerohumanoid.behaviors.base import ENDS, Args, Behavior, Context, Metric, Outcome
from aerohumanoid.behaviors.contact import LIFTOFF_FORCE, tilt
from aerohumanoid.behaviors.setpoints import balanced_wheel_setpoint, current_reference, wheel_setpoint
from aerohumanoid.control import ground
from aerohumanoid.control.trajectory import Line, wrap_angle
from aerohumanoid.control.types import Mode

YAW_RATE = math.radians(45.0)
"""rad/s, how fast the yaw reference turns."""
SETTLE_YAW = math.radians(4.0)
"""rad, heading error at which a turn is done."""
SETTLE_SPEED = 0.05
"""m/s, the robot must be nearly still to have arrived."""
ACCEL = 0.5
"""m/s², of the reference along the path (f = M a is thrust's share of the push)."""
SETTLE_TIME = 5.0
"""s after the reference has arrived, by which the robot must have too."""
MAX_TILT = 0.5
"""rad, roll or pitch beyond which the robot is tipping over."""
GRACE = 0.3
"""s, a contact fault (wheels unloaded, soles down) must last this long to fail the drive."""
MIN_DISTANCE = 0.01
"""m, a 'to' closer than this needs no driving."""


class DriveArgs(Args):
    distance: float | None = Field(None, description="distance to drive along the heading (negative: backward)",
                                   json_schema_extra={"unit": "m"})
    to: tuple[float, float] | None = Field(None, description="point to drive to, world x, y",
                                           json_schema_extra={"unit": "m"})
    yaw: float | None = Field(None, description="heading to turn to first (with 'to': at the end)",
                              json_schema_extra={"unit": "deg"})
    speed: float = Field(0.3, gt=0, le=1.5, description="cruise speed", json_schema_extra={"unit": "m/s"})
    tolerance: float = Field(0.05, gt=0, description="position error at which the goal counts as reached",
                             json_schema_extra={"unit": "m"})

    @model_validator(mode="after")
    def _one_goal(self) -> DriveArgs:
        if self.distance is not None and self.to is not None:
            raise ValueError("give 'distance' or 'to', not both")
        if self.distance is None and self.to is None and self.yaw is None:
            raise ValueError("give 'distance', 'to' or 'yaw'")
        return self


class Drive(Behavior[DriveArgs]):
    name = "drive"
    Args = DriveArgs
    summary = "Drive on the heel wheels, propelled and steered by thrust (paper III-C)."
    needs_modes = frozenset({Mode.WHEEL})
    phases = ("turn", "travel", "settle")
    outcomes = ENDS
    metrics = (
        Metric("drive_max_speed", "m/s", "largest horizontal speed while the step ran"),
        Metric("drive_max_pitch", "rad", "largest |pitch| while the step ran"),
        Metric("contact_rms_error", "N", "RMS of the heel sensors' total force less its target, each tick"),
        Metric("drive_distance", "m", "horizontal distance from start to end (a step that succeeded)"),
    )

    def on_enter(self, ctx: Context) -> Outcome | None:
        start, yaw = current_reference(ctx)
        self._pos = np.array(start, float)
        self._yaw = yaw
        self._plan = self._make_plan(start, yaw)
        self._goal = self._pos.copy()
        for kind, value in self._plan:
            if kind == "line":
                self._goal = np.asarray(value)
        self._balance = ground.RollBalance(float(ctx.robot.setpoint.rpy[0]))
        self._fault_t = 0.0
        self._start_xy = np.array(ctx.state.position[:2], float)
        if ctx.metrics is not None:
            ctx.metrics.segment = "drive"
        self._begin()
        return None

    def _make_plan(self, start: np.ndarray, yaw: float) -> list[tuple[str, float | np.ndarray]]:
        """[("turn", yaw rad) | ("line", end (3,) m), ...] from the current reference ``start``, ``yaw``."""
        a = self.args
        plan: list[tuple[str, float | np.ndarray]] = []
        if a.to is not None:
            end = np.array([a.to[0], a.to[1], start[2]])
            d = end - start
            if math.hypot(d[0], d[1]) > MIN_DISTANCE:
                plan += [("turn", math.atan2(d[1], d[0])), ("line", end)]
            if a.yaw is not None:
                plan.append(("turn", math.radians(a.yaw)))
            return plan
        heading = yaw if a.yaw is None else math.radians(a.yaw)
        if a.yaw is not None:
            plan.append(("turn", heading))
        if a.distance:
            plan.append(("line", start + a.distance * np.array([math.cos(heading), math.sin(heading), 0.0])))
        return plan

    def _begin(self) -> None:
        """Start the next item of the plan, or settle."""
        if not self._plan:
            self._item: tuple[str, float | np.ndarray] | None = None
            self.set_phase("settle")
            return
        self._item = self._plan.pop(0)
        kind, value = self._item
        if kind == "turn":
            self._yaw0 = self._yaw
            self._dyaw = wrap_angle(float(value) - self._yaw)  # type: ignore[arg-type]
            self.set_phase("turn")
        else:
            self._line = Line(self._pos.copy(), np.asarray(value, float), self.args.speed, accel=ACCEL)
            self.set_phase("travel")

    def tick(self, ctx: Context) -> Outcome | None:
        s = ctx.state
        if s.mode != Mode.WHEEL:
            return self.fail(f"the robot is not on its wheels (mode {s.mode.value})")
        why = self._contact_fault(ctx)
        self._fault_t = self._fault_t + ctx.dt if why else 0.0
        if why and (self._fault_t >= GRACE or why.startswith("tipping")):
            return self.fail(why)
        t = self.phase_elapsed
        vel = np.zeros(3)
        kind = self._item[0] if self._item else None
        if kind == "turn":
            dur = abs(self._dyaw) / YAW_RATE
            frac = 1.0 if dur <= 0 else min(1.0, t / dur)
            self._yaw = wrap_angle(self._yaw0 + frac * self._dyaw)
            err = abs(wrap_angle(self._yaw0 + self._dyaw - s.rpy[2]))
            if frac >= 1.0 and err < SETTLE_YAW and abs(s.omega[2]) < 0.2:
                self._begin()
            elif t > dur + SETTLE_TIME:
                return self.fail(f"could not turn to {math.degrees(self._yaw):.0f}° "
                                 f"(heading {math.degrees(s.rpy[2]):.0f}°)")
        elif kind == "line":
            self._pos, vel = self._line.at(t)
            if t >= self._line.profile.duration:
                self._begin()
        ctx.robot.set_flight(balanced_wheel_setpoint(ctx, self._balance, self._pos, self._yaw, vel))
        self._measure(ctx)
        if self.phase == "settle":
            err = float(np.linalg.norm(self._goal[:2] - s.position[:2]))
            if err <= self.args.tolerance and np.linalg.norm(s.velocity[:2]) < SETTLE_SPEED:
                return Outcome.SUCCEEDED
            if self.phase_elapsed > SETTLE_TIME:
                return self.fail(f"stopped {err:.2f} m from the goal")
        return None

    def _contact_fault(self, ctx: Context) -> str | None:
        s = ctx.state
        if tilt(s) > MAX_TILT:
            return f"tipping over (tilt {math.degrees(tilt(s)):.0f}°)"
        if sum(s.foot_forces) < LIFTOFF_FORCE:
            return "lost wheel contact (heel sensors read nothing)"
        if ground.sole_clearance(ctx.robot.model, s.joints, s.rpy) < 0.0:
            return "the soles touched the floor"
        return None

    def _measure(self, ctx: Context) -> None:
        m = ctx.metrics
        if m is None:
            return
        s = ctx.state
        m.put_max("drive_max_speed", float(np.linalg.norm(s.velocity[:2])))
        m.put_max("drive_max_pitch", abs(float(s.rpy[1])))
        m.sample("contact_rms_error", sum(s.foot_forces) - ground.contact_target(ctx.robot.params))

    def pause(self, ctx: Context) -> None:
        """Brake: the wheels held at the reference where it is now, no velocity, the contact feedback on."""
        ctx.robot.set_flight(wheel_setpoint(ctx, self._pos, self._yaw, roll=self._balance.roll))

    def on_exit(self, ctx: Context, outcome: Outcome) -> None:
        s = ctx.state
        if ctx.metrics is not None:
            ctx.metrics.segment = None
            if outcome is Outcome.SUCCEEDED and self.elapsed > 0:
                d = float(np.linalg.norm(np.asarray(s.position[:2]) - self._start_xy))
                ctx.metrics.put("drive_distance", d)
