"""Optimal orientation of the flight unit (paper II-D, eq. 7-12): the feasible pitch torque.

For a flight-unit pitch ``theta`` the three rotors must hold the gravity-compensating wrench

    w(tau_y) = [-Mg sin(theta), 0, Mg cos(theta), 0, tau_y, 0]     (CoG frame, N and N·m)

under ``thrust_min <= lambda_i <= thrust_max`` and ``alpha_min <= alpha_i <= alpha_max``. The question
is which ``tau_y`` they can add; the paper's optimal pitch maximises ``max tau_y - min tau_y``.

Conventions (paper II-A, DESIGN §5):

- ``theta`` (rad) is the flight unit's pitch about its own +y axis, right-handed: positive turns +x
  toward -z (nose down). Gravity compensation in the CoG frame is then ``Mg (-sin theta, 0, cos theta)``.
- Rotor ``i`` exerts ``(lambda_i_perp, lambda_i_par)`` N: ``perp`` along the CoG frame's +z, ``par``
  along +x for rotors 1, 2 (tilting about y) and along +y for rotor 3 (tilting about x).
- ``alpha_i = atan2(lambda_i_par, lambda_i_perp)`` rad: 0 is thrust along +z; positive tilts rotors
  1, 2 toward +x and rotor 3 toward +y. ``lambda_i_perp < 0`` means ``|alpha_i| > pi/2``: the rotor
  points below the horizontal, which the servos allow up to ``3 pi/4``.
- A rotor at zero thrust (possible only when ``thrust_min == 0``) is feasible at any angle: the set of
  forces a rotor can give is the closed annular sector ``{r (cos a, sin a) : r in [thrust_min,
  thrust_max], a in [alpha_min, alpha_max]}``, i.e. the image of its actuator box.

Method (exact). ``Q`` (eq. 2) is invertible (``|Q| = -4 l^2 (d_f + d_r)``), so
``lambda(tau_y) = Q^-1 w = a + b tau_y``: each rotor's force moves on a line in its plane. The thrust
bounds are a disc (``|p| <= thrust_max``, one interval in ``tau_y``) and the outside of a disc
(``|p| >= thrust_min``, the complement of an open interval) — roots of quadratics. The angle range is a
wedge: convex when ``alpha_max - alpha_min <= pi`` (intersection of half-planes, one interval), reflex
otherwise (the complement of an open convex cone, so two rays), and no constraint at ``>= 2 pi``.
Intersecting these exactly gives the feasible ``tau_y`` as a finite union of closed intervals, each
end labelled with the rotor and limit that bind there.

The paper solved the problem "by examining all possible actuator inputs"; :class:`ExhaustiveSearch`
does that (a grid over every rotor's thrust and angle, keeping the inputs whose wrench matches the
target within a tolerance) as a cross-check, with its accuracy stated.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from scipy.optimize import minimize_scalar

from aerohumanoid.control.allocation import wrench_matrix
from aerohumanoid.control.params import GRAVITY, RobotParams

Limit = Literal["thrust_min", "thrust_max", "alpha_min", "alpha_max"]
TAU_AXIS = 4
"""Index of tau_y in the wrench [f_x, f_y, f_z, tau_x, tau_y, tau_z]."""
_TIE = 1e-9
"""Relative tolerance under which two interval ends are the same point (their bindings merge)."""


# --------------------------------------------------------------------------------------------- model


@dataclass(frozen=True)
class Geometry:
    """Rotor layout in the CoG frame (m): rotors 1, 2 at (d_f, ±l, h), rotor 3 at (-d_r, 0, h)."""

    l: float
    d_f: float
    d_r: float
    h: float

    def wrench_matrix(self) -> np.ndarray:
        """(6, 6) ``Q`` of paper eq. 2."""
        return wrench_matrix(self.l, self.d_f, self.d_r, self.h)


@dataclass(frozen=True)
class ActuatorLimits:
    """Per-rotor limits: thrust in N, vectoring angle in rad (``alpha = atan2(par, perp)``)."""

    thrust_min: float
    thrust_max: float
    alpha_min: float
    alpha_max: float

    def __post_init__(self) -> None:
        if not 0.0 <= self.thrust_min <= self.thrust_max or not math.isfinite(self.thrust_max):
            raise ValueError(f"need 0 <= thrust_min <= thrust_max < inf, got {self.thrust_min}, {self.thrust_max}")
        if not self.alpha_min <= self.alpha_max or not math.isfinite(self.alpha_max - self.alpha_min):
            raise ValueError(f"need alpha_min <= alpha_max, got {self.alpha_min}, {self.alpha_max}")

    def value(self, limit: Limit) -> float:
        """The number behind ``limit`` (N or rad)."""
        return float(getattr(self, limit))


@dataclass(frozen=True)
class DesignProblem:
    """Everything eq. 7-12 depend on: geometry, the robot's total mass (kg), actuator limits, g (m/s²)."""

    geometry: Geometry
    mass: float
    limits: ActuatorLimits
    gravity: float = GRAVITY

    @classmethod
    def from_params(cls, params: RobotParams) -> DesignProblem:
        """The problem for a robot: its flight-unit layout and limits, its whole mass incl. payload."""
        fu = params.flight_unit
        return cls(
            Geometry(fu.l, fu.d_f, fu.d_r, fu.h),
            params.mass,
            ActuatorLimits(fu.thrust_min, fu.thrust_max, fu.alpha_min, fu.alpha_max),
        )

    @property
    def weight(self) -> float:
        """N, Mg."""
        return self.mass * self.gravity

    def wrench(self, theta: float, tau_y: float = 0.0) -> np.ndarray:
        """(6,) II-D's desired wrench to hold at pitch ``theta`` (rad) with pitch torque ``tau_y`` (N·m)."""
        W = self.weight
        return np.array([-W * math.sin(theta), 0.0, W * math.cos(theta), 0.0, tau_y, 0.0])


