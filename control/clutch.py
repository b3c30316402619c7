"""Desired clutch angle (paper II-E, eq. 13): the clutch angles that keep the CoG over the support.

    theta_clutch in { theta_torso(q) - theta_fu  |  CoG(q) in S(q) }                    (eq. 13)

Frames. The **level frame** has its origin at the flight unit's base (CoG-frame) origin, x forward and
z up with the ground horizontal; the flight unit is pitched ``theta_fu`` in it (right-handed about +y,
positive nose down, as in :mod:`aerohumanoid.control.design`; the paper's optimum is 0, level). The
ground is the horizontal plane through the lowest support point; the CoG's ground projection is its
(x, y) in this frame. All angles rad, lengths m.

Posture families (``theta_clutch`` is the torso joint; positive tips the torso's top forward):

- **leg** and **air**: the legs keep the model's posture *in the level frame* (its knee bend and
  forward lean), the hip pitch absorbs the torso's tilt and the ankle keeps the sole level. Turning
  the torso about the clutch pivot on its back swings the pelvis, and with it the feet, fore and aft
  under the flight unit. Air is the same as leg (paper II-E: the feet must be level for take-off
  and landing); it is computed from the model's air posture. Support: the convex hull of the 8 sole
  corners; margin: the signed distance of the CoG's projection to its boundary (+ inside).
- **wheel**: the posture the ``transform`` behaviour takes, by the ground-locomotion IK of
  :mod:`aerohumanoid.control.gait` (:func:`~aerohumanoid.control.gait.wheel_posture`): toes up by
  :data:`~aerohumanoid.control.gait.TOE_UP` about the heel-wheel axles, the axles at the leg stance's
  height and moved fore-aft until they are under the whole robot's CoG. Valid when

  1. that IK has a solution within the joint limits (the legs reach the CoG),
  2. the soles, and every other body part but the wheels, are at least :data:`WHEEL_SOLE_CLEARANCE`
     above the floor (what the behaviour requires of the soles),
  3. the CoG projects onto the wheel-contact segment (the outermost wheel contacts) within
     ``tolerance`` of its line (a band, default :data:`WHEEL_TOLERANCE`) and between its ends,
  4. the behaviour's leg → wheel path (:func:`~aerohumanoid.control.gait.leg_to_wheel`, from the
     leg mode's clutch angle) stays within the joint limits — ``path_from`` given, flight unit level.

  The margin is the smallest of three distances (m): the CoG projection's distance to the nearer
  end of the segment (``"segment"``); the clearance beyond its minimum (``"clearance"``); the legs'
  joint-limit distance (``"joints"``), the smallest distance (rad) of a leg joint (hip roll, hip
  pitch, knee, ankle; both legs) to its limits in the stance and at every sample of the path,
  times the leg's length (thigh + shin): about how far the axle moves before a joint stops it. The
  knee's limit at 0 (straight leg) is the legs' reach. A term that does not change with the angle
  (the clearance: the toe-up pitch fixes it) can be the smallest everywhere; between angles of equal
  margin the choice takes the larger next-smallest term (leximin), so the joint room decides.

The whole robot's CoG counts the flight unit: it rides on the clutch. A clutch angle is valid when
the CoG condition holds (margin >= 0 in leg/air; conditions 1-4 in wheel), every posture joint is
within its limits and no other body part is below the ground (wheel: within the clearance).

Not modelled: the support is static (no ZMP); in wheel mode the real robot's attitude is held by
thrust, so the segment condition is where gravity alone exerts no pitch torque about the wheel line.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from aerohumanoid.control import gait
from aerohumanoid.control.model import RobotModel, rot_y

Mode = Literal["leg", "wheel", "air"]
MODES: tuple[Mode, ...] = ("leg", "wheel", "air")
WHEEL_TOLERANCE = 0.005
"""m, half-width of the band around the wheel-contact segment that counts as 'on the segment'
(the order of the robot's position accuracy, a few mm, paper IV-A)."""
DEFAULT_TOE_UP = gait.TOE_UP
"""rad, toe-up pitch of the feet in wheel mode: the ``transform`` behaviour's (control/gait.py)."""
WHEEL_SOLE_CLEARANCE = 0.001
"""m, the soles at least this far above the wheels' contact: only the wheels touch (the
``transform`` behaviour's wheel-mode check, and condition 2 of the wheel family here)."""
LEG_JOINTS = ("hip", "thigh", "shin", "foot")
"""The leg joints (each side) whose limit distance is the wheel margin's ``"joints"`` term."""
DEFAULT_POINTS = 361
"""Clutch-angle grid points over the clutch joint's range (0.5 deg apart for ±90 deg)."""
_BISECT_TOL = 1e-9
"""rad, width to which the valid interval's ends are bisected."""
_LIMIT_TOL = 1e-9
"""rad (m) slack on joint limits and ground clearance, for round-off."""


# ------------------------------------------------------------------------------- posture families


def level_base(theta_fu: float = 0.0) -> np.ndarray:
    """(4, 4) pose of the base (flight unit) in the level frame: pitched ``theta_fu`` rad, at the origin."""
    T = np.eye(4)
    T[:3, :3] = rot_y(theta_fu)
    return T


def _leg_shape(model: RobotModel, base_posture: str) -> tuple[dict[str, float], float, float]:
    """(posture, knee, thigh pitch in the level frame) of one of the model's flat-footed postures."""
    q = model.postures[base_posture]
    knee = q["l_shin"]
    # the model's postures have a level flight unit: thigh pitch = clutch + hip pitch
    thigh = q["torso"] + q["l_thigh"]
    return q, knee, thigh


def flat_posture(model: RobotModel, theta_clutch: float, theta_fu: float = 0.0,
                 base_posture: str = "leg") -> dict[str, float]:
    """rad, humanoid joint targets with the clutch at ``theta_clutch`` and the flight unit at ``theta_fu``.

    The legs keep the pitch they have in ``model.postures[base_posture]`` in the level frame; the feet
    are level. Includes ``"torso"`` (= the clutch angle) and ``"head"`` (kept level within its limits).
    """
    q0, knee, thigh = _leg_shape(model, base_posture)
    torso = theta_fu + theta_clutch
    hip = thigh - torso
    ankle = -(thigh + knee)
    q = dict(q0)
    for side in ("l", "r"):
        q.update({f"{side}_thigh": hip, f"{side}_shin": knee, f"{side}_foot": ankle})
    q["torso"] = theta_clutch
    lo, hi = model.links[model.index["head"]].limits
    q["head"] = min(max(-torso, lo), hi)
    return q


def mode_posture(model: RobotModel, mode: Mode, theta_clutch: float, theta_fu: float = 0.0,
                 toe_up: float = DEFAULT_TOE_UP) -> dict[str, float]:
    """rad, the posture family of ``mode`` at ``theta_clutch`` (``toe_up`` is used in wheel mode only).

    Wheel: :func:`aerohumanoid.control.gait.wheel_posture`; raises ValueError where it has no
    solution within the joint limits.
    """
    if mode == "wheel":
        return gait.wheel_posture(model, theta_clutch, toe_up, theta_fu)
    if mode in ("leg", "air"):
        return flat_posture(model, theta_clutch, theta_fu, mode)
    raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")


def torso_pitch(model: RobotModel, q: dict[str, float], theta_fu: float = 0.0) -> float:
    """rad, the torso link's pitch in the level frame, by forward kinematics."""
    R = model.link_transforms(q, level_base(theta_fu))[model.index["torso"]][:3, :3]
    return float(math.atan2(R[0, 2], R[2, 2]))


# ---------------------------------------------------------------------------------- support geometry


def convex_hull(points: np.ndarray) -> np.ndarray:
    """(k, 2) vertices of the convex hull of ``points`` (n, 2), counter-clockwise (Andrew's chain)."""
    pts = sorted({(round(float(x), 12), round(float(y), 12)) for x, y in np.asarray(points)[:, :2]})
    if len(pts) < 3:
        return np.array(pts, float)

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    upper: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], float)


