"""The shipped worlds' scenes (:mod:`aerohumanoid.worlds.shipped` registers them): ``barrier`` (a box
across the way), ``wall`` (a marked wall and a plate to attach to it) and ``transport`` (a box to
carry), built around a standing :class:`~aerohumanoid.worlds.sim.SimRobot`.

The objects are real bodies: graspable through the robot's :class:`~aerohumanoid.worlds.grasp.GraspMonitor`
and tracked by motion capture (:class:`TrackedObject`, what ``ctx.world_objects`` gives behaviours,
as the paper gave the object's position and, in the aerial manipulation, its pitch). Nothing here
moves a body after it is built; the wall's adhesive (:class:`Adhesive`) is a constraint that
appears only when the plate is pressed face-on against the wall.

World frame: origin on the floor below the robot's start, x forward, z up. Object frames: x is the
object's depth (the plate's adhesive face is its +x face), y its width (gripped across), z up.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np
import pybullet as p

from aerohumanoid.control.params import SensingParams
from aerohumanoid.worlds.grasp import fix_in_place
from aerohumanoid.worlds.markers import add_marker, facing_quaternion, marker_corners_world
from aerohumanoid.worlds.shipped import (
    BarrierParams,
    TransportParams,
    WallParams,
    camera_dictionary,
    check_marker_id,
)
from aerohumanoid.worlds.sim import SimRobot

OBJECT_FRICTION = 0.8
"""lateral friction of the plate and the box (foam, cardboard)."""
BARRIER_FRICTION = 0.8
"""lateral friction of the barrier (as the floor's)."""
WALL_THICKNESS = 0.1
"""m."""
WALL_SIZE = (4.0, 2.5)
"""m, (width along y, height) of the wall, centred in y on the marker, from the floor up."""
MARKER_GAP = 0.001
"""m, the marker's printed face in front of the wall's surface (it is visual-only)."""
ADHESIVE_ANGLE = math.radians(3.0)
"""rad, largest angle between the plate's face and the wall at which the adhesive takes."""
ADHESIVE_GAP = 0.003
"""m, largest distance of the plate's face centre from the wall at which the adhesive takes."""
ADHESIVE_FORCE = 0.5
"""N, least normal force of the plate on the wall (it must be pressed, not brushed)."""
ADHESIVE_HOLD = 200.0
"""N, what the adhesive bond holds."""


def add_box(client: int, size: Sequence[float], mass: float, position: Sequence[float],
            color: Sequence[float], orientation: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
            friction: float = OBJECT_FRICTION) -> int:
    """Body id of a box of full extents ``size`` (3,) m, ``mass`` kg (0: static) at ``position`` (3,)."""
    half = [s / 2 for s in size]
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=list(color), physicsClientId=client)
    body = p.createMultiBody(mass, col, vis, basePosition=list(position), baseOrientation=list(orientation),
                             physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=friction, restitution=0.0, physicsClientId=client)
    return body


