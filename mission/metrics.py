"""Run metrics (docs/missions.md, "What a run leaves"), fed one log row per control tick;
behaviours see it as ``ctx.metrics``.

Behaviours label what the robot is doing by setting ``ctx.metrics.segment`` (e.g. ``"hover"`` while
holding a point; None otherwise); the runner clears it at the end of each step. Hover metrics are
computed over the rows logged in ``"hover"`` segments. Other metrics a behaviour knows itself:

- ``put(name, value)``: set it (e.g. ``placement_error``, m);
- ``put_max(name, value)``: keep the largest (e.g. ``drive_max_speed``, m/s);
- ``sample(name, value)``: collect samples, reported as their RMS (e.g. ``contact_rms_error``, N);
  ``sample(name, value, reduce="mean")`` reports their mean (e.g. ``walk_speed``, m/s).

Every name a behaviour puts is declared on its class (``Behavior.metrics``); the recorder's own are
:data:`RECORDER_METRICS`, and :class:`MetricCatalog` checks a scenario's ``expect.metrics`` names
against them (docs/missions.md, "Metrics"; docs/testing.md, "Expectations").
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

from aerohumanoid.behaviors.base import Metric
from aerohumanoid.control.trajectory import wrap_angle
from aerohumanoid.mission.checkutil import hint

if TYPE_CHECKING:
    from aerohumanoid.mission.steps import Mission

HOVER = "hover"
_AXES = ("x", "y", "z")
_ANGLES = ("roll", "pitch", "yaw")
_POS_DES = tuple(f"{a}_des" for a in _AXES)
_ATT_DES = tuple(f"{a}_des" for a in _ANGLES)
_THRUSTS = ("thrust_1", "thrust_2", "thrust_3")
Reduce = Literal["rms", "mean", "max"]

RECORDER_METRICS: tuple[Metric, ...] = (
    Metric("hover_rms_position", "m", "RMS of the position error over hover segments", axes=_AXES, segment=HOVER),
    Metric("hover_max_position", "m", "largest |position error| over hover segments", axes=_AXES, segment=HOVER),
    Metric("hover_rms_attitude", "rad", "RMS of the attitude error over hover segments", axes=_ANGLES, segment=HOVER),
    Metric("hover_max_attitude", "rad", "largest |attitude error| over hover segments", axes=_ANGLES, segment=HOVER),
    Metric("mean_total_thrust", "N", "mean of the three rotors' thrust summed, while each behaviour ran",
           per_behavior=True),
)
"""What the recorder itself computes from the log rows, whatever the mission's behaviours."""
RUN_METRICS: tuple[Metric, ...] = (
    Metric("robot_time", "s", "the run's length in robot time (the report's top level, not its metrics)"),
)
"""Report entries outside ``metrics`` that a scenario may bound like a metric."""


def _num(row: Mapping[str, Any], key: str) -> float | None:
    v = row.get(key)
    if type(v) is float:  # the common case, first
        return v if math.isfinite(v) else None
    if isinstance(v, bool) or v is None or v == "":
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _nums(row: Mapping[str, Any], keys: tuple[str, ...]) -> list[float] | None:
    """:func:`_num` of each key, or None if one is missing or blank (finite floats first)."""
    out = []
    for k in keys:
        v = row.get(k)
        if type(v) is not float or not math.isfinite(v):
            v = _num(row, k)
            if v is None:
                return None
        out.append(v)
    return out


