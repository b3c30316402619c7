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
  and landing); it is computed from the model's air posture.
- **wheel**: as leg, but the feet are pitched toe-up by ``toe_up`` about the heel-wheel axles so only
  the wheels touch the ground. In joint space that is the ankle ``toe_up`` further; the body above
  follows. The sole's lowest point (its heel edge) then sits ``r (1 - cos toe_up)`` above the wheels'
  contact line (r the wheel radius = heel height), which is checked.

The whole robot's CoG counts the flight unit: it rides on the clutch. Support ``S``: leg/air, the
convex hull of the 8 sole corners; wheel, the segment between the outermost wheel contacts, which has
no area, so the CoG's projection must lie within ``tolerance`` of its line (a band, default
:data:`WHEEL_TOLERANCE`) and between its ends. The margin is the signed distance of the CoG's
projection to the boundary of that region (positive inside). A clutch angle is valid when the margin
is >= 0, every posture joint is within its limits, and no other body part is below the ground.

Not modelled: the support is static (no ZMP); in wheel mode the real robot's attitude is held by
thrust, so the segment condition is where gravity alone exerts no pitch torque about the wheel line.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
from scipy.optimize import minimize_scalar

from aerohumanoid.control.model import RobotModel, rot_y

Mode = Literal["leg", "wheel", "air"]
MODES: tuple[Mode, ...] = ("leg", "wheel", "air")
WHEEL_TOLERANCE = 0.005
"""m, half-width of the band around the wheel-contact segment that counts as 'on the segment'
(the order of the robot's position accuracy, a few mm, paper IV-A)."""
DEFAULT_TOE_UP = math.radians(20.0)
"""rad, toe-up pitch of the feet in wheel mode."""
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


def flat_posture(model: RobotModel, theta_clutch: float, theta_fu: float = 0.0, base_posture: str = "leg",
                 toe_up: float = 0.0) -> dict[str, float]:
    """rad, humanoid joint targets with the clutch at ``theta_clutch`` and the flight unit at ``theta_fu``.

    The legs keep the pitch they have in ``model.postures[base_posture]`` in the level frame; the feet
    are level, or pitched toe-up by ``toe_up`` (wheel mode). Includes ``"torso"`` (= the clutch
    angle) and ``"head"`` (kept level within its limits).
    """
    q0, knee, thigh = _leg_shape(model, base_posture)
    torso = theta_fu + theta_clutch
    hip = thigh - torso
    ankle = -(thigh + knee) - toe_up
    q = dict(q0)
    for side in ("l", "r"):
        q.update({f"{side}_thigh": hip, f"{side}_shin": knee, f"{side}_foot": ankle})
    q["torso"] = theta_clutch
    lo, hi = model.links[model.index["head"]].limits
    q["head"] = min(max(-torso, lo), hi)
    return q


def mode_posture(model: RobotModel, mode: Mode, theta_clutch: float, theta_fu: float = 0.0,
                 toe_up: float = DEFAULT_TOE_UP) -> dict[str, float]:
    """rad, the posture family of ``mode`` at ``theta_clutch`` (``toe_up`` is used in wheel mode only)."""
    if mode == "wheel":
        if toe_up <= 0.0:
            raise ValueError(f"wheel mode needs the toes up (toe_up > 0), got {toe_up}")
        return flat_posture(model, theta_clutch, theta_fu, "leg", toe_up)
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
    cog: np.ndarray
    """(3,) m, whole-robot CoG (flight unit included), level frame."""
    ground: float
    """m, z of the ground in the level frame (the lowest support point)."""
    support: np.ndarray
    """(k, 2) m, the support region's vertices (CCW), level frame; for wheel mode the tolerance band."""
    contacts: np.ndarray
    """(n, 3) m, the support points: 8 sole corners (leg, air) or the 2 ends of the wheel segment."""
    margin: float
    """m, signed distance of the CoG's ground projection to the support region's boundary (+ inside)."""
    clearance: float
    """m, how far the lowest non-support body part is above the ground (negative: it is below)."""
    out_of_limits: tuple[str, ...]
    """joints of the posture beyond their limits."""

    lowest_other: str = ""
    """the non-support link whose lowest point sets ``clearance``."""

    @property
    def valid(self) -> bool:
        return self.margin >= 0.0 and self.clearance >= -_LIMIT_TOL and not self.out_of_limits

    def failure(self) -> str:
        """Why the stance is not valid ('' if it is): 'cog', 'joint NAME' or 'ground NAME'."""
        if self.out_of_limits:
            return "joint " + ", ".join(self.out_of_limits)
        if self.clearance < -_LIMIT_TOL:
            return f"ground {self.lowest_other}"
        return "cog" if self.margin < 0.0 else ""


