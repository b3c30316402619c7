"""The shipped worlds: ``flat``, ``barrier``, ``wall`` and ``transport``, each its parameters model and
its builder, registered in :mod:`aerohumanoid.worlds.registry`.

No pybullet here (the mission checker imports this module): the builders call into
:mod:`aerohumanoid.worlds.scenes` when a world is built. World frame: origin on the floor below the
robot's start, x forward, z up; lengths m, masses kg.
"""

from __future__ import annotations

from functools import cache
from typing import TYPE_CHECKING, Annotated

from pydantic import Field, field_validator

from aerohumanoid.worlds.registry import Count, Positive, Real, WorldParams, register_world

if TYPE_CHECKING:
    from aerohumanoid.worlds.sim import SimRobot


# ----------------------------------------------------------------------------------- marker ids


@cache
def camera_dictionary() -> str:
    """Name of the ArUco dictionary of the shipped head camera (its calibration file's): what the
    worlds print their markers from unless the simulation is given another camera."""
    from aerohumanoid.perception.calibration import load_calibration

    return load_calibration().dictionary


@cache
def marker_count(dictionary: str) -> int:
    """How many markers the cv2.aruco predefined ``dictionary`` holds (ids 0 to count - 1)."""
    from aerohumanoid.perception.calibration import aruco_dictionary

    return len(aruco_dictionary(dictionary).bytesList)


def check_marker_id(marker_id: int, dictionary: str) -> int:
    """``marker_id`` if ``dictionary`` has it, else ValueError saying which ids it has."""
    n = marker_count(dictionary)
    if not 0 <= marker_id < n:
        raise ValueError(f"marker id {marker_id} is not in the camera's dictionary {dictionary} (ids 0 to {n - 1})")
    return marker_id


# ------------------------------------------------------------------------------------- models


class FlatParams(WorldParams):
    """A floor and nothing else."""


class BarrierParams(WorldParams):
    """A floor with a wall-like barrier across the way: a box standing on the floor, its long side along
    y, centred at ``position`` (x, y) m, ``height`` m tall, ``thickness`` m along x, ``width`` m along y."""

    position: tuple[Real, Real] = (1.5, 0.0)
    height: Positive = Field(0.4, le=3.0)
    thickness: Positive = Field(0.1, le=2.0)
    width: Positive = Field(2.0, le=20.0)


class MarkerSpec(WorldParams):
    """An ArUco marker: ``id`` in the camera's dictionary (:func:`camera_dictionary`), ``size`` m (black
    square's side), centre ``position`` (3,) m, world frame."""

    id: Count = 7
    size: Positive = Field(0.10, gt=0.02, le=0.5)
    position: tuple[Real, Real, Real] = (1.5, 0.0, 1.2)

    @field_validator("id")
    @classmethod
    def _in_dictionary(cls, v: int) -> int:
        return check_marker_id(v, camera_dictionary())


OBJECT_EXTENT_MAX = 2.0
"""m, the largest extent of an object the robot handles: also the most a robot file's tracked object may
have (robot/config.py, OBJECT_SIZE_MAX), so that the profile ``mission sitl`` writes of a world loads."""
Extent = Annotated[Positive, Field(le=OBJECT_EXTENT_MAX)]
"""m, one extent of an object: over 0, at most OBJECT_EXTENT_MAX."""


class ObjectSpec(WorldParams):
    """A rigid box-shaped object: centre ``position`` (3,) m, world frame; ``size`` (depth x, width y,
    height z) m; ``mass`` kg."""

    position: tuple[Real, Real, Real]
    size: tuple[Extent, Extent, Extent]
    mass: Positive = Field(le=0.5)


class PlateSpec(ObjectSpec):
    """The plate to attach: it rests on a narrow stand whose top is its bottom face; its +x face carries
    the adhesive."""

    position: tuple[Real, Real, Real] = (0.21, 0.0, 0.189)
    size: tuple[Extent, Extent, Extent] = (0.16, 0.14, 0.06)
    mass: Positive = Field(0.06, le=0.5)


class WallParams(WorldParams):
    """A wall across the x axis facing the start (−x), its face at the marker's x, holding ``marker``
    (None: no marker); a ``plate`` on a stand in front of the robot. ``wall: false`` leaves the marker
    hanging in the air with no wall behind it."""

    marker: MarkerSpec | None = MarkerSpec()
    plate: PlateSpec = PlateSpec()
    wall: bool = True


class BoxSpec(WorldParams):
    """The box to carry, standing on the floor: centre ``position`` (x, y) m; ``size`` (depth x, width y,
    height z) m; ``mass`` kg."""

    position: tuple[Real, Real] = (0.19, 0.0)
    size: tuple[Extent, Extent, Extent] = (0.12, 0.14, 0.22)
    mass: Positive = Field(0.1, le=0.5)


class TransportParams(WorldParams):
    """A ``box`` on the floor in front of the robot, and open floor around it to drive on."""

    box: BoxSpec = BoxSpec()


# ----------------------------------------------------------------------------------- builders


@register_world("flat", FlatParams, "a floor and nothing else")
def build_flat(robot: SimRobot, params: FlatParams) -> None:
    """Nothing beyond the floor every world has."""


@register_world("barrier", BarrierParams, "a floor with a box-shaped barrier across the way")
def build_barrier(robot: SimRobot, params: BarrierParams) -> None:
    from aerohumanoid.worlds.scenes import build_barrier

    build_barrier(robot, params)


@register_world("wall", WallParams, "a wall with an ArUco marker, and a plate on a stand to attach to it")
def build_wall(robot: SimRobot, params: WallParams) -> None:
    from aerohumanoid.worlds.scenes import build_wall

    build_wall(robot, params)


@register_world("transport", TransportParams, "a box on the floor to carry, open floor around")
def build_transport(robot: SimRobot, params: TransportParams) -> None:
    from aerohumanoid.worlds.scenes import build_transport

    build_transport(robot, params)


__all__ = ["BarrierParams", "BoxSpec", "FlatParams", "MarkerSpec", "ObjectSpec", "PlateSpec", "TransportParams",
           "WallParams", "camera_dictionary", "check_marker_id", "marker_count"]
