"""PyBullet worlds by name: :func:`create`, the runner's backend — the floor, the robot standing at the
origin, then the world's own builder (:mod:`aerohumanoid.worlds.registry`)."""

from __future__ import annotations

import sys
from typing import Any

import pybullet as p

from aerohumanoid.control.params import GRAVITY, RobotParams
from aerohumanoid.worlds.camera import Renderer, StereoCameraModel, attach_renderer, disconnecting, renderer_of
from aerohumanoid.worlds.registry import get_world
from aerohumanoid.worlds.sim import SimRobot

FLOOR_FRICTION = 0.8
FLOOR_VISUAL = (50.0, 50.0, 0.001)
"""m, half extents of the floor's visual slab (EGL renderer only; its top is the plane z = 0)."""
FLOOR_CHECKER = ((255, 255, 255), (173, 198, 255))
"""RGB of the floor's 1 m checker squares, (x + y even, odd), as TinyRenderer draws its own plane."""


def _floor(client: int, clear: bool = False) -> int:
    """The floor: an infinite plane to collide with. Its visual is a grey slab for EGL (whose plugin
    crashes on a plane without a visual shape); ``clear``: none, the plane made clear, which
    TinyRenderer skips (the checker is then drawn by :func:`_floor_checker` once the world is built)."""
    shape = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
    visual = -1
    if renderer_of(client).name == "egl":
        visual = p.createVisualShape(p.GEOM_BOX, halfExtents=FLOOR_VISUAL, visualFramePosition=[0, 0, -FLOOR_VISUAL[2]],
                                     rgbaColor=[0.94, 0.94, 0.94, 1.0], physicsClientId=client)
    floor = p.createMultiBody(0.0, shape, visual, physicsClientId=client)
    if clear and visual == -1:
        p.changeVisualShape(floor, -1, rgbaColor=[0, 0, 0, 0], physicsClientId=client)
    p.changeDynamics(floor, -1, lateralFriction=FLOOR_FRICTION, restitution=0.0, physicsClientId=client)
    return floor


def _floor_checker(client: int) -> int:
    """The floor's look on TinyRenderer, as its own plane draws it (FLOOR_CHECKER), in a body of its own
    with no collision shape, made last: TinyRenderer draws bodies in the order they were made, and
    the floor, mostly hidden behind what stands on it, costs little once they are in the depth buffer
    (the plane drawn first cost a third of a marker box's render in the wall world)."""
    from aerohumanoid.worlds.markers import checker_floor  # OpenCV: only with a camera

    visual, texture = checker_floor(client, FLOOR_VISUAL[0], FLOOR_CHECKER)
    body = p.createMultiBody(0.0, -1, visual, physicsClientId=client)
    p.changeVisualShape(body, -1, textureUniqueId=texture, rgbaColor=[1, 1, 1, 1], physicsClientId=client)
    return body


def create(world: str, world_params: dict[str, Any] | None, params: RobotParams, seed: int = 0,
           gui: bool = False, camera: StereoCameraModel | None = None, renderer: str | None = None,
           whole_frames: bool = False) -> SimRobot:
    """Connect to PyBullet (headless unless ``gui``), build ``world`` and the robot standing in it.

    ``world_params`` are checked by the world's model (KeyError: no such world; ValidationError);
    ``camera``: the head stereo camera's calibration, for ``stereo_images`` (None: no camera). A world
    that fails to build leaves no PyBullet connection behind.

    ``renderer``: the head camera's renderer, ``"egl"``, ``"tiny"`` or ``"auto"`` (None:
    ``$AEROHUMANOID_RENDERER``, else auto; worlds/camera.py). It is chosen right after connecting (the
    EGL plugin draws only bodies created after it), only for a headless world with a camera; which
    one is :func:`aerohumanoid.worlds.camera.renderer_of` ``(robot.client)``. ``whole_frames``: the
    camera will draw whole frames (e.g. a video stream), so auto takes EGL where the machine offers it;
    otherwise auto takes TinyRenderer, cheaper for the marker boxes the missions draw."""
    entry = get_world(world)
    spec = entry.params.model_validate(world_params or {})
    client = p.connect(p.GUI if gui else p.DIRECT)
    try:
        if camera is not None and not gui:
            _say_fallback(attach_renderer(client, renderer, whole_frames))
        p.setGravity(0.0, 0.0, -GRAVITY, physicsClientId=client)
        if gui:
            p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=client)
            p.resetDebugVisualizerCamera(2.0, 40.0, -20.0, [0.0, 0.0, 0.5], physicsClientId=client)
        checker = camera is not None and not gui and renderer_of(client).name != "egl"  # TinyRenderer draws
        floor = _floor(client, clear=checker)
        robot = SimRobot(client, params, seed=seed, floor_id=floor, visual=True, camera=camera)
        entry.build(robot, spec)
        if checker:
            _floor_checker(client)
    except BaseException:
        with disconnecting(client):
            p.disconnect(physicsClientId=client)
        raise
    return robot


_SAID: set[str] = set()


def _say_fallback(info: Renderer) -> None:
    """One line on stderr, once per process, when auto wanted EGL and got TinyRenderer."""
    if info.name == "tiny" and "falling back" in info.detail and info.detail not in _SAID:
        _SAID.add(info.detail)
        print(info.line(), file=sys.stderr)