def signed_distance(point: np.ndarray, polygon: np.ndarray) -> float:
    """m, distance of ``point`` (2,) to the boundary of the convex ``polygon`` (k, 2) (CCW), positive inside."""
    P = np.asarray(polygon, float)
    x = np.asarray(point, float)[:2]
    if len(P) < 3:
        raise ValueError("a polygon needs at least 3 vertices")
    a, b = P, np.roll(P, -1, axis=0)
    e = b - a
    length = np.linalg.norm(e, axis=1)
    # inward normals of a CCW polygon point left of each edge
    n = np.column_stack([-e[:, 1], e[:, 0]]) / length[:, None]
    inside = np.einsum("ij,ij->i", x - a, n)
    if np.all(inside >= 0.0):
        return float(inside.min())
    t = np.clip(np.einsum("ij,ij->i", x - a, e) / length**2, 0.0, 1.0)
    return -float(np.min(np.linalg.norm(a + t[:, None] * e - x, axis=1)))


def contact_segment(model: RobotModel, q: dict[str, float], base: np.ndarray | None = None) -> np.ndarray:
    """(2, 3) m, the ends of the wheel-contact segment: the two wheel contacts farthest apart."""
    c = model.wheel_contacts(q, base)
    d = np.linalg.norm(c[:, None, :2] - c[None, :, :2], axis=2)
    i, j = np.unravel_index(int(np.argmax(d)), d.shape)
    return c[[i, j]]


