"""aerohumanoid.worlds: the robot and its worlds in PyBullet (the only package that imports pybullet)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the real imports load pybullet; create() does that only when called
    from aerohumanoid.control.params import RobotParams
    from aerohumanoid.worlds.camera import StereoCameraModel
    from aerohumanoid.worlds.sim import SimRobot


def create(world: str, world_params: dict[str, Any] | None, params: RobotParams, seed: int = 0,
           gui: bool = False, camera: StereoCameraModel | None = None) -> SimRobot:
    """Build ``world`` with the robot in it and return the backend (see :mod:`aerohumanoid.worlds.world`)."""
    from aerohumanoid.worlds.world import create as _create

    return _create(world, world_params, params, seed=seed, gui=gui, camera=camera)