def rotor_inputs(lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Thrusts (3,) N and angles (3,) rad (II-A, ``atan2(par, perp)``) from ``lam`` (6,) N of eq. 2."""
    p = np.asarray(lam, dtype=float).reshape(3, 2)
    return np.hypot(p[:, 0], p[:, 1]), np.arctan2(p[:, 1], p[:, 0])


def input_feasible(lam: np.ndarray, limits: ActuatorLimits, tol: float = 1e-9) -> bool:
    """Whether the rotor forces ``lam`` (6,) N lie in every rotor's annular sector (``tol`` in N)."""
    p = np.asarray(lam, dtype=float).reshape(3, 2)
    for perp, par in p:
        r = math.hypot(perp, par)
        if r < limits.thrust_min - tol or r > limits.thrust_max + tol:
            return False
        if r <= tol or limits.alpha_max - limits.alpha_min >= 2 * math.pi:
            continue
        a = math.atan2(par, perp)
        # the representative of a (mod 2 pi) at or above alpha_min
        a = limits.alpha_min + (a - limits.alpha_min) % (2 * math.pi)
        over = a - limits.alpha_max  # > 0: beyond alpha_max, or short of alpha_min the other way round
        under = limits.alpha_min + 2 * math.pi - a
        if over > 0 and r * min(over, under) > tol:
            return False
    return True


# ------------------------------------------------------------------------------------ interval sets


@dataclass(frozen=True, order=True)
class Binding:
    """One actuator limit: ``rotor`` 1-3 at ``limit``."""

    rotor: int
    limit: Limit

    def __str__(self) -> str:
        return f"rotor {self.rotor} {self.limit}"


@dataclass(frozen=True)
class Interval:
    """A closed interval of feasible tau_y, N·m, with the limits that bind at each end."""

    lo: float
    hi: float
    lo_binding: tuple[Binding, ...]
    hi_binding: tuple[Binding, ...]

    @property
    def length(self) -> float:
        """N·m."""
        return self.hi - self.lo


_Span = tuple[float, float, frozenset[Binding], frozenset[Binding]]
_NONE: frozenset[Binding] = frozenset()
_REAL: list[_Span] = [(-math.inf, math.inf, _NONE, _NONE)]


def _same(x: float, y: float) -> bool:
    if x == y:
        return True
    if math.isinf(x) or math.isinf(y):
        return False
    return abs(x - y) <= _TIE * max(1.0, abs(x), abs(y))


def _intersect(A: list[_Span], B: list[_Span]) -> list[_Span]:
    """Intersection of two sorted lists of disjoint closed spans; ends that coincide merge labels."""
    out: list[_Span] = []
    i = j = 0
    while i < len(A) and j < len(B):
        alo, ahi, altag, ahtag = A[i]
        blo, bhi, bltag, bhtag = B[j]
        if _same(alo, blo):
            lo, ltag = max(alo, blo), altag | bltag
        elif alo > blo:
            lo, ltag = alo, altag
        else:
            lo, ltag = blo, bltag
        if _same(ahi, bhi):
            hi, htag = min(ahi, bhi), ahtag | bhtag
        elif ahi < bhi:
            hi, htag = ahi, ahtag
        else:
            hi, htag = bhi, bhtag
        if lo <= hi or _same(lo, hi):
            out.append((lo, max(lo, hi), ltag, htag))
        if ahi < bhi:
            i += 1
        else:
            j += 1
    return out


def _ray_complement(lo: float, hi: float, lotag: frozenset[Binding], hitag: frozenset[Binding]) -> list[_Span]:
    """ℝ minus the open interval (lo, hi): the closed rays (-inf, lo] and [hi, inf)."""
    if not lo < hi:
        return list(_REAL)
    out: list[_Span] = []
    if lo > -math.inf:
        out.append((-math.inf, lo, _NONE, lotag))
    if hi < math.inf:
        out.append((hi, math.inf, hitag, _NONE))
    return out


def _quadratic_roots(A: float, B: float, C: float) -> tuple[float, float] | None:
    """Real roots (sorted) of ``A t² + B t + C`` with ``A > 0``, or None."""
    disc = B * B - 4.0 * A * C
    if disc < 0.0:
        return None
    q = -0.5 * (B + math.copysign(math.sqrt(disc), B))
    if q == 0.0:
        return 0.0, 0.0
    t1, t2 = q / A, C / q
    return (t1, t2) if t1 <= t2 else (t2, t1)


class _Line:
    """One rotor's force ``p(t) = a + b t`` (N) as tau_y = t varies, and its constraint sets in t."""

    def __init__(self, rotor: int, a: np.ndarray, b: np.ndarray, limits: ActuatorLimits) -> None:
        self.rotor = rotor
        self.a = a
        self.b = b
        self.bb = float(b @ b)
        self.limits = limits
        self.small = 1e-9 * max(1.0, limits.thrust_max)  # N: "at the origin"

    def tag(self, limit: Limit) -> frozenset[Binding]:
        return frozenset({Binding(self.rotor, limit)})

    def point(self, t: float) -> np.ndarray:
        return self.a + self.b * t

    def inside_disc(self, r: float) -> list[_Span]:
        """{t : |p(t)| <= r}."""
        C = float(self.a @ self.a) - r * r
        if self.bb == 0.0:
            return list(_REAL) if C <= 0.0 else []
        roots = _quadratic_roots(self.bb, 2.0 * float(self.a @ self.b), C)
        if roots is None:
            return []
        tag = self.tag("thrust_max")
        return [(roots[0], roots[1], tag, tag)]

    def outside_disc(self, r: float) -> list[_Span]:
        """{t : |p(t)| >= r}: the complement of the open interval where the line is inside."""
        if r <= 0.0:
            return list(_REAL)
        C = float(self.a @ self.a) - r * r
        if self.bb == 0.0:
            return list(_REAL) if C >= 0.0 else []
        roots = _quadratic_roots(self.bb, 2.0 * float(self.a @ self.b), C)
        if roots is None:
            return list(_REAL)
        tag = self.tag("thrust_min")
        return _ray_complement(roots[0], roots[1], tag, tag)

    def _crossing_tag(self, t: float, limit: Limit) -> frozenset[Binding]:
        # where the line leaves the wedge through its apex, the rotor's thrust has reached zero
        if float(np.linalg.norm(self.point(t))) <= self.small:
            return self.tag("thrust_min")
        return self.tag(limit)

    def _half_line(self, n: np.ndarray) -> tuple[float, float, bool]:
        """{t : n·p(t) >= 0} (or > 0) as (lo, hi, nonempty); a bound is inf when absent."""
        na, nb = float(n @ self.a), float(n @ self.b)
        if abs(nb) <= 1e-12 * math.sqrt(self.bb):
            return -math.inf, math.inf, na >= 0.0
        t0 = -na / nb
        return (t0, math.inf, True) if nb > 0.0 else (-math.inf, t0, True)

    def _cone(self, normals: Sequence[tuple[np.ndarray, Limit]]) -> tuple[float, float, frozenset[Binding],
                                                                        frozenset[Binding]] | None:
        """{t : n·p(t) >= 0 for all n} with the label of the normal that sets each end, or None."""
        lo, hi, lotag, hitag = -math.inf, math.inf, _NONE, _NONE
        for n, limit in normals:
            l0, h0, ok = self._half_line(n)
            if not ok:
                return None
            if l0 > -math.inf:
                tag = self._crossing_tag(l0, limit)
                if _same(l0, lo):
                    lotag = lotag | tag
                elif l0 > lo:
                    lo, lotag = l0, tag
            if h0 < math.inf:
                tag = self._crossing_tag(h0, limit)
                if _same(h0, hi):
                    hitag = hitag | tag
                elif h0 < hi:
                    hi, hitag = h0, tag
        return lo, hi, lotag, hitag

    def wedge(self) -> list[_Span]:
        """{t : p(t) in the closed cone of angles [alpha_min, alpha_max]} (the apex included)."""
        amin, amax = self.limits.alpha_min, self.limits.alpha_max
        width = amax - amin
        if width >= 2.0 * math.pi:
            return list(_REAL)
        if width <= math.pi:
            mid = 0.5 * (amin + amax)
            normals: tuple[tuple[np.ndarray, Limit], ...] = (
                (np.array([-math.sin(amin), math.cos(amin)]), "alpha_min"),  # CCW of u(alpha_min)
                (np.array([math.sin(amax), -math.cos(amax)]), "alpha_max"),  # CW of u(alpha_max)
                (np.array([math.cos(mid), math.sin(mid)]), "alpha_min"),  # the right half (width 0)
            )
            span = self._cone(normals)
            if span is None or not (span[0] <= span[1] or _same(span[0], span[1])):
                return []
            return [(span[0], max(span[0], span[1]), span[2], span[3])]
        # reflex: remove the open convex cone from alpha_max round to alpha_min + 2 pi. Its closure's
        # interval equals the open cone's up to the ends, which the closed rays below keep.
        normals = (
            (np.array([-math.sin(amax), math.cos(amax)]), "alpha_max"),  # CCW of u(alpha_max)
            (np.array([math.sin(amin), -math.cos(amin)]), "alpha_min"),  # CW of u(alpha_min)
        )
        span = self._cone_open(normals)
        if span is None:
            return list(_REAL)
        return _ray_complement(*span)

    def _cone_open(self, normals: Sequence[tuple[np.ndarray, Limit]]) -> tuple[float, float, frozenset[Binding],
                                                                             frozenset[Binding]] | None:
        """{t : n·p(t) > 0 for all n} as an open interval (lo, hi), or None when empty."""
        lo, hi, lotag, hitag = -math.inf, math.inf, _NONE, _NONE
        for n, limit in normals:
            na, nb = float(n @ self.a), float(n @ self.b)
            if abs(nb) <= 1e-12 * math.sqrt(self.bb):
                if na > 0.0:
                    continue
                return None
            t0 = -na / nb
            tag = self._crossing_tag(t0, limit)
            if nb > 0.0:
                if _same(t0, lo):
                    lotag = lotag | tag
                elif t0 > lo:
                    lo, lotag = t0, tag
            else:
                if _same(t0, hi):
                    hitag = hitag | tag
                elif t0 < hi:
                    hi, hitag = t0, tag
        if not lo < hi or _same(lo, hi):
            return None
        return lo, hi, lotag, hitag

    def feasible(self) -> list[_Span]:
        """{t : the rotor's force is in its annular sector}."""
        s = self.inside_disc(self.limits.thrust_max)
        s = _intersect(s, self.outside_disc(self.limits.thrust_min))
        return _intersect(s, self.wedge())


def _clean(v: np.ndarray, scale: float) -> np.ndarray:
    """Zero the entries that are rounding noise relative to ``scale``."""
    v = v.copy()
    v[np.abs(v) <= 1e-12 * scale] = 0.0
    return v


def feasible_set(Q: np.ndarray, wrench: np.ndarray, limits: ActuatorLimits,
                 free_axis: int = TAU_AXIS) -> tuple[Interval, ...]:
    """The exact set of values of wrench component ``free_axis`` the rotors can add to ``wrench``.

    ``Q`` (6, 6) as in eq. 2 (invertible); ``wrench`` (6,) N, N·m, CoG frame — its ``free_axis``
    entry is ignored; the others are held exactly under ``limits``. Returns disjoint closed intervals
    (N·m for tau_y), sorted; empty when nothing is feasible.
    """
    Qinv = np.linalg.inv(np.asarray(Q, dtype=float))
    w = np.array(wrench, dtype=float)
    w[free_axis] = 0.0
    a_all = Qinv @ w
    b_all = Qinv[:, free_axis]
    a_all = _clean(a_all, max(1.0, float(np.abs(a_all).max())))
    b_all = _clean(b_all, float(np.abs(b_all).max()))
    spans = list(_REAL)
    for i in range(3):
        line = _Line(i + 1, a_all[2 * i: 2 * i + 2], b_all[2 * i: 2 * i + 2], limits)
        spans = _intersect(spans, line.feasible())
        if not spans:
            break
    return tuple(Interval(lo, hi, tuple(sorted(lt)), tuple(sorted(ht))) for lo, hi, lt, ht in spans)


# --------------------------------------------------------------------------- feasible pitch torque


@dataclass(frozen=True)
class PitchTorqueSet:
    """Feasible tau_y (N·m) at flight-unit pitch ``theta`` (rad): a union of closed intervals."""

    theta: float
    intervals: tuple[Interval, ...]

    @property
    def feasible(self) -> bool:
        return bool(self.intervals)

    @property
    def tau_min(self) -> float | None:
        """N·m, min tau_y (eq. 7), None when infeasible."""
        return self.intervals[0].lo if self.intervals else None

    @property
    def tau_max(self) -> float | None:
        """N·m, max tau_y (eq. 7), None when infeasible."""
        return self.intervals[-1].hi if self.intervals else None

    @property
    def width(self) -> float:
        """N·m, the paper's objective max tau_y - min tau_y (gaps included); -inf when infeasible."""
        return self.intervals[-1].hi - self.intervals[0].lo if self.intervals else -math.inf

    @property
    def measure(self) -> float:
        """N·m, total length of the feasible intervals (gaps excluded)."""
        return sum(iv.length for iv in self.intervals)

    @property
    def min_binding(self) -> tuple[Binding, ...]:
        return self.intervals[0].lo_binding if self.intervals else ()

    @property
    def max_binding(self) -> tuple[Binding, ...]:
        return self.intervals[-1].hi_binding if self.intervals else ()

    @property
    def hover_margin(self) -> float:
        """N·m: how far tau_y can move either way from 0 (hover) before a limit; negative (minus the
        distance to the set) when tau_y = 0 itself is infeasible; -inf when nothing is."""
        if not self.intervals:
            return -math.inf
        best = -math.inf
        for iv in self.intervals:
            if iv.lo <= 0.0 <= iv.hi:
                return min(iv.hi, -iv.lo)
            best = max(best, -min(abs(iv.lo), abs(iv.hi)))
        return best


def feasible_pitch_torque(problem: DesignProblem, theta: float) -> PitchTorqueSet:
    """Exact feasible tau_y set at pitch ``theta`` (rad), eq. 7-12."""
    return PitchTorqueSet(theta, feasible_set(problem.geometry.wrench_matrix(), problem.wrench(theta),
                                              problem.limits))


def describe_bindings(bindings: Sequence[Binding], limits: ActuatorLimits) -> str:
    """'rotors 1, 2 at thrust_max (18 N)'-style text; rotors at the same limit are grouped."""
    if not bindings:
        return "none"
    by_limit: dict[Limit, list[int]] = {}
    for b in bindings:
        by_limit.setdefault(b.limit, []).append(b.rotor)
    parts = []
    for limit, rotors in sorted(by_limit.items()):
        v = limits.value(limit)
        value = f"{v:g} N" if limit.startswith("thrust") else f"{math.degrees(v):.1f} deg"
        who = f"rotor {rotors[0]}" if len(rotors) == 1 else "rotors " + ", ".join(map(str, sorted(rotors)))
        parts.append(f"{who} at {limit} ({value})")
    return "; ".join(parts)


# ------------------------------------------------------------------------------ optimal orientation


@dataclass(frozen=True)
class OrientationDesign:
    """The curve of eq. 7 over a theta grid and its optimum.

    ``optimal_theta`` maximises the width. When the width is flat — within ``flat_tol`` (relative) of
    its maximum over a theta range of at least ``flat_span`` rad — any theta in that range is equally
    optimal by eq. 7; ``optimal_theta`` then is the one in the range with the largest hover margin
    (``min(tau_max, -tau_min)``: equal authority both ways from hover), and ``flat`` says so.
    """

    problem: DesignProblem
    curve: tuple[PitchTorqueSet, ...]
    optimum: PitchTorqueSet | None
    near_optimal: tuple[float, float] | None
    """rad, the contiguous theta range around the optimum whose width is within flat_tol of the max."""
    flat: bool
    flat_tol: float
    flat_span: float
    variation: float
    """relative (max - min) / max of the width over ``near_optimal``."""
    rule: str
    notes: tuple[str, ...] = field(default=())

    @property
    def feasible(self) -> bool:
        return self.optimum is not None

    @property
    def optimal_theta(self) -> float | None:
        return self.optimum.theta if self.optimum else None

    @property
    def width(self) -> float | None:
        return self.optimum.width if self.optimum else None

    def near_optimal_sets(self) -> list[PitchTorqueSet]:
        """The curve's points within ``near_optimal``."""
        if self.near_optimal is None:
            return []
        lo, hi = self.near_optimal
        return [s for s in self.curve if lo <= s.theta <= hi]

    def hover_ranges(self) -> list[tuple[float, float]]:
        """rad, the theta ranges (to grid resolution) where tau_y = 0, plain hover, is feasible."""
        out: list[tuple[float, float]] = []
        start: float | None = None
        prev = 0.0
        for s in self.curve:
            ok = s.hover_margin >= 0.0
            if ok and start is None:
                start = s.theta
            elif not ok and start is not None:
                out.append((start, prev))
                start = None
            prev = s.theta
        if start is not None:
            out.append((start, prev))
        return out

    def plateau_bindings(self) -> tuple[list[str], list[str]]:
        """Distinct binding descriptions at min and max tau_y over the near-optimal range."""
        lims = self.problem.limits
        mins, maxs = [], []
        for s in self.near_optimal_sets():
            for acc, b in ((mins, s.min_binding), (maxs, s.max_binding)):
                d = describe_bindings(b, lims)
                if d not in acc:
                    acc.append(d)
        return mins, maxs


def _width_at(problem: DesignProblem) -> Callable[[float], float]:
    def f(theta: float) -> float:
        w = feasible_pitch_torque(problem, theta).width
        return -w if math.isfinite(w) else 1e9

    return f


def optimal_orientation(problem: DesignProblem, theta_range: tuple[float, float] = (-math.pi / 2, math.pi / 2),
                        points: int = 361, flat_tol: float = 1e-3, flat_span: float = 0.1) -> OrientationDesign:
    """Solve eq. 7 over ``theta_range`` (rad) on ``points`` grid points, refined by Brent's method.

    ``flat_tol`` (relative) and ``flat_span`` (rad) decide when the width is reported as flat.
    """
    if points < 3:
        raise ValueError("points must be at least 3")
    thetas = np.linspace(theta_range[0], theta_range[1], points)
    curve = [feasible_pitch_torque(problem, float(t)) for t in thetas]
    widths = np.array([s.width for s in curve])
    notes: list[str] = []
    if not np.isfinite(widths).any():
        notes.append("no feasible pitch torque at any theta in the range: the rotors cannot hold the "
                     "robot's weight within their thrust and angle limits")
        return OrientationDesign(problem, tuple(curve), None, None, False, flat_tol, flat_span, 0.0,
                                 "none feasible", tuple(notes))
    n_infeasible = int((~np.isfinite(widths)).sum())
    if n_infeasible:
        notes.append(f"infeasible at {n_infeasible} of {points} theta grid points")
    k = int(np.argmax(widths))
    best = curve[k]
    # refine the width maximum between the neighbouring grid points
    lo_t, hi_t = float(thetas[max(k - 1, 0)]), float(thetas[min(k + 1, points - 1)])
    res = minimize_scalar(_width_at(problem), bounds=(lo_t, hi_t), method="bounded",
                          options={"xatol": 1e-7})
    cand = feasible_pitch_torque(problem, float(res.x))
    if cand.width > best.width:
        best = cand
    w_star = best.width
    # the contiguous near-optimal range around the grid maximum
    thresh = w_star - flat_tol * abs(w_star)
    i0 = i1 = k
    while i0 > 0 and widths[i0 - 1] >= thresh:
        i0 -= 1
    while i1 < points - 1 and widths[i1 + 1] >= thresh:
        i1 += 1
    near = (float(thetas[i0]), float(thetas[i1]))
    band = widths[i0: i1 + 1]
    variation = float((band.max() - band.min()) / abs(band.max())) if band.max() != 0 else 0.0
    flat = near[1] - near[0] >= flat_span
    rule = "max width (eq. 7)"
    if flat:
        rule = f"width flat within {flat_tol:.2%}: max hover margin min(tau_max, -tau_min) on that range"

        def neg_margin(theta: float) -> float:
            s = feasible_pitch_torque(problem, theta)
            return -s.hover_margin if s.width >= thresh else 1e9

        margins = [curve[i].hover_margin for i in range(i0, i1 + 1)]
        j = i0 + int(np.argmax(margins))
        best = curve[j]
        a, b = float(thetas[max(j - 1, i0)]), float(thetas[min(j + 1, i1)])
        if b > a:
            res = minimize_scalar(neg_margin, bounds=(a, b), method="bounded", options={"xatol": 1e-7})
            cand = feasible_pitch_torque(problem, float(res.x))
            if cand.width >= thresh and cand.hover_margin > best.hover_margin:
                best = cand
    if best.intervals and len(best.intervals) > 1:
        notes.append(f"at the optimum the feasible tau_y has {len(best.intervals)} disjoint intervals; "
                     "the width counts the gaps (eq. 7)")
    if best.hover_margin < 0:
        notes.append("tau_y = 0 (plain hover) is not feasible at the optimum")
    return OrientationDesign(problem, tuple(curve), best, near, flat, flat_tol, flat_span, variation, rule,
                             tuple(notes))


# ------------------------------------------------------------------------------- exhaustive search


@dataclass(frozen=True)
class SearchResult:
    """Outcome of :meth:`ExhaustiveSearch.run`: the extremes among the accepted grid inputs."""

    tau_min: float | None
    """N·m, None when no grid input matched."""
    tau_max: float | None
    accepted: int
    """number of grid inputs whose wrench matched the target."""
    lam_min: np.ndarray | None
    """(6,) N, the accepted input (eq. 2 order) giving tau_min."""
    lam_max: np.ndarray | None
    taus: np.ndarray | None = None
    """sorted tau_y of every accepted input (only with ``keep_all``)."""

    @property
    def feasible(self) -> bool:
        return self.accepted > 0


class ExhaustiveSearch:
    """The paper's method: a grid over every rotor's thrust and angle, matched to the target wrench.

    Each rotor takes ``n_thrust`` thrusts in [thrust_min, thrust_max] and ``n_alpha`` angles in
    [alpha_min, alpha_max]; all ``m³`` combinations (m per-rotor samples) are examined, keeping those
    whose wrench is within ``tol`` (6,) of the target in every component but the free one. Rotors 1
    and 2 are combined once into a table sorted on its most spread component, so each rotor-3 sample
    only scans the slab of pairs that can match: the same answer as the brute force, at O(m² log m)
    build and O(m · slab) per target. Memory: ``m²`` × 6 floats, refused above ``max_pairs``.

    Accuracy. A grid point lies within ``e = d_thrust/2 + thrust_max d_alpha/2`` N of every rotor
    force in the sector, so with the default ``tol_j = e Σ_i |Q[j, rotor i]|`` every feasible input has
    an accepted neighbour whose tau_y is within ``resolution = e Σ_i |Q[4, rotor i]|`` N·m: the search's
    min/max are within ``resolution`` of the exact ones on the inner side. On the outer side an accepted
    input only meets the wrench within ``tol``, so it may exceed the exact set by the sensitivity of its
    ends to a wrench error of ``tol``.
    """

    def __init__(self, Q: np.ndarray, limits: ActuatorLimits, n_thrust: int = 25, n_alpha: int = 61,
                 tol: np.ndarray | None = None, free_axis: int = TAU_AXIS, max_pairs: int = 6_000_000) -> None:
        self.Q = np.asarray(Q, dtype=float)
        self.limits = limits
        self.free_axis = free_axis
        self.rest = [j for j in range(6) if j != free_axis]
        lam = np.linspace(limits.thrust_min, limits.thrust_max, n_thrust)
        alp = np.linspace(limits.alpha_min, limits.alpha_max, n_alpha)
        L, A = np.meshgrid(lam, alp, indexing="ij")
        inputs = np.column_stack([L.ravel(), A.ravel()])
        if limits.thrust_min == 0.0:  # every angle at zero thrust is the same force: keep one
            inputs = np.vstack([inputs[inputs[:, 0] > 0.0], [[0.0, 0.0]]])
        self.inputs = inputs
        """(m, 2) per-rotor (thrust N, alpha rad) samples."""
        m = len(inputs)
        if m * m > max_pairs:
            raise ValueError(f"grid too large: {m} samples per rotor give {m * m} rotor-1/2 pairs "
                             f"(> max_pairs {max_pairs})")
        P = np.column_stack([inputs[:, 0] * np.cos(inputs[:, 1]), inputs[:, 0] * np.sin(inputs[:, 1])])
        self.forces = P
        """(m, 2) N, per-rotor (perp, par) forces."""
        d_thrust = (limits.thrust_max - limits.thrust_min) / (n_thrust - 1) if n_thrust > 1 else 0.0
        d_alpha = (limits.alpha_max - limits.alpha_min) / (n_alpha - 1) if n_alpha > 1 else 0.0
        self.force_error = 0.5 * d_thrust + 0.5 * limits.thrust_max * d_alpha
        """N, bound on the distance from any feasible rotor force to its nearest grid force."""
        col_norm = np.array([[np.linalg.norm(self.Q[j, 2 * i: 2 * i + 2]) for i in range(3)] for j in range(6)])
        self.tol = (np.asarray(tol, dtype=float) if tol is not None
                    else self.force_error * col_norm.sum(axis=1) * (1.0 + 1e-9) + 1e-12)
        """(6,) N / N·m, per-component wrench tolerance."""
        self.resolution = float(self.force_error * col_norm[free_axis].sum())
        """N·m, the inner-side accuracy guaranteed by the default tolerance."""
        C = [P @ self.Q[:, 2 * i: 2 * i + 2].T for i in range(3)]  # (m, 6) each rotor's wrench
        pairs = (C[0][:, None, :] + C[1][None, :, :]).reshape(-1, 6)
        self._pair_index = np.stack(np.meshgrid(np.arange(m), np.arange(m), indexing="ij"), -1).reshape(-1, 2)
        spread = np.ptp(pairs[:, self.rest], axis=0) / self.tol[self.rest]
        self.key = self.rest[int(np.argmax(spread))]
        order = np.argsort(pairs[:, self.key], kind="stable")
        self._pairs = pairs[order]
        self._pair_index = self._pair_index[order]
        self._pair_lo = pairs.min(axis=0)
        self._pair_hi = pairs.max(axis=0)
        self._rotor3 = C[2]

    @property
    def samples_per_rotor(self) -> int:
        return len(self.inputs)

    def run(self, wrench: np.ndarray, keep_all: bool = False) -> SearchResult:
        """Examine every grid input against ``wrench`` (6,) (its free entry ignored)."""
        w = np.asarray(wrench, dtype=float)
        rest, key, tol = self.rest, self.key, self.tol
        need = w[None, :] - self._rotor3  # (m, 6) what rotors 1 + 2 must give, per rotor-3 sample
        ok = np.all((need[:, rest] >= self._pair_lo[rest] - tol[rest])
                    & (need[:, rest] <= self._pair_hi[rest] + tol[rest]), axis=1)
        keys = self._pairs[:, key]
        lo_idx = np.searchsorted(keys, need[:, key] - tol[key], side="left")
        hi_idx = np.searchsorted(keys, need[:, key] + tol[key], side="right")
        best_min = (math.inf, -1, -1)
        best_max = (-math.inf, -1, -1)
        accepted = 0
        taus: list[np.ndarray] = []
        fa = self.free_axis
        others = [j for j in rest if j != key]
        for k in np.nonzero(ok & (hi_idx > lo_idx))[0]:
            slab = self._pairs[lo_idx[k]: hi_idx[k]]
            match = np.all(np.abs(slab[:, others] - need[k, others]) <= tol[others], axis=1)
            if not match.any():
                continue
            idx = np.nonzero(match)[0]
            tau = slab[idx, fa] + self._rotor3[k, fa]
            accepted += len(idx)
            i_min, i_max = int(np.argmin(tau)), int(np.argmax(tau))
            if tau[i_min] < best_min[0]:
                best_min = (float(tau[i_min]), int(lo_idx[k] + idx[i_min]), int(k))
            if tau[i_max] > best_max[0]:
                best_max = (float(tau[i_max]), int(lo_idx[k] + idx[i_max]), int(k))
            if keep_all:
                taus.append(tau)
        if not accepted:
            return SearchResult(None, None, 0, None, None, np.empty(0) if keep_all else None)
        return SearchResult(best_min[0], best_max[0], accepted, self._input(best_min[1], best_min[2]),
                            self._input(best_max[1], best_max[2]),
                            np.sort(np.concatenate(taus)) if keep_all else None)

    def _input(self, pair_row: int, k3: int) -> np.ndarray:
        i1, i2 = self._pair_index[pair_row]
        return np.concatenate([self.forces[i1], self.forces[i2], self.forces[k3]])

    def brute_force(self, wrench: np.ndarray) -> tuple[float | None, float | None, int]:
        """(tau_min, tau_max, accepted) by checking all m³ combinations directly (small grids only)."""
        w = np.asarray(wrench, dtype=float)
        rest, fa = self.rest, self.free_axis
        lo, hi, n = math.inf, -math.inf, 0
        for k in range(len(self._rotor3)):
            total = self._pairs + self._rotor3[k]
            match = np.all(np.abs(total[:, rest] - w[rest]) <= self.tol[rest], axis=1)
            if match.any():
                tau = total[match, fa]
                lo, hi, n = min(lo, float(tau.min())), max(hi, float(tau.max())), n + int(match.sum())
        return (lo, hi, n) if n else (None, None, 0)


def exhaustive_pitch_torque(problem: DesignProblem, theta: float, search: ExhaustiveSearch | None = None,
                            **grid: Any) -> SearchResult:
    """The paper's exhaustive search for the feasible tau_y at pitch ``theta`` (rad).

    Pass a built ``search`` to reuse its grid across thetas (the grid does not depend on theta), or
    grid options (``n_thrust``, ``n_alpha``, ...) to build one.
    """
    search = search or ExhaustiveSearch(problem.geometry.wrench_matrix(), problem.limits, **grid)
    return search.run(problem.wrench(theta))
