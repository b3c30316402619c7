"""aerohumanoid.worlds: the robot and its worlds in PyBullet (the only package that imports pybullet)."""

from __future__ import annotations

from typing import Any


def create(world: str, world_params: dict[str, Any] | None, params: Any, seed: int = 0, gui: bool = False,
           camera: Any = None) -> Any:
    """Build ``world`` with the robot in it and return the backend (see :mod:`aerohumanoid.worlds.world`)."""
    from aerohumanoid.worlds.world import create as _create

    return _create(world, world_params, params, seed=seed, gui=gui, camera=camera)