class MetricsRecorder:
    """Accumulates metrics over a run; :meth:`summary` gives the report's ``metrics``."""

    def __init__(self) -> None:
        self.segment: str | None = None
        """Label of what the robot is doing now (set by behaviours; ``"hover"`` counts for hover)."""
        self.behavior: str | None = None
        """Name of the behaviour being ticked (set by the runner)."""
        self._values: dict[str, Any] = {}
        self._samples: dict[str, tuple[Reduce, list[float]]] = {}
        self._hover_pos: list[tuple[float, float, float]] = []
        self._hover_att: list[tuple[float, float, float]] = []
        self._thrust: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0])  # behaviour → [sum, n]

    # ---- for behaviours --------------------------------------------------------------------

    def put(self, name: str, value: Any) -> None:
        """Set metric ``name`` (JSON-able value, SI units)."""
        self._values[name] = value

    def put_max(self, name: str, value: float) -> None:
        """Keep the largest ``value`` seen for metric ``name``."""
        old = self._values.get(name)
        self._values[name] = float(value) if old is None else max(float(old), float(value))

    def sample(self, name: str, value: float, reduce: Reduce = "rms") -> None:
        """Add a sample to metric ``name``, reported reduced by ``reduce`` (rms, mean or max)."""
        kind, values = self._samples.setdefault(name, (reduce, []))
        values.append(float(value))

    # ---- for the runner --------------------------------------------------------------------

    def add_row(self, row: Mapping[str, Any]) -> None:
        """Feed one log row (the log's columns; missing or blank columns are skipped)."""
        if self.segment == HOVER:
            des, act = _nums(row, _POS_DES), _nums(row, _AXES)
            if des is not None and act is not None:
                self._hover_pos.append((des[0] - act[0], des[1] - act[1], des[2] - act[2]))
            des, act = _nums(row, _ATT_DES), _nums(row, _ANGLES)
            if des is not None and act is not None:
                self._hover_att.append((wrap_angle(des[0] - act[0]), wrap_angle(des[1] - act[1]),
                                        wrap_angle(des[2] - act[2])))
        if self.behavior:
            thrusts = _nums(row, _THRUSTS)
            if thrusts is not None:
                acc = self._thrust[self.behavior]
                acc[0] += thrusts[0] + thrusts[1] + thrusts[2]
                acc[1] += 1

    def summary(self) -> dict[str, Any]:
        """Metric name → value (lists are per axis: [x, y, z] m or [roll, pitch, yaw] rad)."""
        out: dict[str, Any] = {}
        for prefix, errs in (("position", self._hover_pos), ("attitude", self._hover_att)):
            if errs:
                cols = list(zip(*errs, strict=True))
                out[f"hover_rms_{prefix}"] = [math.sqrt(sum(e * e for e in c) / len(c)) for c in cols]
                out[f"hover_max_{prefix}"] = [max(abs(e) for e in c) for c in cols]
        if self._thrust:
            out["mean_total_thrust"] = {b: s / n for b, (s, n) in self._thrust.items() if n}
        for name, (kind, values) in self._samples.items():
            if not values:
                continue
            if kind == "rms":
                out[name] = math.sqrt(sum(v * v for v in values) / len(values))
            elif kind == "mean":
                out[name] = sum(values) / len(values)
            else:
                out[name] = max(values)
        out.update(self._values)
        return out


@dataclass(frozen=True)
class MetricCatalog:
    """What a run of one mission can report: the metrics its behaviours declare (fallbacks included),
    the recorder's and the run's, its behaviours' keys and the segments its steps open. Built once
    per mission (:meth:`of`), for every name of a scenario file."""

    known: dict[str, Metric]
    keys: list[str]
    segments: frozenset[str]

    @classmethod
    def of(cls, mission: Mission) -> MetricCatalog:
        known = {m.name: m for m in (*RECORDER_METRICS, *RUN_METRICS)}
        keys: set[str] = set()
        segments: set[str] = set()
        for s in mission.walk():
            if s.behavior is not None:
                keys.add(s.key)
                known.update((m.name, m) for m in s.behavior.metrics)
                segments |= s.behavior.opens_segments(s.args)
        return cls(known, sorted(keys), frozenset(segments))

    def problem(self, name: str) -> str | None:
        """Why ``name``, a scenario's ``expect.metrics`` key (``placement_error``, ``hover_max_position.2``,
        ``mean_total_thrust.fly``), cannot be in the report of a run; None if it can."""
        known, keys = self.known, self.keys
        base, dot, rest = name.partition(".")
        metric = known.get(base)
        if metric is None:
            return _unknown(name, base, known)
        if metric.segment is not None and metric.segment not in self.segments:
            return (f"{base} is computed over {metric.segment} segments, and no step of this mission opens one "
                    f"(fly with hover > 0 does)")
        if metric.axes:
            last = len(metric.axes) - 1
            if not dot or rest in [str(i) for i in range(last + 1)]:
                return None
            near = f"; did you mean '{base}.{metric.axes.index(rest)}'?" if rest in metric.axes else ""
            return f"'{name}': {base} is per axis ({', '.join(metric.axes)}): index it .0 to .{last}{near}"
        if metric.per_behavior:
            if dot and rest in keys:
                return None
            if not dot:
                return (f"'{name}' is per behaviour: name one, as '{base}.{(keys or ['fly'])[0]}' (this "
                        f"mission's behaviours: {', '.join(keys)})")
            return f"'{name}': this mission has no '{rest}' behaviour (it has {', '.join(keys)}){hint(rest, keys)}"
        if dot:
            return f"'{name}': {base} is a single number ({metric.unit}), it has no '.{rest}'"
        return None


def metric_problem(name: str, mission: Mission) -> str | None:
    """:meth:`MetricCatalog.problem` of one name (a file of several builds the catalog once)."""
    return MetricCatalog.of(mission).problem(name)


def _unknown(name: str, base: str, known: Mapping[str, Metric]) -> str:
    """The error of a name no behaviour of the mission declares: whose it is, or a near one."""
    from aerohumanoid.behaviors.registry import BEHAVIORS

    if not base or len(base) > 64:
        return f"unknown metric '{base or name}'"
    owners = BEHAVIORS.putters(base)
    if owners:
        return f"{base} is put by {' and '.join(owners)}, which this mission does not use"
    near = hint(base, known)
    if not near:  # a near name of a behaviour the mission does not use
        near = hint(base, sorted({m.name for declared in BEHAVIORS.metrics().values() for m in declared}))
        owners = BEHAVIORS.putters(near.split("'")[1]) if near else []
        near += f" (put by {' and '.join(owners)}, which this mission does not use)" if owners else ""
    return f"unknown metric '{base}'{near}"
