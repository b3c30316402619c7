"""``wait``: do nothing for a while (robot time), holding whatever the robot is doing."""

from __future__ import annotations

from pydantic import Field

from aerohumanoid.behaviors.base import Args, Behavior, Context, Outcome


class WaitArgs(Args):
    seconds: float = Field(ge=0, description="how long to wait", json_schema_extra={"unit": "s"})


class Wait(Behavior):
    name = "wait"
    Args = WaitArgs
    summary = "Wait in robot time; the flight controller keeps its current setpoint."

    def on_enter(self, ctx: Context) -> None:
        self._left = self.args.seconds

    def tick(self, ctx: Context) -> Outcome | None:
        if self._left <= 1e-9:  # this tick is `seconds` after the first one
            return Outcome.SUCCEEDED
        self._left -= ctx.dt
        return None