def segment_band(ends: np.ndarray, tolerance: float) -> np.ndarray:
    """(4, 2) m, the rectangle (CCW) of half-width ``tolerance`` around the segment ``ends`` (2, >=2)."""
    a, b = np.asarray(ends, float)[0, :2], np.asarray(ends, float)[1, :2]
    u = b - a
    if np.linalg.norm(u) <= 0.0:
        raise ValueError("the wheel contacts coincide: no segment")
    n = np.array([-u[1], u[0]]) / np.linalg.norm(u) * tolerance
    return np.array([a - n, b - n, b + n, a + n])


def _lowest_point(shape_kind: str, size: tuple[float, ...], T: np.ndarray) -> float:
    """m, lowest z of one shape whose pose in the level frame is ``T`` (4, 4)."""
    R, c = T[:3, :3], T[:3, 3]
    if shape_kind == "box":
        half = np.asarray(size) / 2
        return float(c[2] - np.abs(R[2, :]) @ half)
    if shape_kind == "cylinder":  # axis along the link's y
        r, length = size
        a = R[2, 1]
        return float(c[2] - abs(a) * length / 2 - r * math.sqrt(max(0.0, 1.0 - a * a)))
    return float(c[2] - size[0])


def lowest_points(model: RobotModel, q: dict[str, float], base: np.ndarray | None = None,
                  transforms: list[np.ndarray] | None = None) -> dict[str, float]:
    """m, each colliding link's lowest point (z, in the frame of ``base``); ``transforms`` (the
    model's ``link_transforms(q, base)``) saves recomputing them."""
    out: dict[str, float] = {}
    Ts = model.link_transforms(q, base) if transforms is None else transforms
    for lk, T in zip(model.links, Ts, strict=True):
        for s in lk.shapes:
            if not s.collide:
                continue
            Ts = T.copy()
            Ts[:3, 3] = T[:3, :3] @ np.asarray(s.offset) + T[:3, 3]
            z = _lowest_point(s.kind, s.size, Ts)
            out[lk.name] = min(out.get(lk.name, math.inf), z)
    return out


def _support_links(model: RobotModel, mode: Mode) -> set[str]:
    wheels = {lk.name for lk in model.links if lk.group == "wheel"}
    return wheels if mode == "wheel" else wheels | {"l_foot", "r_foot"}


def _out_of_limits(model: RobotModel, q: dict[str, float]) -> list[str]:
    bad = []
    for name, angle in q.items():
        lo, hi = model.links[model.index[name]].limits
        if not lo - _LIMIT_TOL <= angle <= hi + _LIMIT_TOL:
            bad.append(name)
    return bad


# ------------------------------------------------------------------------------------- evaluation


@dataclass(frozen=True)
class Stance:
    """One posture of a mode's family, placed on the ground, and whether it is valid (eq. 13)."""

    mode: Mode
    theta_clutch: float
    """rad, torso joint (= torso pitch − flight-unit pitch)."""
    theta_fu: float
    """rad, flight-unit pitch in the level frame."""
    torso_pitch: float
    """rad, torso pitch in the level frame (by FK)."""
    posture: dict[str, float]
    """rad, the joint targets ({} where the wheel IK has no solution)."""
    cog: np.ndarray
    """(3,) m, whole-robot CoG (flight unit included), level frame."""
    ground: float
    """m, z of the ground in the level frame (the lowest support point)."""
    support: np.ndarray
    """(k, 2) m, the support region's vertices (CCW), level frame; for wheel mode the tolerance band."""
    contacts: np.ndarray
    """(n, 3) m, the support points: 8 sole corners (leg, air) or the 2 ends of the wheel segment."""
    margin: float
    """m, the choice margin: leg/air the CoG's signed distance to the support's boundary (+ inside);
    wheel the smallest of :attr:`terms`."""
    clearance: float
    """m, how far the lowest non-support body part is above the ground (negative: it is below)."""
    out_of_limits: tuple[str, ...]
    """joints of the posture beyond their limits."""

    lowest_other: str = ""
    """the non-support link whose lowest point sets ``clearance``."""
    cog_margin: float | None = None
    """m, the CoG projection's signed distance to the support region (the wheel band), + inside;
    None: as ``margin``."""
    min_clearance: float = 0.0
    """m, the clearance required of the non-support parts (wheel: :data:`WHEEL_SOLE_CLEARANCE`)."""
    terms: dict[str, float] = field(default_factory=dict)
    """m, the margin's terms (wheel: ``segment``, ``clearance``, ``joints``; leg/air: ``cog``)."""
    unreachable: str = ""
    """why the wheel posture or the path to it does not exist ('' if it does): 'reach: …' (the IK
    finds no axle position under the CoG within the legs' reach) or 'path joint NAME' / 'path reach'
    (the leg → wheel path)."""

    @property
    def feasible(self) -> bool:
        """The posture exists within the joint limits and clear of the ground (CoG aside)."""
        return (not self.unreachable.startswith("reach") and not self.out_of_limits
                and self.clearance >= self.min_clearance - _LIMIT_TOL)

    @property
    def valid(self) -> bool:
        return self.stance_valid and not self.unreachable and self.margin >= 0.0

    @property
    def stance_valid(self) -> bool:
        """Valid but for the leg → wheel path (wheel conditions 1-3; leg/air: as :attr:`valid`)."""
        cog = self.margin if self.cog_margin is None else self.cog_margin
        return self.feasible and cog >= 0.0 and self.terms.get("segment", 0.0) >= 0.0

    def failure(self) -> str:
        """Why the stance is not valid ('' if it is): 'reach', 'joint NAME', 'ground NAME', 'path …' or 'cog'."""
        if self.unreachable.startswith("reach"):
            return "reach"
        if self.out_of_limits:
            return "joint " + ", ".join(self.out_of_limits)
        if self.clearance < self.min_clearance - _LIMIT_TOL:
            return f"ground {self.lowest_other}"
        if self.unreachable:
            return self.unreachable
        return "" if self.valid else "cog"

    def key(self) -> tuple[float, ...]:
        """The choice's ranking: the margin's terms from the smallest up (leximin), to 1 nm."""
        values = sorted(self.terms.values()) if self.terms else [self.margin]
        return tuple(round(v, 9) if math.isfinite(v) else v for v in values)


