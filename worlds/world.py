"""PyBullet worlds by name: the scene around the robot, and :func:`create`, the runner's backend."""

from __future__ import annotations

from typing import Any

import pybullet as p

from aerohumanoid.control.params import RobotParams
from aerohumanoid.control.world_params import BarrierParams, check_world
from aerohumanoid.worlds.camera import StereoCameraModel
from aerohumanoid.worlds.scenes import SCENES
from aerohumanoid.worlds.sim import SimRobot

FLOOR_FRICTION = 0.8


def _floor(client: int) -> int:
    shape = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
    floor = p.createMultiBody(0.0, shape, physicsClientId=client)
    p.changeDynamics(floor, -1, lateralFriction=FLOOR_FRICTION, restitution=0.0, physicsClientId=client)
    return floor


def _barrier(client: int, spec: BarrierParams) -> dict[str, Any]:
    """A static box on the floor (see :class:`BarrierParams`); returns its description for behaviours."""
    half = [spec.thickness / 2, spec.width / 2, spec.height / 2]
    centre = [spec.position[0], spec.position[1], spec.height / 2]
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.7, 0.5, 0.3, 1.0],
                                 physicsClientId=client)
    body = p.createMultiBody(0.0, shape, visual, basePosition=centre, physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=FLOOR_FRICTION, physicsClientId=client)
    return {"id": body, "position": centre, "size": [spec.thickness, spec.width, spec.height]}


def create(world: str, world_params: dict[str, Any] | None, params: RobotParams, seed: int = 0,
           gui: bool = False, camera: StereoCameraModel | None = None) -> SimRobot:
    """Connect to PyBullet (headless unless ``gui``), build ``world`` and the robot standing in it.

    ``camera``: the head stereo camera's calibration, for ``stereo_images`` (None: no camera)."""
    spec = check_world(world, world_params)
    client = p.connect(p.GUI if gui else p.DIRECT)
    p.setGravity(0.0, 0.0, -9.80665, physicsClientId=client)
    if gui:
        p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=client)
        p.resetDebugVisualizerCamera(2.0, 40.0, -20.0, [0.0, 0.0, 0.5], physicsClientId=client)
    floor = _floor(client)
    objects: dict[str, Any] = {}
    if isinstance(spec, BarrierParams):
        objects["barrier"] = _barrier(client, spec)
    robot = SimRobot(client, params, seed=seed, floor_id=floor, world_objects=objects, visual=True, camera=camera)
    if world in SCENES:  # manipulation worlds: objects tracked by mocap, graspable, around the standing robot
        SCENES[world](robot, spec)
    return robot
