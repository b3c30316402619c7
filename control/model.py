"""Kinematic and mass model of the flying humanoid, built from the robot parameters.

Pure numpy: the simulation (``worlds/``) builds its PyBullet body from this model, and the
controllers and design tools use its forward kinematics, so both see the same robot.

Tree (base first): the flight unit is the base; its frame is the **CoG frame** of paper II-A (origin
at the whole robot's CoG in the nominal air posture, x forward, z up). Three vectoring servos carry
the rotors at (d_f, ±l, h) and (−d_r, 0, h). The clutch, a pitch joint on the flight unit, carries
the humanoid's torso: clutch angle = torso pitch − flight-unit pitch (paper eq. 13). The torso
carries the 2-DoF neck and head (stereo camera), two 5-DoF arms with a gripper each, and two 4-DoF
legs (hip roll, hip pitch, knee, ankle pitch) whose feet carry two passive wheels at the heel, of a
radius equal to the heel's height over the sole.

Sign conventions: pitch joints turn about +y, so a positive angle tips a link's −z end backward
(knees bend forward with positive angles, a positive hip pitch swings the leg backward).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np

from aerohumanoid.control.params import HumanoidParams, RobotParams

JointType = Literal["revolute", "prismatic", "continuous", "fixed"]
Group = Literal["servo", "clutch", "neck", "arm", "gripper", "leg", "wheel", "none"]


@dataclass(frozen=True)
class Shape:
    """A box (size = full extents, m) or cylinder (size = (radius, length), axis along the link's y)."""

    kind: Literal["box", "cylinder", "sphere"]
    size: tuple[float, ...]
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    color: tuple[float, float, float, float] = (0.6, 0.6, 0.65, 1.0)
    collide: bool = True


@dataclass(frozen=True)
class Link:
    """One rigid body and the joint that connects it to its parent."""

    name: str
    parent: str | None
    joint: JointType
    axis: tuple[float, float, float]
    origin: tuple[float, float, float]
    """m, joint (= link frame) position in the parent's link frame; link axes are parallel to the
    parent's at zero joint angle."""
    mass: float
    com: tuple[float, float, float]
    """m, centre of mass in the link frame."""
    inertia: tuple[float, float, float]
    """kg·m², principal moments about the COM, along the link axes."""
    shapes: tuple[Shape, ...] = ()
    group: Group = "none"
    limits: tuple[float, float] = (-math.pi, math.pi)
    max_torque: float = 0.0
    """N·m (N for prismatic) the actuator can give; 0 for a passive joint."""
    max_speed: float = 0.0
    """rad/s (m/s)."""


def _box_inertia(m: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    return (m * (y * y + z * z) / 12, m * (x * x + z * z) / 12, m * (x * x + y * y) / 12)


def _cyl_inertia_y(m: float, r: float, length: float) -> tuple[float, float, float]:
    side = m * (3 * r * r + length * length) / 12
    return (side, m * r * r / 2, side)


@dataclass(frozen=True)
class HumanoidGeometry:
    """Dimensions of the humanoid (m), chosen within KHR-W's 170 × 160 × 350 mm (paper Table II)."""

    torso: tuple[float, float, float] = (0.08, 0.12, 0.12)
    hip_y: float = 0.032
    thigh: float = 0.065
    shin: float = 0.065
    ankle_height: float = 0.025
    """ankle joint above the sole."""
    foot: tuple[float, float, float] = (0.09, 0.05, 0.008)
    foot_forward: float = 0.012
    """foot centre ahead of the ankle."""
    wheel_y: float = 0.016
    """each heel wheel's lateral offset from the foot's centre line."""
    shoulder: tuple[float, float] = (0.075, 0.11)
    """(y, z) of the shoulder joints in the torso frame."""
    upper_arm: float = 0.06
    forearm: float = 0.06
    hand: float = 0.035
    neck_z: float = 0.125
    head: tuple[float, float, float] = (0.05, 0.06, 0.05)
    clutch_on_torso: tuple[float, float, float] = (-0.055, 0.0, 0.10)
    """clutch pivot on the torso's back, torso frame."""
    camera_baseline: float = 0.06
    camera_on_head: tuple[float, float, float] = (0.026, 0.0, 0.03)
    """midpoint of the stereo pair in the head frame (looking along head +x)."""


# Mass budget of the humanoid (kg); the torso takes what remains of the 1.691 kg.
_MASSES = {
    "neck": 0.03, "head": 0.10,
    "shoulder": 0.03, "upper_arm": 0.04, "elbow": 0.02, "forearm": 0.04, "hand": 0.03, "finger": 0.01,
    "hip": 0.03, "thigh": 0.09, "shin": 0.09, "foot": 0.075, "wheel": 0.01,
}


@dataclass
class RobotModel:
    """The whole robot: links in tree order (parents before children), base first."""

    params: RobotParams
    geometry: HumanoidGeometry
    links: list[Link]
    postures: dict[str, dict[str, float]] = field(default_factory=dict)
    """Named joint postures (rad): 'air', 'leg', 'wheel'."""

    def __post_init__(self) -> None:
        self.index = {lk.name: i for i, lk in enumerate(self.links)}
        self.joints = [lk for lk in self.links[1:] if lk.joint != "fixed"]
        # the tree as arrays, for fast forward kinematics
        self._parent = [self.index[lk.parent] if lk.parent else 0 for lk in self.links]
        self._origin = np.array([lk.origin for lk in self.links], float)
        self._axis = np.array([lk.axis for lk in self.links], float)
        self._com = np.array([lk.com for lk in self.links], float)
        self._mass = np.array([lk.mass for lk in self.links], float)
        self._turns = [lk.joint in ("revolute", "continuous") for lk in self.links]
        self._slides = [lk.joint == "prismatic" for lk in self.links]
        self._frames_cache: list[tuple[dict[str, float], bytes | None, np.ndarray, np.ndarray]] = []
        """The last FRAMES_CACHED (q, base, R, P) of :meth:`frames`: the checks of one control tick
        ask for the same joints' frames several times (soles, wheels, CoG)."""
        self._chains: dict[tuple[str, ...], tuple[int, ...]] = {}
        """Link names → the indices of their chains from the base, in model order (:meth:`transforms_of`)."""
        self._origin_f = [tuple(float(v) for v in o) for o in self._origin]
        self._axis_f = [tuple(float(v) for v in a) for a in self._axis]

    @property
    def base(self) -> Link:
        return self.links[0]

    @property
    def mass(self) -> float:
        return sum(lk.mass for lk in self.links)

    def joint_names(self, group: Group | None = None) -> list[str]:
        return [j.name for j in self.joints if group is None or j.group == group]

    def joint_targets(self, posture: str) -> dict[str, float]:
        """rad, the humanoid's servo targets of a named posture (without the clutch)."""
        servos = {"neck", "arm", "leg", "gripper"}
        return {k: v for k, v in self.postures[posture].items() if self.links[self.index[k]].group in servos}

    def frames(self, q: dict[str, float], base: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(R (n, 3, 3), p (n, 3)): every link frame's rotation and origin, in the frame ``base`` (4, 4)
        is given in (default: the base frame), links in model order. Joints missing from ``q`` are at 0.

        The last :data:`FRAMES_CACHED` results are kept (compared by value) and returned as copies."""
        key = None if base is None else np.asarray(base, float).tobytes()
        for cq, ck, cR, cP in self._frames_cache:
            if ck == key and cq == q:
                return cR.copy(), cP.copy()
        R, P = self._frames(q, base)
        self._frames_cache.insert(0, (dict(q), key, R.copy(), P.copy()))
        del self._frames_cache[FRAMES_CACHED:]
        return R, P

    def _frames(self, q: dict[str, float], base: np.ndarray | None, order: Iterable[int] | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """Every link's frame, or (``order``: link indices, each after its parent) only those."""
        n = len(self.links)
        R = np.empty((n, 3, 3))
        P = np.empty((n, 3))
        if base is None:
            R[0], P[0] = np.eye(3), 0.0
        else:
            base = np.asarray(base, float)
            R[0], P[0] = base[:3, :3], base[:3, 3]
        links, parent, origin, axis = self.links, self._parent, self._origin, self._axis
        for i in range(1, n) if order is None else order:
            Rp = R[parent[i]]
            P[i] = P[parent[i]] + Rp @ origin[i]
            angle = q.get(links[i].name, 0.0)
            if angle and self._turns[i]:
                R[i] = Rp @ rotation(axis[i], angle)
            else:
                R[i] = Rp
                if angle and self._slides[i]:
                    P[i] += Rp @ (axis[i] * angle)
        return R, P

    def link_transforms(self, q: dict[str, float], base: np.ndarray | None = None) -> list[np.ndarray]:
        """(4, 4) pose of every link frame, in the frame ``base`` (4, 4) is given in (default: base frame).

        Joints missing from ``q`` are at 0.
        """
        R, P = self.frames(q, base)
        T = np.zeros((len(self.links), 4, 4))
        T[:, :3, :3], T[:, :3, 3], T[:, 3, 3] = R, P, 1.0
        return list(T)

    def transforms_of(self, names: tuple[str, ...], q: dict[str, float], base: np.ndarray | None = None
                      ) -> dict[int, np.ndarray]:
        """Link index → (4, 4) pose of the links ``names`` only, as :meth:`link_transforms` gives them (the
        same numbers): only their chains from the base are worked out, e.g. the feet and wheels (a dozen
        links of 31) for a check made every tick (``ground.sole_clearance``). Not cached."""
        R, P = self._frames(q, base, self._chain(names))
        out = {}
        for name in names:
            i = self.index[name]
            T = np.zeros((4, 4))
            T[:3, :3], T[:3, 3], T[3, 3] = R[i], P[i], 1.0
            out[i] = T
        return out

    def _chain(self, names: tuple[str, ...]) -> tuple[int, ...]:
        """The indices of the links ``names`` and of their chains from the base, a parent before its child."""
        order = self._chains.get(names)
        if order is None:
            links: set[int] = set()
            for name in names:
                i = self.index[name]
                while i > 0 and i not in links:
                    links.add(i)
                    i = self._parent[i]
            order = self._chains[names] = tuple(sorted(links))  # model order: a parent before its child
        return order

    def heights_of(self, names: tuple[str, ...], q: dict[str, float], up: tuple[float, float, float]
                   ) -> dict[int, tuple[tuple[float, float, float], float]]:
        """Link index → (the bottom row of its rotation, its origin's height) for the links ``names``, with
        ``up`` the bottom row of the base frame's rotation and the base origin at height 0: the part of
        :meth:`transforms_of` that a height needs (a point's height is row · point + height), in plain
        floats (``ground.sole_clearance``, asked every tick on the wheels: 18 against 151 µs a call)."""
        out: dict[int, tuple[tuple[float, float, float], float]] = {0: (up, 0.0)}
        links, parent, origin, axis = self.links, self._parent, self._origin_f, self._axis_f
        for i in self._chain(names):
            (a, b, c), h = out[parent[i]]
            ox, oy, oz = origin[i]
            h += a * ox + b * oy + c * oz
            angle = q.get(links[i].name, 0.0)
            if angle and self._turns[i]:  # the row times rotation(axis, angle)
                (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = _rotation_rows(axis[i], angle)
                out[i] = (a * r00 + b * r10 + c * r20, a * r01 + b * r11 + c * r21, a * r02 + b * r12 + c * r22), h
                continue
            if angle and self._slides[i]:
                ax, ay, az = axis[i]
                h += (a * ax + b * ay + c * az) * angle
            out[i] = (a, b, c), h
        return {self.index[n]: out[self.index[n]] for n in names}

    def cog(self, q: dict[str, float], base: np.ndarray | None = None, links: set[str] | None = None) -> np.ndarray:
        """(3,) m, centre of mass of all links (or of ``links``) in the frame of ``base``."""
        R, P = self.frames(q, base)
        centres = np.einsum("nij,nj->ni", R, self._com) + P
        m = self._mass
        if links is not None:
            m = m * np.array([lk.name in links for lk in self.links])
        return (m[:, None] * centres).sum(axis=0) / m.sum()

    def humanoid_links(self) -> set[str]:
        """Names of the links below (and including) the torso."""
        names = {"torso"}
        for lk in self.links:
            if lk.parent in names:
                names.add(lk.name)
        return names

    def inertia_about_cog(self, q: dict[str, float]) -> np.ndarray:
        """(3, 3) kg·m², whole-robot inertia about its CoG, in the base (CoG) frame."""
        Ts = self.link_transforms(q)
        c = self.cog(q)
        inertia = np.zeros((3, 3))
        for lk, T in zip(self.links, Ts, strict=True):
            R = T[:3, :3]
            r = R @ np.asarray(lk.com) + T[:3, 3] - c
            inertia += R @ np.diag(lk.inertia) @ R.T + lk.mass * (r @ r * np.eye(3) - np.outer(r, r))
        return inertia

    def camera_in_head(self) -> np.ndarray:
        """(4, 4) pose of the left stereo camera in the head link frame, OpenCV axes (x right,
        y down, z forward along the head's x); the right camera is ``baseline`` to its right."""
        g = self.geometry
        T = np.eye(4)
        T[:3, :3] = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
        T[:3, 3] = np.asarray(g.camera_on_head) + np.array([0.0, g.camera_baseline / 2, 0.0])
        return T

    def camera_pose(self, q: dict[str, float], base: np.ndarray | None = None) -> np.ndarray:
        """(4, 4) pose of the left camera (OpenCV axes) in the frame ``base`` is given in."""
        return self.link_transforms(q, base)[self.index["head"]] @ self.camera_in_head()

    def sole_corners(self, q: dict[str, float], base: np.ndarray | None = None,
                     transforms: Mapping[int, np.ndarray] | None = None) -> np.ndarray:
        """(8, 3) m, the four sole corners of the left then the right foot (``transforms``: the links'
        poses for these ``q`` and ``base``, if they are known: :meth:`transforms_of` :data:`FEET_AND_WHEELS`)."""
        g = self.geometry
        Ts = self.link_transforms(q, base) if transforms is None else transforms
        pts = []
        for side in ("l", "r"):
            T = Ts[self.index[f"{side}_foot"]]
            for dx in (-g.foot[0] / 2, g.foot[0] / 2):
                for dy in (-g.foot[1] / 2, g.foot[1] / 2):
                    p = np.array([g.foot_forward + dx, dy, -g.ankle_height, 1.0])
                    pts.append((T @ p)[:3])
        return np.array(pts)

    def wheel_contacts(self, q: dict[str, float], base: np.ndarray | None = None,
                       transforms: Mapping[int, np.ndarray] | None = None) -> np.ndarray:
        """(4, 3) m, lowest points of the four heel wheels (their ground contacts when level);
        ``transforms`` as for :meth:`sole_corners`."""
        Ts = self.link_transforms(q, base) if transforms is None else transforms
        r = self.params.humanoid.heel_height
        out = []
        for name in ("l_wheel_in", "l_wheel_out", "r_wheel_in", "r_wheel_out"):
            T = Ts[self.index[name]]
            out.append(T[:3, 3] - np.array([0.0, 0.0, r]))
        return np.array(out)


FEET_AND_WHEELS = ("l_foot", "r_foot", "l_wheel_in", "l_wheel_out", "r_wheel_in", "r_wheel_out")
"""The links :meth:`RobotModel.sole_corners` and :meth:`RobotModel.wheel_contacts` read."""
FRAMES_CACHED = 4
"""How many recent (joints, base) results :meth:`RobotModel.frames` keeps."""


def _rotation_rows(axis: tuple[float, float, float] | np.ndarray, angle: float) -> list[list[float]]:
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    C = 1.0 - c
    return [
        [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
        [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
        [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
    ]


def rotation(axis: tuple[float, float, float] | np.ndarray, angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` rad about unit ``axis``."""
    return np.array(_rotation_rows(axis, angle))


def transform(axis: tuple[float, float, float] | np.ndarray, angle: float,
              origin: tuple[float, float, float] | np.ndarray) -> np.ndarray:
    """(4, 4) homogeneous transform: :func:`rotation` by ``angle`` about ``axis``, translated by
    ``origin``; one array built, not an identity filled in (the IK's inner loop builds six)."""
    (r0, r1, r2), (ox, oy, oz) = _rotation_rows(axis, angle), origin
    return np.array([[*r0, ox], [*r1, oy], [*r2, oz], [0.0, 0.0, 0.0, 1.0]])


def rot_y(angle: float) -> np.ndarray:
    return rotation((0.0, 1.0, 0.0), angle)


_SKIN = (0.85, 0.85, 0.88, 1.0)
_DARK = (0.25, 0.25, 0.3, 1.0)
_At = Callable[[float, float, float], tuple[float, float, float]]
"""A point given from the pelvis centre, in the torso's link frame (the clutch pivot)."""


def _humanoid_links(p: RobotParams, g: HumanoidGeometry, clutch_origin: tuple[float, float, float]) -> list[Link]:
    """The humanoid's links: torso (its frame the clutch pivot on its back, at ``clutch_origin`` in the
    flight unit's), neck, head, then each side's arm, leg and heel wheels."""
    hp = p.humanoid
    m = _MASSES
    arm_torque, speed = hp.arm_joint_torque, hp.joint_speed
    limb_mass = 2 * (m["shoulder"] + m["upper_arm"] + m["elbow"] + m["forearm"] + m["hand"] + m["finger"]) + 2 * (
        m["hip"] + m["thigh"] + m["shin"] + m["foot"] + 2 * m["wheel"]
    )
    torso_mass = hp.mass - limb_mass - m["neck"] - m["head"]
    tx, ty, tz = g.torso
    # the torso's link frame is the clutch pivot on its back; o is the pelvis centre from there
    o = -np.asarray(g.clutch_on_torso)

    def at(x: float, y: float, z: float) -> tuple[float, float, float]:
        return (float(o[0] + x), float(o[1] + y), float(o[2] + z))

    links = [
        Link("torso", "flight_unit", "revolute", (0, 1, 0), clutch_origin, torso_mass, at(0.0, 0.0, tz / 2),
             _box_inertia(torso_mass, tx, ty, tz), (Shape("box", g.torso, at(0, 0, tz / 2), _SKIN),),
             "clutch", (-math.pi / 2, math.pi / 2), p.clutch.torque, 2.0),
        Link("neck", "torso", "revolute", (0, 0, 1), at(0.0, 0.0, g.neck_z), m["neck"], (0, 0, 0.007),
             _box_inertia(m["neck"], 0.02, 0.02, 0.015), (), "neck", (-1.5, 1.5), arm_torque, speed),
        Link("head", "neck", "revolute", (0, 1, 0), (0.0, 0.0, 0.015), m["head"], (0, 0, g.head[2] / 2),
             _box_inertia(m["head"], *g.head), (Shape("box", g.head, (0, 0, g.head[2] / 2), _DARK),),
             "neck", (-1.0, 1.0), arm_torque, speed),
    ]
    for side, s in (("l", 1.0), ("r", -1.0)):
        links += _arm_links(hp, g, at, side, s)
        links += _leg_links(hp, g, at, side, s)
    return links


def _arm_links(hp: HumanoidParams, g: HumanoidGeometry, at: _At, side: str, s: float) -> list[Link]:
    """Shoulder, upper arm, elbow, forearm, hand and finger of arm ``side`` ('l', 'r'; ``s`` +1, -1)."""
    m = _MASSES
    arm_torque, speed = hp.arm_joint_torque, hp.joint_speed
    ua, fa = g.upper_arm, g.forearm
    return [
        Link(f"{side}_shoulder", "torso", "revolute", (0, 1, 0), at(0.0, s * g.shoulder[0], g.shoulder[1]),
             m["shoulder"], (0, s * 0.01, 0), _box_inertia(m["shoulder"], 0.02, 0.02, 0.02), (),
             "arm", (-math.pi, math.pi), arm_torque, speed),
        Link(f"{side}_upper_arm", f"{side}_shoulder", "revolute", (1, 0, 0), (0.0, s * 0.02, 0.0),
             m["upper_arm"], (0, 0, -ua / 2), _box_inertia(m["upper_arm"], 0.025, 0.025, ua),
             (Shape("box", (0.025, 0.025, ua), (0, 0, -ua / 2), _SKIN),),
             "arm", (-1.6, 1.6), arm_torque, speed),
        Link(f"{side}_elbow", f"{side}_upper_arm", "revolute", (0, 0, 1), (0.0, 0.0, -ua), m["elbow"],
             (0, 0, -0.005), _box_inertia(m["elbow"], 0.02, 0.02, 0.01), (), "arm", (-1.6, 1.6), arm_torque, speed),
        Link(f"{side}_forearm", f"{side}_elbow", "revolute", (0, 1, 0), (0.0, 0.0, -0.01), m["forearm"],
             (0, 0, -fa / 2), _box_inertia(m["forearm"], 0.025, 0.025, fa),
             (Shape("box", (0.025, 0.025, fa), (0, 0, -fa / 2), _SKIN),), "arm", (-2.4, 0.2), arm_torque, speed),
        Link(f"{side}_hand", f"{side}_forearm", "revolute", (0, 1, 0), (0.0, 0.0, -fa), m["hand"],
             (0, 0, -g.hand / 2), _box_inertia(m["hand"], 0.03, 0.012, g.hand),
             (Shape("box", (0.03, 0.012, g.hand), (0, 0, -g.hand / 2), _DARK),),
             "arm", (-1.6, 1.6), arm_torque, speed),
        Link(f"{side}_finger", f"{side}_hand", "prismatic", (0, -s, 0), (0.0, -s * 0.008, -g.hand * 0.6),
             m["finger"], (0, 0, -0.01), _box_inertia(m["finger"], 0.02, 0.006, 0.02),
             (Shape("box", (0.02, 0.006, 0.02), (0, 0, -0.01), _DARK),), "gripper", (0.0, 0.02), 5.0, 0.1),
    ]


def _leg_links(hp: HumanoidParams, g: HumanoidGeometry, at: _At, side: str, s: float) -> list[Link]:
    """Hip, thigh, shin, foot and the two heel wheels of leg ``side`` ('l', 'r'; ``s`` +1, -1)."""
    m = _MASSES
    leg_torque, speed = hp.leg_joint_torque, hp.joint_speed
    r_wheel = hp.heel_height
    fx, fy, fz = g.foot
    links = [
        Link(f"{side}_hip", "torso", "revolute", (1, 0, 0), at(0.0, s * g.hip_y, 0.0), m["hip"], (0, 0, -0.01),
             _box_inertia(m["hip"], 0.03, 0.03, 0.02), (), "leg", (-0.8, 0.8), leg_torque, speed),
        Link(f"{side}_thigh", f"{side}_hip", "revolute", (0, 1, 0), (0.0, 0.0, -0.005), m["thigh"],
             (0, 0, -g.thigh / 2), _box_inertia(m["thigh"], 0.03, 0.035, g.thigh),
             (Shape("box", (0.03, 0.035, g.thigh), (0, 0, -g.thigh / 2), _SKIN),),
             "leg", (-2.0, 1.0), leg_torque, speed),
        Link(f"{side}_shin", f"{side}_thigh", "revolute", (0, 1, 0), (0.0, 0.0, -g.thigh), m["shin"],
             (0, 0, -g.shin / 2), _box_inertia(m["shin"], 0.03, 0.035, g.shin),
             (Shape("box", (0.03, 0.035, g.shin), (0, 0, -g.shin / 2), _SKIN),),
             "leg", (0.0, 2.4), leg_torque, speed),
        Link(f"{side}_foot", f"{side}_shin", "revolute", (0, 1, 0), (0.0, 0.0, -g.shin), m["foot"],
             (g.foot_forward, 0, -g.ankle_height + fz), _box_inertia(m["foot"], fx, fy, fz),
             (Shape("box", g.foot, (g.foot_forward, 0, -g.ankle_height + fz / 2), _DARK),),
             "leg", (-1.2, 1.2), leg_torque, speed),
    ]
    heel_x = g.foot_forward - fx / 2
    for wname, wy in (("in", -s * g.wheel_y), ("out", s * g.wheel_y)):
        links.append(
            Link(f"{side}_wheel_{wname}", f"{side}_foot", "continuous", (0, 1, 0),
                 (heel_x, wy, -g.ankle_height + r_wheel), m["wheel"], (0, 0, 0),
                 _cyl_inertia_y(m["wheel"], r_wheel, 0.008),
                 (Shape("cylinder", (r_wheel, 0.008), (0, 0, 0), (0.1, 0.1, 0.1, 1.0)),), "wheel",
                 (-math.inf, math.inf), 0.0, 0.0)
        )
    return links


def _flight_unit_links(p: RobotParams) -> list[Link]:
    fu = p.flight_unit
    base_mass = fu.mass - 3 * fu.rotor_mass + p.payload_mass
    span = (fu.d_f + fu.d_r, 2 * fu.l, 0.05)
    frame = (0.2, 0.3, 0.05)
    links = [
        Link("flight_unit", None, "fixed", (0, 0, 1), (0, 0, 0), base_mass, (0.0, 0.0, fu.h),
             _box_inertia(base_mass, *span),
             (Shape("box", frame, (0.0, 0.0, fu.h), (0.15, 0.15, 0.18, 1.0)),
              Shape("box", (fu.d_f + fu.d_r, 0.03, 0.03), ((fu.d_f - fu.d_r) / 2, 0.0, fu.h), (0.1, 0.1, 0.1, 1.0)),
              Shape("box", (0.03, 2 * fu.l, 0.03), (fu.d_f, 0.0, fu.h), (0.1, 0.1, 0.1, 1.0)))),
    ]
    axes = ((0, 1, 0), (0, 1, 0), (-1, 0, 0))  # rotor 3 about −x, so +α tilts its thrust toward +y
    for i, (pos, axis) in enumerate(zip(fu.rotor_positions(), axes, strict=True), start=1):
        links.append(
            Link(f"rotor_{i}", "flight_unit", "revolute", axis, tuple(pos), fu.rotor_mass, (0, 0, 0),
                 _cyl_inertia_y(fu.rotor_mass, 0.04, 0.06),
                 (Shape("cylinder", (0.042, 0.06), (0, 0, 0), (0.8, 0.3, 0.1, 1.0)),),
                 "servo", (fu.alpha_min, fu.alpha_max), fu.servo_torque, fu.servo_speed)
        )
    return links


def _posture(theta_clutch: float, g: HumanoidGeometry, knee: float, lean: float) -> dict[str, float]:
    """Joint angles with the torso pitched ``theta_clutch`` from a level flight unit, feet flat.

    ``knee`` bends the knees; ``lean`` (rad) tilts the legs forward about the ankles, which moves
    the feet backward under the CoG.
    """
    hip = -theta_clutch - knee / 2 + lean
    ankle = -(theta_clutch + hip + knee)
    q = {}
    for side in ("l", "r"):
        q.update({f"{side}_thigh": hip, f"{side}_shin": knee, f"{side}_foot": ankle, f"{side}_hip": 0.0})
        # arms hang along the body, forearms slightly forward: a pose for flight and standing
        q.update({f"{side}_shoulder": -0.3, f"{side}_forearm": -0.6})
    q["torso"] = theta_clutch
    q["head"] = -theta_clutch  # keep the camera level
    return q


MOUNT_CODE = tuple(f"aerohumanoid.control.{m}" for m in ("model", "params", "types", "yamlio", "design_cache"))
"""The modules :func:`build_model`'s mount depends on: their source is part of its cache key."""
_MOUNTS: dict[str, tuple[tuple[float, float, float], float]] = {}
""":func:`build_model`'s fixed point by its key (canonical JSON), for the process."""
_MOUNTS_MAX = 32


def build_model(params: RobotParams, geometry: HumanoidGeometry | None = None) -> RobotModel:
    """The model, with the clutch pivot placed so that the whole robot's CoG is the CoG frame's origin
    in the air posture, and that posture's feet centred under it (so the robot stands).

    The placement is a 30-step fixed point (~40 ms); its result, the pivot and the legs' lean, is kept
    for the process and on disk (control/design_cache.py, keyed by the parameters, the geometry and
    this module's source), and the model is built from it: the same model to the bit."""
    from aerohumanoid.control import design_cache

    g = geometry or HumanoidGeometry()
    theta = params.clutch.angle_air
    payload = params.payload_mass
    params = params.with_overrides({"payload_mass": 0.0})  # the mount is designed without payload
    fu_links = _flight_unit_links(params)
    code = design_cache.code_version(MOUNT_CODE)
    key = {"params": params.model_dump(mode="json"), "geometry": asdict(g), "code": code}
    name = design_cache.canonical(key)
    mount = _MOUNTS.get(name)
    if mount is None:
        def decode(record: dict[str, Any]) -> tuple[tuple[float, float, float], float]:
            x, y, z = (float(v) for v in record["clutch"])
            return (x, y, z), float(record["lean"])

        mount = design_cache.remembered("mount", key if code is not None else None,
                                        lambda: _place_mount(params, g, fu_links, theta),
                                        lambda m: {"clutch": list(m[0]), "lean": m[1]}, decode)
        if len(_MOUNTS) >= _MOUNTS_MAX:
            _MOUNTS.pop(next(iter(_MOUNTS)))
        _MOUNTS[name] = mount
    clutch, lean = mount
    q = _posture(theta, g, _KNEE, lean)
    if payload:
        params = params.with_overrides({"payload_mass": payload})
        fu_links = _flight_unit_links(params)
    pivot = tuple(np.array(clutch))  # numpy floats, as the placement leaves them
    model = RobotModel(params, g, fu_links + _humanoid_links(params, g, pivot))
    model.postures = {"air": q, "leg": dict(q)}
    return model


_KNEE = 0.35
"""rad, the knees' bend in the leg and air postures."""


def _place_mount(params: RobotParams, g: HumanoidGeometry, fu_links: list[Link], theta: float
                 ) -> tuple[tuple[float, float, float], float]:
    """(clutch pivot (3,) m, the legs' lean rad of the posture) placing the whole robot's CoG at the
    CoG frame's origin with the feet centred under it."""
    fu_mass = sum(lk.mass for lk in fu_links)
    fu_cog = sum((lk.mass * (np.asarray(lk.origin) + lk.com) for lk in fu_links), np.zeros(3)) / fu_mass
    lean = 0.0
    clutch = np.array([-0.08, 0.0, -0.05])
    model = RobotModel(params, g, fu_links + _humanoid_links(params, g, tuple(clutch)))
    hum = model.humanoid_links()
    hum_mass = sum(lk.mass for lk in model.links if lk.name in hum)  # in link order: a set's order varies by run
    lean_q = lean
    for _ in range(30):
        lean_q = lean
        q = _posture(theta, g, _KNEE, lean)
        model = RobotModel(params, g, fu_links + _humanoid_links(params, g, tuple(clutch)))
        # where the humanoid's CoG must be (base frame) for the total CoG to sit at the origin
        want = -fu_mass * fu_cog / hum_mass
        have = model.cog(q, links=hum)
        clutch = clutch + (want - have)
        model = RobotModel(params, g, fu_links + _humanoid_links(params, g, tuple(clutch)))
        feet = model.sole_corners(q).mean(axis=0)
        # lean the legs so the feet's centre lies under the CoG (x); the legs are ~0.15 m long
        lean += math.atan2(feet[0], 0.15) * 0.8
    x, y, z = clutch.tolist()
    return (x, y, z), lean_q