def _cog(model: RobotModel, Ts: list[np.ndarray]) -> np.ndarray:
    """(3,) m, :meth:`RobotModel.cog` from already computed link transforms."""
    m = np.array([lk.mass for lk in model.links])
    p = np.array([T[:3, :3] @ lk.com + T[:3, 3] for lk, T in zip(model.links, Ts, strict=True)])
    return m @ p / m.sum()


def leg_length(model: RobotModel) -> float:
    """m, thigh + shin: the lever that turns the legs' joint-limit distance (rad) into metres."""
    return float(-model.links[model.index["l_shin"]].origin[2] - model.links[model.index["l_foot"]].origin[2])


def joint_room(model: RobotModel, q: dict[str, float]) -> float:
    """rad, the smallest distance of a leg joint (:data:`LEG_JOINTS`, both legs) to its limits in ``q``
    (negative: beyond)."""
    room = math.inf
    for side in gait.SIDES:
        for j in LEG_JOINTS:
            name = f"{side}_{j}"
            lo, hi = model.links[model.index[name]].limits
            v = q.get(name, 0.0)
            room = min(room, v - lo, hi - v)
    return room


def path_room(model: RobotModel, theta_leg: float, theta_wheel: float, toe_up: float = DEFAULT_TOE_UP,
              start: dict[str, gait.FootPose] | None = None,
              end: dict[str, gait.FootPose] | None = None) -> tuple[float, str]:
    """(rad, joint) the smallest leg-joint limit distance along the ``transform`` behaviour's leg → wheel
    path (:func:`~aerohumanoid.control.gait.leg_to_wheel`, its samples) and the joint that sets it;
    (-inf, 'reach') where a sample is out of the legs' reach. ``start``, ``end``: ``gait.leg_feet``
    and ``gait.wheel_feet`` if already known."""
    try:
        path = gait.leg_to_wheel(model, theta_leg, theta_wheel, toe_up, check_limits=False, start=start, end=end)
    except ValueError:
        return -math.inf, "reach"
    idx = {n: i for i, n in enumerate(path.names)}
    room, worst = math.inf, ""
    for side in gait.SIDES:
        for j in LEG_JOINTS:
            name = f"{side}_{j}"
            lo, hi = model.links[model.index[name]].limits
            v = path.values[:, idx[name]]
            r = float(min((v - lo).min(), (hi - v).min()))
            if r < room:
                room, worst = r, name
    return room, worst


def _unreachable_wheel(model: RobotModel, theta_clutch: float, theta_fu: float, why: str) -> Stance:
    nan3 = np.full(3, math.nan)
    return Stance("wheel", float(theta_clutch), float(theta_fu), float(theta_fu + theta_clutch), {}, nan3,
                  math.nan, np.zeros((0, 2)), np.zeros((0, 3)), -math.inf, -math.inf, (), "",
                  -math.inf, WHEEL_SOLE_CLEARANCE, {}, why)


