"""``fly``: go to a point at a speed, turn to a yaw, and hover there (paper III-A)."""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field, model_validator

from aerohumanoid.behaviors.base import ENDS, Args, Behavior, Context, Outcome
from aerohumanoid.behaviors.setpoints import current_reference
from aerohumanoid.control.trajectory import Line, wrap_angle
from aerohumanoid.control.types import FlightMode, FlightSetpoint, Mode

YAW_RATE = math.radians(30.0)
"""rad/s, how fast the yaw reference turns."""
SETTLE_YAW = math.radians(5.0)
"""rad, yaw error at which the target counts as reached."""
SETTLE_SPEED = 0.1
"""m/s, the robot must also be nearly still to count as arrived."""
MIN_HEIGHT = 0.35
"""m, lowest target of the CoG frame: the soles clear the floor by ~7 cm."""
WORKSPACE = 50.0
"""m, bound on |x|, |y| and z of a target (a typo guard, not a geofence)."""


class FlyArgs(Args):
    to: tuple[float, float, float] = Field(description="target of the CoG frame origin, world frame",
                                           json_schema_extra={"unit": "m"})
    yaw: float | None = Field(None, description="heading at the target (default: keep the current one)",
                              json_schema_extra={"unit": "deg"})
    speed: float = Field(0.3, gt=0, le=2.0, description="cruise speed along the straight path",
                         json_schema_extra={"unit": "m/s"})
    tolerance: float = Field(0.05, gt=0, description="position error at which the point counts as reached",
                             json_schema_extra={"unit": "m"})
    hover: float = Field(0.0, ge=0, description="time to hover at the target once reached",
                         json_schema_extra={"unit": "s"})

    @model_validator(mode="after")
    def _in_the_workspace(self) -> FlyArgs:
        x, y, z = self.to
        if z < MIN_HEIGHT:
            raise ValueError(f"'to': z = {z} m is below {MIN_HEIGHT} m, where the feet would hit the floor "
                             "(the CoG frame is ~0.28 m up when standing; land with transform: {to: leg})")
        if max(abs(x), abs(y)) > WORKSPACE or z > WORKSPACE:
            raise ValueError(f"'to': {list(self.to)} is outside the ±{WORKSPACE} m workspace")
        return self


class Fly(Behavior[FlyArgs]):
    name = "fly"
    Args = FlyArgs
    summary = "Fly to a point (and yaw) at a speed, then hover there for a time."
    needs_modes = frozenset({Mode.AIR})
    phases = ("travel", "settle", "hover")
    outcomes = ENDS

    @classmethod
    def opens_segments(cls, args: FlyArgs) -> frozenset[str]:
        return frozenset({"hover"}) if args.hover > 0 else frozenset()

    def on_enter(self, ctx: Context) -> Outcome | None:
        a = self.args
        start, yaw0 = current_reference(ctx)
        self._line = line = Line(start, np.array(a.to, float), a.speed)
        self._profile = line.profile  # the reference's maths once per step, not per tick (as Line.at)
        self._unit = (line.end - line.start) / self._profile.length if self._profile.length > 0 else None
        self._target = np.asarray(a.to, float)
        self._yaw0 = yaw0
        self._yaw1 = yaw0 if a.yaw is None else math.radians(a.yaw)
        self._dyaw = wrap_angle(self._yaw1 - yaw0)
        self._duration = max(self._line.profile.duration, abs(self._dyaw) / YAW_RATE)
        return None

    def _reference(self, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        """(position (3,) m, velocity (3,) m/s, yaw rad) of the reference ``t`` s into the step."""
        if self._unit is None:
            pos, vel = self._line.end.copy(), np.zeros(3)
        else:
            d, v = self._profile.at(t)
            pos, vel = self._line.start + d * self._unit, v * self._unit
        frac = 1.0 if self._duration <= 0 else min(1.0, t / self._duration)
        return pos, vel, wrap_angle(self._yaw0 + frac * self._dyaw)

    def tick(self, ctx: Context) -> Outcome | None:
        s = ctx.state
        if s.mode != Mode.AIR:
            return self.fail(f"the robot is not flying (mode {s.mode.value})")
        pos, vel, yaw = self._reference(self.elapsed - ctx.dt)  # from the start of the step's first tick
        ctx.robot.set_flight(FlightSetpoint(FlightMode.POSE, pos, vel, np.array([0.0, 0.0, yaw])))
        if self.phase == "travel" and self.elapsed >= self._duration:
            self.set_phase("settle")
        if self.phase == "settle":
            err = float(np.linalg.norm(self._target - s.position))
            yaw_err = abs(wrap_angle(self._yaw1 - s.rpy[2]))
            if err <= self.args.tolerance and yaw_err <= SETTLE_YAW and np.linalg.norm(s.velocity) < SETTLE_SPEED:
                if self.args.hover <= 0:
                    return Outcome.SUCCEEDED
                self.set_phase("hover")
                if ctx.metrics is not None:
                    ctx.metrics.segment = "hover"
        elif self.phase == "hover" and self.phase_elapsed >= self.args.hover - 1e-9:
            return Outcome.SUCCEEDED
        return None

    def pause(self, ctx: Context) -> None:
        """Hold the position setpoint where the reference is now (the reference resumes from there)."""
        pos, _, yaw = self._reference(self.elapsed - ctx.dt)  # what the last tick commanded
        ctx.robot.set_flight(FlightSetpoint(FlightMode.POSE, pos, np.zeros(3), np.array([0.0, 0.0, yaw])))

    def on_exit(self, ctx: Context, outcome: Outcome) -> None:
        if ctx.metrics is not None:
            ctx.metrics.segment = None