def _cog(model: RobotModel, Ts: list[np.ndarray]) -> np.ndarray:
    """(3,) m, :meth:`RobotModel.cog` from already computed link transforms."""
    m = np.array([lk.mass for lk in model.links])
    p = np.array([T[:3, :3] @ lk.com + T[:3, 3] for lk, T in zip(model.links, Ts, strict=True)])
    return m @ p / m.sum()


def evaluate(model: RobotModel, mode: Mode, theta_clutch: float, theta_fu: float = 0.0,
             toe_up: float = DEFAULT_TOE_UP, tolerance: float = WHEEL_TOLERANCE) -> Stance:
    """The ``mode`` posture at ``theta_clutch`` (rad) with the flight unit at ``theta_fu`` (rad), on the ground."""
    q = mode_posture(model, mode, theta_clutch, theta_fu, toe_up)
    base = level_base(theta_fu)
    Ts = model.link_transforms(q, base)
    cog = _cog(model, Ts)
    if mode == "wheel":
        contacts = contact_segment(model, q, base)
        ground = float(model.wheel_contacts(q, base)[:, 2].min())
        support = segment_band(contacts, tolerance)
    else:
        contacts = model.sole_corners(q, base)
        ground = float(contacts[:, 2].min())
        support = convex_hull(contacts[:, :2])
    lows = lowest_points(model, q, base, Ts)
    support_links = _support_links(model, mode)
    others = {name: z for name, z in lows.items() if name not in support_links}
    lowest = min(others, key=others.__getitem__) if others else ""
    clearance = others[lowest] - ground if others else math.inf
    R = Ts[model.index["torso"]][:3, :3]
    return Stance(mode, float(theta_clutch), float(theta_fu), float(math.atan2(R[0, 2], R[2, 2])), q, cog, ground,
                  support, contacts, signed_distance(cog[:2], support), float(clearance),
                  tuple(_out_of_limits(model, q)), lowest)