def _evaluate_wheel(model: RobotModel, theta_clutch: float, theta_fu: float, toe_up: float, tolerance: float,
                    path_from: float | None, start: dict[str, gait.FootPose] | None = None) -> Stance:
    """The wheel family (see the module's docstring) at ``theta_clutch``; ``start``: ``gait.leg_feet(model)``."""
    try:
        feet = gait.wheel_feet(model, theta_clutch, toe_up, theta_fu, start)
    except ValueError as e:
        return _unreachable_wheel(model, theta_clutch, theta_fu, f"reach: {e}")
    q = gait.posture(model, theta_clutch, feet, check_limits=False)
    base = level_base(theta_fu)
    Ts = model.link_transforms(q, base)
    cog = _cog(model, Ts)
    ends = contact_segment(model, q, base)
    ground = float(model.wheel_contacts(q, base)[:, 2].min())
    band = segment_band(ends, tolerance)
    lows = lowest_points(model, q, base, Ts)
    wheels = _support_links(model, "wheel")
    others = {name: z for name, z in lows.items() if name not in wheels}
    lowest = min(others, key=others.__getitem__) if others else ""
    clearance = others[lowest] - ground if others else math.inf
    u = (ends[1] - ends[0])[:2]
    along = float((cog[:2] - ends[0, :2]) @ u / (u @ u))
    joints = joint_room(model, q)
    why = ""
    stance_ok = joints >= 0.0 and clearance >= WHEEL_SOLE_CLEARANCE - _LIMIT_TOL and 0.0 <= along <= 1.0
    if path_from is not None and theta_fu == 0.0 and stance_ok:
        room, name = path_room(model, path_from, theta_clutch, toe_up, start, feet)
        if room < -_LIMIT_TOL:
            why = "path reach" if name == "reach" else f"path joint {name}"
        joints = min(joints, room)
    terms = {
        "segment": min(along, 1.0 - along) * float(np.linalg.norm(u)),
        "clearance": float(clearance) - WHEEL_SOLE_CLEARANCE,
        "joints": leg_length(model) * joints,
    }
    R = Ts[model.index["torso"]][:3, :3]
    return Stance("wheel", float(theta_clutch), float(theta_fu), float(math.atan2(R[0, 2], R[2, 2])), q, cog, ground,
                  band, ends, min(terms.values()), float(clearance), tuple(_out_of_limits(model, q)), lowest,
                  signed_distance(cog[:2], band), WHEEL_SOLE_CLEARANCE, terms, why)


def evaluate(model: RobotModel, mode: Mode, theta_clutch: float, theta_fu: float = 0.0,
             toe_up: float = DEFAULT_TOE_UP, tolerance: float = WHEEL_TOLERANCE,
             path_from: float | None = None, start: dict[str, gait.FootPose] | None = None) -> Stance:
    """The ``mode`` posture at ``theta_clutch`` (rad) with the flight unit at ``theta_fu`` (rad), on the ground.

    Wheel mode: ``path_from`` rad, the leg mode's clutch angle from which the behaviour's leg → wheel
    path must exist (condition 4, checked where the stance itself is valid; None: the stance alone);
    ``toe_up`` rad, the feet's toe-up pitch; ``start``, ``gait.leg_feet(model)`` if already known.
    """
    if mode == "wheel":
        return _evaluate_wheel(model, theta_clutch, theta_fu, toe_up, tolerance, path_from, start)
    q = mode_posture(model, mode, theta_clutch, theta_fu, toe_up)
    base = level_base(theta_fu)
    Ts = model.link_transforms(q, base)
    cog = _cog(model, Ts)
    contacts = model.sole_corners(q, base)
    ground = float(contacts[:, 2].min())
    support = convex_hull(contacts[:, :2])
    lows = lowest_points(model, q, base, Ts)
    support_links = _support_links(model, mode)
    others = {name: z for name, z in lows.items() if name not in support_links}
    lowest = min(others, key=others.__getitem__) if others else ""
    clearance = others[lowest] - ground if others else math.inf
    R = Ts[model.index["torso"]][:3, :3]
    margin = signed_distance(cog[:2], support)
    return Stance(mode, float(theta_clutch), float(theta_fu), float(math.atan2(R[0, 2], R[2, 2])), q, cog, ground,
                  support, contacts, margin, float(clearance), tuple(_out_of_limits(model, q)), lowest,
                  terms={"cog": margin})


def sole_clearance(model: RobotModel, toe_up: float = DEFAULT_TOE_UP, theta_fu: float = 0.0) -> float:
    """m, height of the soles' lowest point above the wheels' contact line with the feet toe-up by
    ``toe_up`` rad in the level frame (as in every wheel posture; it depends on nothing else)."""
    q = flat_posture(model, 0.0, theta_fu, "leg")
    for side in gait.SIDES:
        q[f"{side}_foot"] -= toe_up
    base = level_base(theta_fu)
    return float(model.sole_corners(q, base)[:, 2].min() - model.wheel_contacts(q, base)[:, 2].min())


