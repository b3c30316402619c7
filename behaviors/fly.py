"""``fly``: go to a point at a speed, turn to a yaw, and hover there (paper III-A)."""

from __future__ import annotations

from pydantic import Field

from aerohumanoid.behaviors.base import Args, Behavior, Context, Outcome
from aerohumanoid.control.types import Mode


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


class Fly(Behavior):
    name = "fly"
    Args = FlyArgs
    summary = "Fly to a point (and yaw) at a speed, then hover there for a time."
    needs_modes = frozenset({Mode.AIR})
    phases = ("travel", "settle", "hover")

    def tick(self, ctx: Context) -> Outcome | None:  # implemented below
        raise NotImplementedError
