"""``fly``: go to a point at a speed, turn to a yaw, and hover there (paper III-A)."""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field, model_validator

from aerohumanoid.behaviors.base import Args, Behavior, Context, Outcome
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


def current_reference(ctx: Context) -> tuple[np.ndarray, float]:
    """(position (3,), yaw) to start a new reference from: the active setpoint if flying, else the
    sensed pose, so consecutive steps do not jump."""
    sp = ctx.robot.setpoint
    s = ctx.state
    if sp.mode == FlightMode.POSE:
        return np.array(sp.position, float), float(sp.rpy[2])
    return np.array(s.position, float), float(s.rpy[2])


class Fly(Behavior):
    name = "fly"
    Args = FlyArgs
    summary = "Fly to a point (and yaw) at a speed, then hover there for a time."
    needs_modes = frozenset({Mode.AIR})
    phases = ("travel", "settle", "hover")

    def on_enter(self, ctx: Context) -> None:
        a = self.args
        assert isinstance(a, FlyArgs)
        start, yaw0 = current_reference(ctx)
        self._line = Line(start, np.array(a.to, float), a.speed)
        self._yaw0 = yaw0
        self._yaw1 = yaw0 if a.yaw is None else math.radians(a.yaw)
        dyaw = wrap_angle(self._yaw1 - yaw0)
        self._dyaw = dyaw
        self._duration = max(self._line.profile.duration, abs(dyaw) / YAW_RATE)
        self._t = 0.0
        self._hover_left = a.hover
        self.set_phase(ctx, "travel")

    def _reference(self) -> tuple[np.ndarray, np.ndarray, float]:
        pos, vel = self._line.at(self._t)
        frac = 1.0 if self._duration <= 0 else min(1.0, self._t / self._duration)
        return pos, vel, wrap_angle(self._yaw0 + frac * self._dyaw)

    def tick(self, ctx: Context) -> Outcome | None:
        s = ctx.state
        if s.mode != Mode.AIR:
            return self.fail(f"the robot is not flying (mode {s.mode.value})")
        pos, vel, yaw = self._reference()
        ctx.robot.set_flight(FlightSetpoint(FlightMode.POSE, pos, vel, np.array([0.0, 0.0, yaw])))
        self._t += ctx.dt
        if self.phase == "travel" and self._t >= self._duration:
            self.set_phase(ctx, "settle")
        if self.phase == "settle":
            err = float(np.linalg.norm(np.asarray(self.args.to) - s.position))
            yaw_err = abs(wrap_angle(self._yaw1 - s.rpy[2]))
            if err <= self.args.tolerance and yaw_err <= SETTLE_YAW and np.linalg.norm(s.velocity) < SETTLE_SPEED:
                if self._hover_left <= 0:
                    return Outcome.SUCCEEDED
                self.set_phase(ctx, "hover")
                if ctx.metrics is not None:
                    ctx.metrics.segment = "hover"
        elif self.phase == "hover":
            self._hover_left -= ctx.dt
            if self._hover_left <= 1e-9:
                return Outcome.SUCCEEDED
        return None

    def on_exit(self, ctx: Context, outcome: Outcome) -> None:
        if ctx.metrics is not None:
            ctx.metrics.segment = None