# ------------------------------------------------------------------------------- valid set, choice


@dataclass(frozen=True)
class ClutchChoice:
    """The valid clutch angles of one mode and the one chosen (largest margin); rad and m.

    ``min``/``max`` bound the valid interval that contains ``chosen`` (``None`` when nothing is
    valid; ``chosen`` is then the least bad angle and ``margin`` negative).
    """

    mode: Mode
    min: float | None
    max: float | None
    chosen: float
    margin: float
    """m, the margin at ``chosen`` (leg/air: the CoG's distance into the soles' hull; wheel: the
    smallest of ``terms``)."""
    intervals: tuple[tuple[float, float], ...]
    """rad, every valid interval over the clutch joint's range."""
    torso_pitch: float
    """rad, torso pitch in the level frame at ``chosen``."""
    posture: dict[str, float]
    """rad, humanoid joint targets at ``chosen``, incl. ``"torso"`` (= the clutch angle)."""
    cog: tuple[float, float, float]
    """m, whole-robot CoG at ``chosen``, level frame."""
    theta_fu: float
    toe_up: float | None
    """rad, feet toe-up pitch (wheel mode), else None."""
    tolerance: float | None
    """m, half-width of the wheel segment's band (wheel mode), else None."""
    sweep: tuple[tuple[float, float], ...]
    """(theta_clutch rad, margin m) on the grid; margin NaN where the posture is infeasible (joint
    limits, reach, a body part below the ground)."""
    bounds: tuple[str, str] = ("", "")
    """what ends the valid interval just below ``min`` and above ``max``: 'cog' (the CoG leaves the
    support), 'joint NAME' (a joint limit), 'ground NAME' (that link would go below the ground, or
    within the wheel clearance), 'reach' (the legs do not reach the CoG), 'path joint NAME' (the
    leg → wheel path) or 'range' (the clutch joint's own limit)."""
    terms: dict[str, float] = field(default_factory=dict)
    """m, the margin's terms at ``chosen`` (see the module docstring)."""
    path_from: float | None = None
    """rad, wheel mode: the leg clutch angle the leg → wheel path starts from (None: not checked)."""
    stance_intervals: tuple[tuple[float, float], ...] = ()
    """rad, wheel mode with ``path_from``: the valid intervals of the stance alone (conditions 1-3)."""

    @property
    def feasible(self) -> bool:
        return bool(self.intervals)

    def as_dict(self) -> dict[str, Any]:
        """Plain data, SI units."""
        return {
            "min": self.min, "max": self.max, "chosen": self.chosen, "margin": self.margin,
            "feasible": self.feasible, "intervals": [list(iv) for iv in self.intervals],
            "torso_pitch": self.torso_pitch, "theta_fu": self.theta_fu, "toe_up": self.toe_up,
            "tolerance": self.tolerance, "cog": list(self.cog), "posture": dict(self.posture),
            "bounds": list(self.bounds), "terms": dict(self.terms), "path_from": self.path_from,
            "stance_intervals": [list(iv) for iv in self.stance_intervals],
        }


def _bisect(valid: Callable[[float], bool], good: float, bad: float) -> float:
    """rad, the last valid angle between ``good`` (valid) and ``bad`` (not), to :data:`_BISECT_TOL`."""
    while abs(bad - good) > _BISECT_TOL:
        mid = 0.5 * (good + bad)
        if valid(mid):
            good = mid
        else:
            bad = mid
    return good


def _intervals(grid: np.ndarray, ok: np.ndarray, is_valid: Callable[[float], bool]) -> list[tuple[float, float]]:
    """rad, the runs of ``ok`` on ``grid``, their ends bisected with ``is_valid``."""
    out: list[tuple[float, float]] = []
    points = len(grid)
    i = 0
    while i < points:
        if not ok[i]:
            i += 1
            continue
        j = i
        while j + 1 < points and ok[j + 1]:
            j += 1
        a = float(grid[i]) if i == 0 else _bisect(is_valid, float(grid[i]), float(grid[i - 1]))
        b = float(grid[j]) if j == points - 1 else _bisect(is_valid, float(grid[j]), float(grid[j + 1]))
        out.append((a, b))
        i = j + 1
    return out


