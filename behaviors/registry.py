"""Every behaviour the mission language knows, by its YAML key."""

from __future__ import annotations

from aerohumanoid.behaviors.base import Behavior
from aerohumanoid.behaviors.fly import Fly
from aerohumanoid.behaviors.pending import Drive, Pick, PlaceOnWall, Walk
from aerohumanoid.behaviors.transform import Transform
from aerohumanoid.behaviors.wait import Wait

BEHAVIORS: dict[str, type[Behavior]] = {
    cls.name: cls for cls in (Transform, Fly, Walk, Drive, Pick, PlaceOnWall, Wait)
}