def sole_clearance(model: RobotModel, toe_up: float = DEFAULT_TOE_UP, theta_fu: float = 0.0) -> float:
    """m, height of the soles' lowest point above the wheels' contact line in wheel mode."""
    q = mode_posture(model, "wheel", 0.0, theta_fu, toe_up)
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
    """m, CoG margin at ``chosen``."""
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
    limits, a body part below the ground)."""
    bounds: tuple[str, str] = ("", "")
    """what ends the valid interval just below ``min`` and above ``max``: 'cog' (the CoG leaves the
    support), 'joint NAME' (a joint limit), 'ground NAME' (that link would go below the ground) or
    'range' (the clutch joint's own limit)."""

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
            "bounds": list(self.bounds),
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


def choose_clutch(model: RobotModel, mode: Mode, theta_fu: float = 0.0, toe_up: float = DEFAULT_TOE_UP,
                  tolerance: float = WHEEL_TOLERANCE, points: int = DEFAULT_POINTS) -> ClutchChoice:
    """Sweep the clutch over its joint range on ``points`` grid points, bisect the valid set's ends and
    pick the angle of largest margin (grid maximum refined by Brent's method within its interval).

    A valid interval narrower than the grid step is found only if it holds the largest margin (the
    refinement lands in it); raise ``points`` for more.
    """
    if points < 3:
        raise ValueError("points must be at least 3")
    lo, hi = model.links[model.index["torso"]].limits
    grid = np.linspace(lo, hi, points)

    def ev(t: float) -> Stance:
        return evaluate(model, mode, t, theta_fu, toe_up, tolerance)

    stances = [ev(float(t)) for t in grid]
    ok = np.array([s.valid for s in stances])
    feasible = np.array([s.clearance >= -_LIMIT_TOL and not s.out_of_limits for s in stances])
    margins = np.array([s.margin for s in stances])

    def is_valid(t: float) -> bool:
        return ev(t).valid

    intervals: list[tuple[float, float]] = []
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
        intervals.append((a, b))
        i = j + 1

    pool = ok if ok.any() else feasible if feasible.any() else np.ones(points, bool)
    scored = np.where(pool, margins, -np.inf)
    k = int(np.argmax(scored))
    end = k  # on a plateau of equal margins take its middle
    while end + 1 < points and abs(scored[end + 1] - scored[k]) <= 1e-12:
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
        def neg(t: float) -> float:
            s = ev(t)
            return -s.margin if (s.valid or span is None) else math.inf

        res = minimize_scalar(neg, bounds=(a, b), method="bounded", options={"xatol": 1e-9})
        cand = ev(float(res.x))
        if cand.margin > best.margin and (cand.valid or span is None):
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
    sweep = tuple((float(t), float(m) if f else math.nan) for t, m, f in zip(grid, margins, feasible, strict=True))
    return ClutchChoice(
        mode=mode, min=span[0] if span else None, max=span[1] if span else None, chosen=best.theta_clutch,
        margin=best.margin, intervals=tuple(intervals), torso_pitch=best.torso_pitch,
        posture=dict(best.posture), cog=(float(best.cog[0]), float(best.cog[1]), float(best.cog[2])),
        theta_fu=float(theta_fu), toe_up=float(toe_up) if mode == "wheel" else None,
        tolerance=float(tolerance) if mode == "wheel" else None, sweep=sweep, bounds=bounds,
    )


def clutch_design(model: RobotModel, theta_fu: float = 0.0, wheel_toe_up: float = DEFAULT_TOE_UP,
                  tolerance: float = WHEEL_TOLERANCE, points: int = DEFAULT_POINTS) -> dict[Mode, ClutchChoice]:
    """Eq. 13 for every mode: ``{"leg", "wheel", "air"} -> ClutchChoice``.

    ``theta_fu`` rad, the flight unit's pitch (the orientation design's optimum; 0 = level, the
    paper's); ``wheel_toe_up`` rad, the feet's toe-up pitch in wheel mode; ``tolerance`` m, the wheel
    segment's band. Raises ValueError when the toe-up pitch does not lift the soles off the ground.
    """
    if wheel_toe_up <= 0.0 or sole_clearance(model, wheel_toe_up, theta_fu) <= 0.0:
        raise ValueError(f"a toe-up pitch of {wheel_toe_up} rad does not lift the soles above the wheels' "
                         "contact line")
    if tolerance <= 0.0:
        raise ValueError(f"tolerance must be positive, got {tolerance}")
    out: dict[Mode, ClutchChoice] = {}
    for mode in MODES:
        if mode == "air" and model.postures["air"] == model.postures["leg"]:
            out[mode] = replace(out["leg"], mode="air")  # the same family: no need to sweep it again
        else:
            out[mode] = choose_clutch(model, mode, theta_fu, wheel_toe_up, tolerance, points)
    return out


__all__ = [
    "DEFAULT_POINTS", "DEFAULT_TOE_UP", "MODES", "WHEEL_TOLERANCE", "ClutchChoice", "Mode", "Stance",
    "choose_clutch", "clutch_design", "contact_segment", "convex_hull", "evaluate", "flat_posture", "level_base",
    "lowest_points", "mode_posture", "segment_band", "signed_distance", "sole_clearance", "torso_pitch",
]