def choose_clutch(model: RobotModel, mode: Mode, theta_fu: float = 0.0, toe_up: float = DEFAULT_TOE_UP,
                  tolerance: float = WHEEL_TOLERANCE, points: int = DEFAULT_POINTS,
                  path_from: float | None = None) -> ClutchChoice:
    """Sweep the clutch over its joint range on ``points`` grid points, bisect the valid set's ends and
    pick the angle of largest margin (grid maximum refined by Brent's method within its interval;
    equal margins are told apart by the next-smallest term, see :meth:`Stance.key`).

    Wheel mode: ``path_from`` rad, the leg clutch angle the behaviour's leg → wheel path starts from
    (condition 4); None takes the leg mode's choice. The path is checked with a level flight unit only.
    A valid interval narrower than the grid step is found only if it holds the largest margin (the
    refinement lands in it); raise ``points`` for more.
    """
    if points < 3:
        raise ValueError("points must be at least 3")
    if mode == "wheel" and path_from is None and theta_fu == 0.0:
        path_from = choose_clutch(model, "leg", theta_fu, toe_up, tolerance, points).chosen
    if mode != "wheel" or theta_fu != 0.0:
        path_from = None
    lo, hi = model.links[model.index["torso"]].limits
    grid = np.linspace(lo, hi, points)
    start = gait.leg_feet(model) if mode == "wheel" else None

    def ev(t: float, path: float | None = path_from) -> Stance:
        return evaluate(model, mode, t, theta_fu, toe_up, tolerance, path, start)

    stances = [ev(float(t)) for t in grid]
    ok = np.array([s.valid for s in stances])
    feasible = np.array([s.feasible for s in stances])

    def is_valid(t: float) -> bool:
        return ev(t).valid

    intervals = _intervals(grid, ok, is_valid)
    stance_intervals: list[tuple[float, float]] = []
    if path_from is not None:
        def stance_valid(t: float) -> bool:
            return ev(t, None).valid

        stance_intervals = _intervals(grid, np.array([s.stance_valid for s in stances]), stance_valid)

    pool = ok if ok.any() else feasible if feasible.any() else np.ones(points, bool)
    worst = (-math.inf,)
    keys = [s.key() if p else worst for s, p in zip(stances, pool, strict=True)]
    k = max(range(points), key=lambda i: keys[i])
    end = k  # on a plateau of equal keys take its middle
    while end + 1 < points and keys[end + 1] == keys[k]:
        end += 1
    plateau = end > k
    k = (k + end) // 2
    best = stances[k]
    span = next(((a, b) for a, b in intervals if a <= grid[k] <= b), None)
    a = float(grid[max(k - 1, 0)])
    b = float(grid[min(k + 1, points - 1)])
    if span is not None:
        a, b = max(a, span[0]), min(b, span[1])
    if b > a and not plateau:
        # the term that decides: the first in which the neighbours differ from the best
        ref = keys[k]
        near = [keys[i] for i in (k - 1, k + 1) if 0 <= i < points and keys[i] != worst]
        d = next((i for i in range(len(ref)) if any(len(n) > i and n[i] != ref[i] for n in near)), 0)

        def neg(t: float) -> float:
            s = ev(t)
            if not (s.valid or span is None):
                return math.inf
            kt = s.key()
            return -kt[d] if kt[:d] == ref[:d] else math.inf

        from scipy.optimize import minimize_scalar  # imported here: scipy.optimize costs 0.5 s to import

        res = minimize_scalar(neg, bounds=(a, b), method="bounded", options={"xatol": 1e-9})
        cand = ev(float(res.x))
        if cand.key() > best.key() and (cand.valid or span is None):
            best = cand
    if span is None and best.valid:
        # a valid interval narrower than the grid step, found by the refinement
        span = (_bisect(is_valid, best.theta_clutch, a), _bisect(is_valid, best.theta_clutch, b))
        intervals = sorted([*intervals, span])
    bounds = ("", "")
    if span is not None:
        step = 10 * _BISECT_TOL
        bounds = (
            "range" if span[0] <= lo + step else ev(span[0] - step).failure() or "cog",
            "range" if span[1] >= hi - step else ev(span[1] + step).failure() or "cog",
        )
    sweep = tuple((float(s.theta_clutch), float(s.margin) if s.feasible and math.isfinite(s.margin) else math.nan)
                  for s in stances)
    return ClutchChoice(
        mode=mode, min=span[0] if span else None, max=span[1] if span else None, chosen=best.theta_clutch,
        margin=best.margin, intervals=tuple(intervals), torso_pitch=best.torso_pitch,
        posture=dict(best.posture), cog=(float(best.cog[0]), float(best.cog[1]), float(best.cog[2])),
        theta_fu=float(theta_fu), toe_up=float(toe_up) if mode == "wheel" else None,
        tolerance=float(tolerance) if mode == "wheel" else None, sweep=sweep, bounds=bounds,
        terms=dict(best.terms), path_from=path_from, stance_intervals=tuple(stance_intervals),
    )


