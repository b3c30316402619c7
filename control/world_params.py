"""World names and their parameters: plain data, checked by the mission compiler without importing the
simulation, and used by `worlds/` to build the scenes."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError


class WorldParams(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class FlatParams(WorldParams):
    """A floor and nothing else."""


class BarrierParams(WorldParams):
    """A floor with a wall-like barrier across the way: a box standing on the floor, its long side along
    y, centred at ``position`` (x, y) m, ``height`` m tall, ``thickness`` m along x, ``width`` m along y."""

    position: tuple[float, float] = (1.5, 0.0)
    height: float = Field(0.4, gt=0, le=3.0)
    thickness: float = Field(0.1, gt=0, le=2.0)
    width: float = Field(2.0, gt=0, le=20.0)


class MarkerSpec(WorldParams):
    """An ArUco marker: ``id`` in the camera's dictionary, ``size`` m (black square's side), centre
    ``position`` (3,) m, world frame."""

    id: int = Field(7, ge=0, lt=1000)
    size: float = Field(0.10, gt=0.02, le=0.5)
    position: tuple[float, float, float] = (1.5, 0.0, 1.2)


class ObjectSpec(WorldParams):
    """A rigid box-shaped object: centre ``position`` (3,) m, world frame; ``size`` (depth x, width y,
    height z) m; ``mass`` kg."""

    position: tuple[float, float, float]
    size: tuple[float, float, float]
    mass: float = Field(gt=0, le=0.5)


class PlateSpec(ObjectSpec):
    """The plate to attach: it rests on a narrow stand whose top is its bottom face; its +x face carries
    the adhesive."""

    position: tuple[float, float, float] = (0.21, 0.0, 0.189)
    size: tuple[float, float, float] = (0.16, 0.14, 0.06)
    mass: float = Field(0.06, gt=0, le=0.5)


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

    position: tuple[float, float] = (0.19, 0.0)
    size: tuple[float, float, float] = (0.12, 0.14, 0.22)
    mass: float = Field(0.1, gt=0, le=0.5)


class TransportParams(WorldParams):
    """A ``box`` on the floor in front of the robot, and open floor around it to drive on."""

    box: BoxSpec = BoxSpec()


WORLD_PARAMS: dict[str, type[WorldParams]] = {"flat": FlatParams, "barrier": BarrierParams}
WORLD_PARAMS["wall"] = WallParams
WORLD_PARAMS["transport"] = TransportParams


def check_world(world: str, params: dict[str, Any] | None) -> WorldParams:
    """The validated parameters of ``world``; raises KeyError (unknown world) or ValidationError."""
    if world not in WORLD_PARAMS:
        raise KeyError(world)
    return WORLD_PARAMS[world].model_validate(params or {})


__all__ = ["WORLD_PARAMS", "WorldParams", "check_world", "ValidationError"]
