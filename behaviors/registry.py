"""Every behaviour the mission language knows, by its YAML key."""

from __future__ import annotations

from aerohumanoid.behaviors.base import Behavior
from aerohumanoid.behaviors.drive import Drive
from aerohumanoid.behaviors.fly import Fly
from aerohumanoid.behaviors.pick import Pick
from aerohumanoid.behaviors.place_on_wall import PlaceOnWall
from aerohumanoid.behaviors.transform import Transform
from aerohumanoid.behaviors.wait import Wait
from aerohumanoid.behaviors.walk import Walk

BEHAVIORS: dict[str, type[Behavior]] = {
    cls.name: cls for cls in (Transform, Fly, Walk, Drive, Pick, PlaceOnWall, Wait)
}