class TrackedObject:
    """A rigid object tracked by the motion capture that tracks the robot: same per-run offset,
    same latency, its own jitter and orientation noise. Implements the behaviours' world-object view
    (``name``, ``size``, ``mass``, ``pose()``)."""

    def __init__(self, client: int, body: int, name: str, size: Sequence[float], mass: float,
                 sensing: SensingParams, rng: np.random.Generator, dt: float, bias: np.ndarray) -> None:
        self.client = client
        self.body = body
        self.name = name
        self.size = tuple(float(s) for s in size)
        """m, full extents along the object's x, y, z."""
        self.mass = float(mass)
        """kg."""
        self._rng = rng
        self._bias = np.asarray(bias, float)
        self._att_bias = rng.normal(0.0, sensing.attitude_bias, 3)
        self._delay = round(sensing.position_latency / dt)
        self._noise = np.array([sensing.position_noise] * 3 + [sensing.attitude_noise] * 3)
        """the standard deviations of one frame's draws: position (3,) m, then orientation (3,) rad."""
        self._queue: deque[tuple[Any, Any, np.ndarray]] = deque(maxlen=self._delay + 1)
        """the frames still in flight: (true position, true quaternion, the frame's draws (6,))."""
        self._keys = tuple(f"{name}_{k}" for k in ("x", "y", "z", "roll", "pitch", "yaw"))
        self._measured: tuple[tuple[Any, Any, np.ndarray], np.ndarray] | None = None
        """(the frame at the head of the queue, its measured pose), once :meth:`pose` worked it out."""
        self.sample()

    def true_pose(self) -> np.ndarray:
        """(4, 4) the object's pose in the world now (evaluation only)."""
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        return _pose(pos, orn)

    def sample(self) -> None:
        """Take this tick's measurement (called once per control tick by the simulation). Only the true
        pose and the frame's noise are kept: the measured pose is worked out when a behaviour asks for
        it (:meth:`pose`), from the same numbers in the same order, so most ticks cost one read and
        one draw (the draw keeps the shared generator's sequence as it would be without the laziness)."""
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        # the draws of normal(0.0, self._noise) to the bit, from the same numbers, in 1.6 µs, not 9
        self._queue.append((pos, orn, self._rng.standard_normal(6) * self._noise))

    def pose(self) -> np.ndarray:
        """(4, 4) measured pose in the world frame (motion capture, ``position_latency`` old); worked
        out once per frame, however many times a tick asks."""
        frame = self._queue[0]
        if self._measured is None or self._measured[0] is not frame:
            pos, orn, z = frame
            T = _pose(pos, orn)
            T[:3, 3] += self._bias + z[:3]
            T[:3, :3] = _rotvec(self._att_bias + z[3:]) @ T[:3, :3]
            self._measured = frame, T
        return self._measured[1].copy()

    def telemetry(self) -> dict[str, float]:
        """Log columns ``<name>_x, _y, _z`` (m) and ``_roll, _pitch, _yaw`` (rad): the true pose."""
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        return dict(zip(self._keys, (*pos, *p.getEulerFromQuaternion(orn)), strict=True))


def _pose(pos: Sequence[float], orn: Sequence[float]) -> np.ndarray:
    """(4, 4) the pose of position ``pos`` (3,) m and quaternion ``orn`` (x, y, z, w)."""
    T = np.eye(4)
    T[:3, :3] = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
    T[:3, 3] = pos
    return T


def _rotvec(v: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of the rotation vector ``v`` (3,) rad."""
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        return np.eye(3)
    k = v / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * K @ K


class Adhesive:
    """The plate's adhesive face (its +x face) on a wall plane: sticks where it is pressed face-on.

    Each tick: if the plate touches the wall with at least :data:`ADHESIVE_FORCE`, its face normal is
    within :data:`ADHESIVE_ANGLE` of the wall's and its face centre within :data:`ADHESIVE_GAP` of the
    wall's surface, a fixed constraint bonds it where it is. A plate touching edge-first never sticks.
    """

    def __init__(self, client: int, wall: int, surface_point: np.ndarray, into_wall: np.ndarray,
                 plate: TrackedObject) -> None:
        self.client = client
        self.wall = wall
        self.point = np.asarray(surface_point, float)
        """(3,) m, a point of the wall's surface."""
        self.into = np.asarray(into_wall, float) / np.linalg.norm(into_wall)
        """(3,) unit normal pointing into the wall."""
        self.plate = plate
        self.hold = ADHESIVE_HOLD
        """N, what a bond made now holds (0: none is made; the ``adhesive_weak`` fault lowers it)."""
        self.bond: int | None = None
        self.bonded_at: float | None = None

    def face(self) -> tuple[np.ndarray, np.ndarray]:
        """(face centre (3,) m, face normal (3,)) of the plate's adhesive face, true pose."""
        T = self.plate.true_pose()
        n = T[:3, 0]
        return T[:3, 3] + n * self.plate.size[0] / 2, n

    def update(self) -> None:
        if self.bond is not None or self.hold <= 0.0:
            return
        contacts = p.getContactPoints(bodyA=self.plate.body, bodyB=self.wall, physicsClientId=self.client)
        if not contacts or sum(c[9] for c in contacts) < ADHESIVE_FORCE:
            return
        centre, n = self.face()
        if n @ self.into < math.cos(ADHESIVE_ANGLE) or abs((centre - self.point) @ self.into) > ADHESIVE_GAP:
            return
        self.bond = fix_in_place(self.client, self.wall, -1, self.plate.body, self.hold)


def track_object(robot: SimRobot, body: int, name: str, size: Sequence[float], mass: float) -> TrackedObject:
    """Make ``body`` a world object called ``name`` (box extents ``size`` m, ``mass`` kg): tracked by the
    robot's motion capture (``robot.world_objects[name]``, what behaviours see) and graspable."""
    obj = TrackedObject(robot.client, body, name, size, mass, robot.params.sensing, robot.rng, robot.dt,
                        robot.mocap.bias)
    robot.world_objects[name] = obj
    robot.grasp.add(name, body)
    robot.tick_hooks.append(obj.sample)
    return obj


def _on_stand(robot: SimRobot, name: str, position: Sequence[float], size: Sequence[float], mass: float,
              color: Sequence[float]) -> TrackedObject:
    """An object resting on a narrow static stand whose top is at the object's bottom."""
    x, y, z = position
    d, w, h = size
    top = z - h / 2
    if top > 0.002:
        stand = (0.6 * d, 0.4 * w, top)
        add_box(robot.client, stand, 0.0, (x, y, top / 2), (0.45, 0.35, 0.25, 1.0))
    body = add_box(robot.client, size, mass, (x, y, z + 0.0005), color)
    return track_object(robot, body, name, size, mass)


def build_barrier(robot: SimRobot, params: BarrierParams) -> dict[str, Any]:
    """A static box on the floor (see :class:`~aerohumanoid.worlds.shipped.BarrierParams`); its
    description (body id, centre, size) is ``robot.world_objects["barrier"]``."""
    client = robot.client
    half = [params.thickness / 2, params.width / 2, params.height / 2]
    centre = [params.position[0], params.position[1], params.height / 2]
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.7, 0.5, 0.3, 1.0],
                                 physicsClientId=client)
    body = p.createMultiBody(0.0, shape, visual, basePosition=centre, physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=BARRIER_FRICTION, physicsClientId=client)
    barrier = {"id": body, "position": centre, "size": [params.thickness, params.width, params.height]}
    robot.world_objects["barrier"] = barrier
    return barrier


