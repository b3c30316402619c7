"""``transform``: change locomotion mode — take off, land on the feet, and (later) leg ↔ wheel."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from aerohumanoid.behaviors.base import Args, Behavior, Context, Outcome
from aerohumanoid.control.types import Mode


class TransformArgs(Args):
    to: Literal["air", "leg", "wheel"] = Field(description="mode to change to")
    height: float = Field(1.0, gt=0.2, le=5.0, description="takeoff height of the CoG frame (for 'air')",
                          json_schema_extra={"unit": "m"})


class Transform(Behavior):
    name = "transform"
    Args = TransformArgs
    summary = "Change locomotion mode: leg → air takes off to a height, air → leg lands on the feet."
    phases = ("prepare", "move", "settle")

    @classmethod
    def leaves_mode(cls, args: Args, mode: Mode) -> Mode:
        assert isinstance(args, TransformArgs)
        return Mode(args.to)

    def tick(self, ctx: Context) -> Outcome | None:  # implemented below
        raise NotImplementedError
