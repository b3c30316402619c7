"""Behaviours the language knows but this version does not run yet.

Their arguments and mode rules are real (the compiler checks missions that use them); ``run``
refuses them with a clear message before the robot moves.
"""

from __future__ import annotations

from pydantic import Field, model_validator

from aerohumanoid.behaviors.base import Args, Behavior, Context, Outcome
from aerohumanoid.control.types import Mode


class _Pending(Behavior):
    implemented = False
    issue = ""

    def tick(self, ctx: Context) -> Outcome | None:
        return self.fail(f"behaviour '{self.name}' is not implemented yet ({self.issue})")


class WalkArgs(Args):
    distance: float = Field(description="distance to walk forward (negative: backward)",
                            json_schema_extra={"unit": "m"})
    step_length: float = Field(0.02, gt=0, le=0.06, description="length of one step",
                               json_schema_extra={"unit": "m"})


class Walk(_Pending):
    name = "walk"
    Args = WalkArgs
    summary = "Thrust-assisted walking on the feet (paper III-B)."
    needs_modes = frozenset({Mode.LEG})
    issue = "ground locomotion"


class DriveArgs(Args):
    distance: float | None = Field(None, description="distance to drive along the heading",
                                   json_schema_extra={"unit": "m"})
    to: tuple[float, float] | None = Field(None, description="point to drive to, world x, y",
                                           json_schema_extra={"unit": "m"})
    yaw: float | None = Field(None, description="heading to turn to first", json_schema_extra={"unit": "deg"})
    speed: float = Field(0.3, gt=0, le=1.5, description="cruise speed", json_schema_extra={"unit": "m/s"})

    @model_validator(mode="after")
    def _one_goal(self) -> DriveArgs:
        if self.distance is not None and self.to is not None:
            raise ValueError("give 'distance' or 'to', not both")
        if self.distance is None and self.to is None and self.yaw is None:
            raise ValueError("give 'distance', 'to' or 'yaw'")
        return self


class Drive(_Pending):
    name = "drive"
    Args = DriveArgs
    summary = "Drive on the heel wheels, propelled and steered by thrust (paper III-C)."
    needs_modes = frozenset({Mode.WHEEL})
    issue = "ground locomotion"


class PickArgs(Args):
    object: str = Field(description="name of a world object to pick with both arms")


class Pick(_Pending):
    name = "pick"
    Args = PickArgs
    summary = "Pick an object with both arms and grippers (paper IV-C)."
    needs_modes = frozenset({Mode.LEG})
    needs_holding = False
    issue = "manipulation missions"

    @classmethod
    def leaves_holding(cls, args: Args, holding: str | None) -> str | None:
        assert isinstance(args, PickArgs)
        return args.object


class PlaceOnWallArgs(Args):
    marker: int = Field(ge=0, description="ArUco id of the marker that marks the spot")
    standoff: float = Field(0.35, gt=0, description="distance from the wall to approach to before pushing",
                            json_schema_extra={"unit": "m"})
    hold: float = Field(3.0, ge=0, description="time to press the object on the wall before release",
                        json_schema_extra={"unit": "s"})


class PlaceOnWall(_Pending):
    name = "place_on_wall"
    Args = PlaceOnWallArgs
    summary = "Find a marker, fly to it and press the held object onto the wall (paper IV-C)."
    needs_modes = frozenset({Mode.AIR})
    needs_holding = True
    phases = ("search", "approach", "push", "hold", "release", "back_away")
    issue = "manipulation missions"

    @classmethod
    def leaves_holding(cls, args: Args, holding: str | None) -> str | None:
        return None