def clutch_design(model: RobotModel, theta_fu: float = 0.0, wheel_toe_up: float = DEFAULT_TOE_UP,
                  tolerance: float = WHEEL_TOLERANCE, points: int = DEFAULT_POINTS) -> dict[Mode, ClutchChoice]:
    """Eq. 13 for every mode: ``{"leg", "wheel", "air"} -> ClutchChoice``.

    ``theta_fu`` rad, the flight unit's pitch (the orientation design's optimum; 0 = level, the
    paper's); ``wheel_toe_up`` rad, the feet's toe-up pitch in wheel mode; ``tolerance`` m, the wheel
    segment's band. The wheel posture must be reachable from the leg choice by the behaviour's path.
    Raises ValueError when the toe-up pitch does not lift the soles :data:`WHEEL_SOLE_CLEARANCE` above
    the wheels' contact line.
    """
    if wheel_toe_up <= 0.0 or sole_clearance(model, wheel_toe_up, theta_fu) < WHEEL_SOLE_CLEARANCE:
        raise ValueError(f"a toe-up pitch of {wheel_toe_up} rad does not lift the soles the required "
                         f"{1e3 * WHEEL_SOLE_CLEARANCE:.1f} mm above the wheels' contact line")
    if tolerance <= 0.0:
        raise ValueError(f"tolerance must be positive, got {tolerance}")
    out: dict[Mode, ClutchChoice] = {}
    out["leg"] = choose_clutch(model, "leg", theta_fu, wheel_toe_up, tolerance, points)
    out["wheel"] = choose_clutch(model, "wheel", theta_fu, wheel_toe_up, tolerance, points,
                                 path_from=out["leg"].chosen)
    if model.postures["air"] == model.postures["leg"]:
        out["air"] = replace(out["leg"], mode="air")  # the same family: no need to sweep it again
    else:
        out["air"] = choose_clutch(model, "air", theta_fu, wheel_toe_up, tolerance, points)
    return {mode: out[mode] for mode in MODES}


_CHOICES: dict[Hashable, dict[Mode, ClutchChoice]] = {}
_CHOICES_MAX = 8


def _model_key(model: RobotModel) -> Hashable:
    """What :func:`clutch_design` depends on: parameters, geometry, links and named postures."""
    postures = tuple((name, tuple(sorted(q.items()))) for name, q in sorted(model.postures.items()))
    return model.params, model.geometry, tuple(model.links), postures


_LAST: list[Any] = [None, None]
"""[model, its choices] of the last call: the fast path for the same model object (a model is not
changed after it is built)."""


def cached_clutch_choice(model: RobotModel, mode: Mode) -> ClutchChoice:
    """:func:`clutch_design`'s choice for ``mode`` with its defaults, computed when first asked for and
    kept for the process (per model content): what the ``transform`` behaviour uses. Leg and air share
    one sweep (~0.3 s the first time); wheel adds its own (~1 s) only for a mission that goes on wheels."""
    if _LAST[0] is model:
        choices = _LAST[1]
    else:
        key = _model_key(model)
        choices = _CHOICES.get(key)
        if choices is None:
            if len(_CHOICES) >= _CHOICES_MAX:
                _CHOICES.pop(next(iter(_CHOICES)))
            choices = _CHOICES[key] = {}
        _LAST[:] = [model, choices]
    if mode not in choices:
        if mode == "wheel":
            leg = cached_clutch_choice(model, "leg")
            choices["wheel"] = choose_clutch(model, "wheel", path_from=leg.chosen)
        elif mode == "air" and model.postures["air"] == model.postures["leg"]:
            choices["air"] = replace(cached_clutch_choice(model, "leg"), mode="air")
        else:
            choices[mode] = choose_clutch(model, mode)
    return choices[mode]


def cached_clutch_design(model: RobotModel) -> dict[Mode, ClutchChoice]:
    """Every mode's :func:`cached_clutch_choice`."""
    return {mode: cached_clutch_choice(model, mode) for mode in MODES}


__all__ = [
    "DEFAULT_POINTS", "DEFAULT_TOE_UP", "LEG_JOINTS", "MODES", "WHEEL_SOLE_CLEARANCE", "WHEEL_TOLERANCE",
    "ClutchChoice", "Mode", "Stance", "cached_clutch_choice", "cached_clutch_design", "choose_clutch",
    "clutch_design", "contact_segment",
    "convex_hull", "evaluate", "flat_posture", "joint_room", "leg_length", "level_base", "lowest_points",
    "mode_posture", "path_room", "segment_band", "signed_distance", "sole_clearance", "torso_pitch",
]