def build_wall(robot: SimRobot, params: WallParams) -> dict[str, Any]:
    """A wall across the x axis facing the start (−x), a marker on it, a plate on a stand.

    The marker is printed from the camera's dictionary (the world is built to be seen by it; without a
    camera, the shipped head camera's): ValueError if that dictionary has no such id."""
    client = robot.client
    m = params.marker
    dictionary = robot.camera.dictionary if robot.camera is not None else camera_dictionary()
    if m is not None:
        check_marker_id(m.id, dictionary)
    plate = _on_stand(robot, "plate", params.plate.position, params.plate.size, params.plate.mass,
                      (0.2, 0.55, 0.85, 1.0))
    out: dict[str, Any] = {"plate": plate}
    if m is not None:
        mx, my, mz = m.position
        quat = facing_quaternion((-1.0, 0.0, 0.0))
        marker = add_marker(client, dictionary, m.id, m.size, m.position, quat)
        robot.render_regions.append(marker_corners_world(client, marker, dictionary, m.size))
        out["marker"] = marker
        if params.wall:
            surface = np.array([mx + MARKER_GAP, my, 0.0])
            width, height = WALL_SIZE
            wall = add_box(client, (WALL_THICKNESS, width, height), 0.0,
                           (surface[0] + WALL_THICKNESS / 2, my, height / 2), (0.8, 0.78, 0.72, 1.0), friction=0.6)
            adhesive = Adhesive(client, wall, surface, np.array([1.0, 0.0, 0.0]), plate)
            robot.tick_hooks.append(adhesive.update)
            out["wall"], out["adhesive"] = wall, adhesive
    robot.scene = out
    return out


def build_transport(robot: SimRobot, params: TransportParams) -> dict[str, Any]:
    """A box standing on the floor in front of the robot; open floor around."""
    b = params.box
    x, y = b.position
    body = add_box(robot.client, b.size, b.mass, (x, y, b.size[2] / 2 + 0.0005), (0.75, 0.55, 0.3, 1.0))
    box = track_object(robot, body, "box", b.size, b.mass)
    out: dict[str, Any] = {"box": box}
    robot.scene = out
    return out


__all__ = ["Adhesive", "TrackedObject", "add_box", "build_barrier", "build_transport", "build_wall", "track_object"]
