"""Desired clutch angle (paper II-E, eq. 13): the clutch angles that keep the CoG over the support.

    theta_clutch in { theta_torso(q) - theta_fu  |  CoG(q) in S(q) }                    (eq. 13)

Each locomotion mode has a family of postures over the clutch angle (:mod:`.stance`: the level frame,
the leg/air and wheel families, their validity conditions and margins; :mod:`.support`: the support
geometry). :func:`choose_clutch` sweeps the clutch over its joint range, bisects the ends of the valid
set and picks the angle of largest margin; :func:`clutch_design` does that for every mode and
:func:`cached_clutch_choice` keeps the result per model, for the ``transform`` behaviour. The names of
:mod:`.stance` and :mod:`.support` are re-exported here.

Not modelled: the support is static (no ZMP); in wheel mode the real robot's attitude is held by
thrust, so the segment condition is where gravity alone exerts no pitch torque about the wheel line.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np

from aerohumanoid.control import design_cache, gait
from aerohumanoid.control.model import RobotModel
from aerohumanoid.control.stance import (
    DEFAULT_TOE_UP,
    LEG_JOINTS,
    MODES,
    WHEEL_SOLE_CLEARANCE,
    WHEEL_TOLERANCE,
    Stance,
    as_mode,
    evaluate,
    flat_posture,
    joint_room,
    leg_length,
    level_base,
    mode_posture,
    path_room,
    sole_clearance,
    torso_pitch,
)
from aerohumanoid.control.support import contact_segment, convex_hull, lowest_points, segment_band, signed_distance
from aerohumanoid.control.types import Mode

DEFAULT_POINTS = 361
"""Clutch-angle grid points over the clutch joint's range (0.5 deg apart for ±90 deg)."""
_BISECT_TOL = 1e-9
"""rad, width to which the valid interval's ends are bisected."""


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
    """m, the margin's terms at ``chosen`` (see :mod:`.stance`)."""
    path_from: float | None = None
    """rad, wheel mode: the leg clutch angle the leg → wheel path starts from (None: not checked)."""
    stance_intervals: tuple[tuple[float, float], ...] = ()
    """rad, wheel mode with ``path_from``: the valid intervals of the stance alone (conditions 1-3)."""

    @property
    def feasible(self) -> bool:
        return bool(self.intervals)

    def as_record(self) -> dict[str, Any]:
        """Every field as plain JSON data, for the disk cache; :meth:`from_record` restores it exactly."""
        return {f.name: (self.mode.value if f.name == "mode" else getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_record(cls, record: dict[str, Any]) -> ClutchChoice:
        """The choice :meth:`as_record` gave; raises (KeyError, TypeError, ValueError) on anything else."""
        if set(record) != set(_RECORD):
            raise ValueError("not a clutch choice record")
        return cls(**{name: conv(record[name]) for name, conv in _RECORD.items()})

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


def _opt(x: Any) -> float | None:
    return None if x is None else float(x)


def _pairs(xs: Any) -> tuple[tuple[float, float], ...]:
    return tuple((float(a), float(b)) for a, b in xs)


def _triple(c: Any) -> tuple[float, float, float]:
    x, y, z = c
    return float(x), float(y), float(z)


def _floats(d: Any) -> dict[str, float]:
    return {str(k): float(v) for k, v in d.items()}


_RECORD: dict[str, Callable[[Any], Any]] = {
    "mode": Mode, "min": _opt, "max": _opt, "chosen": float, "margin": float, "intervals": _pairs,
    "torso_pitch": float, "posture": _floats, "cog": _triple, "theta_fu": float, "toe_up": _opt,
    "tolerance": _opt, "sweep": _pairs, "bounds": lambda b: tuple(str(x) for x in b[:2]), "terms": _floats,
    "path_from": _opt, "stance_intervals": _pairs,
}
"""How each field of a :class:`ClutchChoice` record is read back (:meth:`ClutchChoice.from_record`)."""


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


_Evaluate = Callable[..., Stance]
"""``ev(theta_clutch, path_from=<the sweep's>) -> Stance`` of one sweep (:func:`choose_clutch`)."""
_WORST: tuple[float, ...] = (-math.inf,)


def _refine(ev: _Evaluate, grid: np.ndarray, stances: list[Stance], keys: list[tuple[float, ...]], k: int,
            intervals: list[tuple[float, float]]) -> tuple[Stance, tuple[float, float] | None, float, float]:
    """The best stance near grid point ``k`` (the largest key): on a plateau of equal keys its middle,
    else the grid's best refined by Brent's method between its neighbours (within its valid interval,
    if any) on the term that decides. Returns (stance, its valid interval or None, a, b): [a, b] the
    bracket searched."""
    points = len(grid)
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
        near = [keys[i] for i in (k - 1, k + 1) if 0 <= i < points and keys[i] != _WORST]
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
    return best, span, a, b


def _bounds(ev: _Evaluate, span: tuple[float, float] | None, lo: float, hi: float) -> tuple[str, str]:
    """What ends the valid interval ``span`` below and above (see :attr:`ClutchChoice.bounds`)."""
    if span is None:
        return "", ""
    step = 10 * _BISECT_TOL
    return (
        "range" if span[0] <= lo + step else ev(span[0] - step).failure() or "cog",
        "range" if span[1] >= hi - step else ev(span[1] + step).failure() or "cog",
    )


def choose_clutch(model: RobotModel, mode: Mode | str, theta_fu: float = 0.0, toe_up: float = DEFAULT_TOE_UP,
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
    mode = as_mode(mode)
    if mode is Mode.WHEEL and path_from is None and theta_fu == 0.0:
        path_from = choose_clutch(model, Mode.LEG, theta_fu, toe_up, tolerance, points).chosen
    if mode is not Mode.WHEEL or theta_fu != 0.0:
        path_from = None
    lo, hi = model.links[model.index["torso"]].limits
    grid = np.linspace(lo, hi, points)
    start = gait.leg_feet(model) if mode is Mode.WHEEL else None

    def ev(t: float, path: float | None = path_from) -> Stance:
        return evaluate(model, mode, t, theta_fu, toe_up, tolerance, path, start)

    def is_valid(t: float) -> bool:
        return ev(t).valid

    def stance_valid(t: float) -> bool:
        return ev(t, None).valid

    stances = [ev(float(t)) for t in grid]
    ok = np.array([s.valid for s in stances])
    feasible = np.array([s.feasible for s in stances])
    intervals = _intervals(grid, ok, is_valid)
    stance_intervals: list[tuple[float, float]] = []
    if path_from is not None:
        stance_intervals = _intervals(grid, np.array([s.stance_valid for s in stances]), stance_valid)

    pool = ok if ok.any() else feasible if feasible.any() else np.ones(points, bool)
    keys = [s.key() if p else _WORST for s, p in zip(stances, pool, strict=True)]
    k = max(range(points), key=lambda i: keys[i])
    best, span, a, b = _refine(ev, grid, stances, keys, k, intervals)
    if span is None and best.valid:
        # a valid interval narrower than the grid step, found by the refinement
        span = (_bisect(is_valid, best.theta_clutch, a), _bisect(is_valid, best.theta_clutch, b))
        intervals = sorted([*intervals, span])
    sweep = tuple((float(s.theta_clutch), float(s.margin) if s.feasible and math.isfinite(s.margin) else math.nan)
                  for s in stances)
    wheel = mode is Mode.WHEEL
    return ClutchChoice(
        mode=mode, min=span[0] if span else None, max=span[1] if span else None, chosen=best.theta_clutch,
        margin=best.margin, intervals=tuple(intervals), torso_pitch=best.torso_pitch,
        posture=dict(best.posture), cog=(float(best.cog[0]), float(best.cog[1]), float(best.cog[2])),
        theta_fu=float(theta_fu), toe_up=float(toe_up) if wheel else None,
        tolerance=float(tolerance) if wheel else None, sweep=sweep, bounds=_bounds(ev, span, lo, hi),
        terms=dict(best.terms), path_from=path_from, stance_intervals=tuple(stance_intervals),
    )


def clutch_design(model: RobotModel, theta_fu: float = 0.0, wheel_toe_up: float = DEFAULT_TOE_UP,
                  tolerance: float = WHEEL_TOLERANCE, points: int = DEFAULT_POINTS) -> dict[Mode, ClutchChoice]:
    """Eq. 13 for every mode: ``{Mode.LEG, Mode.WHEEL, Mode.AIR} -> ClutchChoice`` (in that order).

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
    out[Mode.LEG] = choose_clutch(model, Mode.LEG, theta_fu, wheel_toe_up, tolerance, points)
    out[Mode.WHEEL] = choose_clutch(model, Mode.WHEEL, theta_fu, wheel_toe_up, tolerance, points,
                                    path_from=out[Mode.LEG].chosen)
    if model.postures["air"] == model.postures["leg"]:
        out[Mode.AIR] = replace(out[Mode.LEG], mode=Mode.AIR)  # the same family: no need to sweep it again
    else:
        out[Mode.AIR] = choose_clutch(model, Mode.AIR, theta_fu, wheel_toe_up, tolerance, points)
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


DESIGN_CODE = tuple(f"aerohumanoid.control.{m}" for m in (
    "clutch", "stance", "support", "gait", "model", "types", "params", "yamlio", "design_cache"))
"""The modules the clutch design's result depends on: their source is part of its disk-cache key, so
changing any of them recomputes it (tests/test_design_cache.py checks this is every module it imports)."""
PARAMS_READ = ("humanoid.heel_height",)
"""The robot parameters the design reads itself; every other one reaches it only through the model's
links, geometry and postures, which the key holds (tests/test_design_cache.py checks this)."""


def disk_key(model: RobotModel, mode: Mode, **inputs: float) -> dict[str, Any] | None:
    """The disk-cache key of :func:`cached_clutch_choice`'s ``mode`` for ``model``: exactly what the
    result depends on (``inputs``: the arguments of :func:`choose_clutch` beyond its defaults' own).
    None if the design's source cannot be read (no disk cache then)."""
    code = design_cache.code_version(DESIGN_CODE)
    if code is None:
        return None
    params: dict[str, Any] = {}
    for dotted in PARAMS_READ:
        value: Any = model.params
        for part in dotted.split("."):
            value = getattr(value, part)
        params[dotted] = value
    return {"design": "clutch", "code": code, "mode": mode.value, "params": params,
            "inputs": {"theta_fu": 0.0, "toe_up": DEFAULT_TOE_UP, "tolerance": WHEEL_TOLERANCE,
                       "points": DEFAULT_POINTS, **inputs},
            "geometry": asdict(model.geometry), "links": [asdict(lk) for lk in model.links],
            "postures": model.postures}


def _designed(model: RobotModel, mode: Mode, compute: Callable[[], ClutchChoice], **inputs: float) -> ClutchChoice:
    """``compute()``, or the result it gave before (the disk cache, docs/architecture.md "Start-up")."""
    def decode(record: dict[str, Any]) -> ClutchChoice:
        choice = ClutchChoice.from_record(record)
        if choice.mode is not mode:
            raise ValueError(f"a {choice.mode.value} choice stored for {mode.value}")
        return choice

    return design_cache.remembered("clutch", disk_key(model, mode, **inputs), compute, ClutchChoice.as_record,
                                   decode)


def cached_clutch_choice(model: RobotModel, mode: Mode | str) -> ClutchChoice:
    """:func:`clutch_design`'s choice for ``mode`` with its defaults, computed when first asked for and
    kept for the process (per model content) and on disk (:mod:`.design_cache`, keyed by
    :func:`disk_key`): what the ``transform`` behaviour uses. Leg and air share one sweep (~0.3 s the
    first time); wheel adds its own (~1 s) only for a mission that goes on wheels; from the disk cache
    either takes a few milliseconds."""
    mode = as_mode(mode)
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
        if mode is Mode.WHEEL:
            leg = cached_clutch_choice(model, Mode.LEG)
            choices[mode] = _designed(model, mode, lambda: choose_clutch(model, mode, path_from=leg.chosen),
                                      path_from=leg.chosen)
        elif mode is Mode.AIR and model.postures["air"] == model.postures["leg"]:
            choices[mode] = replace(cached_clutch_choice(model, Mode.LEG), mode=mode)
        else:
            choices[mode] = _designed(model, mode, lambda: choose_clutch(model, mode))
    return choices[mode]


def standing_height(model: RobotModel) -> float:
    """m, height of the CoG frame above the floor when standing level on the feet (the leg posture)."""
    return float(-model.sole_corners(cached_clutch_choice(model, Mode.LEG).posture)[:, 2].min())


def cached_clutch_design(model: RobotModel) -> dict[Mode, ClutchChoice]:
    """Every mode's :func:`cached_clutch_choice`."""
    return {mode: cached_clutch_choice(model, mode) for mode in MODES}


__all__ = [
    "DEFAULT_POINTS", "DEFAULT_TOE_UP", "LEG_JOINTS", "MODES", "WHEEL_SOLE_CLEARANCE", "WHEEL_TOLERANCE",
    "ClutchChoice", "Mode", "Stance", "as_mode", "cached_clutch_choice", "cached_clutch_design", "choose_clutch",
    "standing_height",
    "clutch_design", "contact_segment", "convex_hull", "evaluate", "flat_posture", "joint_room", "leg_length",
    "level_base", "lowest_points", "mode_posture", "path_room", "segment_band", "signed_distance", "sole_clearance",
    "torso_pitch",
]
