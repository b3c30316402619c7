"""Fault scenarios of a mission (docs/testing.md): load and check a ``<name>.test.yaml`` file, run
each scenario in PyBullet with its faults injected into the world, and judge what followed.

A scenario file sits beside its mission (``missions/hover.test.yaml`` tests ``missions/hover.yaml``,
or ``mission: FILE`` says which). Errors are :class:`~aerohumanoid.mission.errors.MissionError`\\ s at
their line and column, like a mission file's. The mission runs unchanged; the faults act on the
simulated robot (:mod:`aerohumanoid.worlds.faults`), told of each state the runner enters.

What a scenario expects is judged from the run itself: the outcome, states that must appear in
order on the path the machine took, bounds on the report's metrics, a message, and ``standing``:
the simulation's ground truth over the last second — rotors off, both feet loaded, upright, at
standing height.
"""

from __future__ import annotations

import io
import math
import re
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from aerohumanoid.mission.argtypes import SEED_MAX
from aerohumanoid.mission.checkutil import read_text
from aerohumanoid.mission.errors import MissionError, MissionInvalid
from aerohumanoid.mission.yamlnodes import Node, load_nodes_lenient, plain

SCENARIO_NAME = re.compile(r"[a-z][a-z0-9_]*")
SUFFIX = ".test.yaml"
AFTER_END = 200
"""control ticks (2 s) the world runs on after the mission ended, with the robot's last commands held:
a robot left falling, tipping over or with its rotors on is not standing."""
STAND_WINDOW = 100
"""control ticks (1 s), the last of AFTER_END, over which ``standing`` is judged."""
STAND_Z_TOL = 0.02
"""m, the CoG frame within this of its standing height."""
STAND_TILT = 0.1
"""rad, largest roll or pitch of a standing robot."""
FOOT_SHARE = 0.15
"""of the weight, least on each foot (on 90 % of the ticks)."""
ROTORS_OFF = 0.1
"""N, largest thrust of a stopped rotor."""


class Bounds(BaseModel):
    """Bounds on a metric (every element of a per-axis metric)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)
    min: float | None = None
    max: float | None = None

    @model_validator(mode="after")
    def _some(self) -> Bounds:
        if self.min is None and self.max is None:
            raise ValueError("give 'min', 'max' or both")
        if self.min is not None and self.max is not None and self.min > self.max:
            raise ValueError(f"'min' {self.min} is above 'max' {self.max}")
        return self


class Expect(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)
    outcome: Literal["succeeded", "failed", "aborted"]
    path: list[str] = Field(default_factory=list, description="states that must be entered, in this order")
    metrics: dict[str, Bounds] = Field(default_factory=dict)
    standing: bool | None = Field(None, description="true: stands at the end; false: does not")
    message: str | None = Field(None, min_length=1, description="text in a step's or the run's messages")


@dataclass
class Scenario:
    name: str
    seed: int
    faults: list[Any]
    """:data:`aerohumanoid.control.fault_specs.FaultSpec` models."""
    expect: Expect
    description: str = ""
    line: int = 0


@dataclass
class ScenarioFile:
    file: str
    mission_file: Path
    compiled: Any
    """The mission's :class:`~aerohumanoid.mission.compiler.CompiledMission`."""
    scenarios: list[Scenario]


# ---------------------------------------------------------------------------------------- loading
class _Errors:
    def __init__(self, file: str) -> None:
        self.file = file
        self.list: list[MissionError] = []
        self.refused: list[MissionError] = []
        """The loader's own errors, at the values it refused."""

    def at(self, where: Node | tuple[int, int], message: str) -> None:
        line, col = (where.line, where.col) if isinstance(where, Node) else where
        if any((e.line, e.col) == (line, col) for e in self.refused):
            return  # a value the loader refused (1e400, a tag) is reported once, by the loader
        self.list.append(MissionError(message, self.file, line, col))

    def pydantic(self, err: ValidationError, node: Node, prefix: str) -> None:
        for e in err.errors():
            loc = tuple(e["loc"])
            extra = e["type"] == "extra_forbidden"
            target = _walk(node, loc[:-1] if extra else loc)
            if extra:
                pos = target.key_pos(str(loc[-1])) if target.kind == "map" else (target.line, target.col)
                self.at(pos, f"{prefix}unknown key '{loc[-1]}'")
            elif e["type"] == "missing":
                self.at(target, f"{prefix}missing key '{loc[-1]}'")
            else:
                where = ".".join(str(p) for p in loc if isinstance(p, str) and p in _keys(node, loc))
                msg = e["msg"].removeprefix("Value error, ")
                self.at(target, f"{prefix}{where + ': ' if where else ''}{msg}")


def _keys(node: Node, loc: tuple[Any, ...]) -> set[str]:
    out: set[str] = set()
    n = node
    for part in loc:
        if n.kind == "map" and isinstance(part, str) and part in n.value:
            out.add(part)
            n = n.value[part]
        elif n.kind == "seq" and isinstance(part, int) and 0 <= part < len(n.value):
            n = n.value[part]
    return out


def _walk(node: Node, loc: tuple[Any, ...]) -> Node:
    """The deepest node along pydantic's ``loc`` (a tagged union's tag in it is skipped)."""
    for part in loc:
        if node.kind == "map" and isinstance(part, str) and part in node.value:
            node = node.value[part]
        elif node.kind == "seq" and isinstance(part, int) and 0 <= part < len(node.value):
            node = node.value[part]
    return node


def _read(path: Path, file: str) -> str:
    """The scenario file's text, read as a mission file's is (checkutil.read_text: a regular file, bounded,
    UTF-8, a bad byte at its line and column)."""
    if not path.exists():
        raise MissionInvalid([MissionError("no such file", file)])
    return read_text(path, "a scenario file is a YAML text file")


def mission_of(path: Path) -> Path:
    """The mission a scenario file tests by default: ``x.test.yaml`` → ``x.yaml`` beside it."""
    name = path.name
    stem = name[: -len(SUFFIX)] if name.endswith(SUFFIX) else path.stem
    return path.with_name(stem + ".yaml")


def load_scenarios(path: str | Path) -> ScenarioFile:
    """Read and check a scenario file and compile its mission; raises :class:`MissionInvalid` with
    every problem (the mission's own errors included)."""
    from aerohumanoid.mission.compiler import compile_mission
    from aerohumanoid.mission.language import load_mission

    file = str(path)
    root, load_errors = load_nodes_lenient(_read(Path(path), file), file)
    errs = _Errors(file)
    errs.list.extend(load_errors)
    errs.refused = list(load_errors)
    if root.kind != "map":
        errs.at(root, "a scenario file is a mapping with 'scenarios' (and optionally 'mission')")
        raise MissionInvalid(errs.list)
    for key in root.value:
        if key not in ("mission", "description", "scenarios"):
            errs.at(root.key_pos(key), f"unknown key '{key}' (known: mission, description, scenarios)")
    mission_file = mission_of(Path(path))
    mnode = root.get("mission")
    refused = False
    if mnode is not None:
        if mnode.kind != "scalar" or not isinstance(mnode.value, str) or not mnode.value:
            errs.at(mnode, "'mission' is the mission file's path, relative to this file")
            refused = True
        else:
            mission_file = Path(path).parent / mnode.value
    where = mnode if mnode is not None else (1, 1)
    compiled = None
    if refused:
        pass  # said above: the default mission file beside it is no second error
    elif mission_file.exists() and not mission_file.is_file():
        errs.at(where, f"the mission {mission_file} is not a regular file (a mission is a YAML text file)")
    elif not mission_file.is_file():
        errs.at(where, f"no mission file {mission_file} to test")
    else:
        try:
            compiled = compile_mission(load_mission(mission_file))
        except MissionInvalid as e:
            errs.at(where, f"the mission {mission_file} is invalid ({len(e.errors)} error(s)):")
            errs.list.extend(e.errors)
    scenarios = _scenarios(root.get("scenarios"), root, errs, compiled)
    if errs.list:
        raise MissionInvalid(errs.list)
    return ScenarioFile(file, mission_file, compiled, scenarios)


def _scenarios(node: Node | None, root: Node, errs: _Errors, compiled: Any) -> list[Scenario]:
    if node is None:
        errs.at(root, "missing key 'scenarios' (a list of scenarios)")
        return []
    if node.kind != "seq" or not node.value:
        errs.at(node, "'scenarios' is a non-empty list")
        return []
    states = _state_names(compiled) if compiled is not None else None
    out: list[Scenario] = []
    seen: dict[str, int] = {}
    for item in node.value:
        name = plain(item.get("name")) if item.kind == "map" else None
        if isinstance(name, str) and name in seen:
            errs.at(item.get("name") or item, f"duplicate scenario name '{name}' (first at line {seen[name]})")
        elif isinstance(name, str):
            seen[name] = item.line
        s = _scenario(item, errs, states, compiled)
        if s is not None:
            out.append(s)
    return out


def _state_names(compiled: Any) -> set[str]:
    """Every state of the compiled machine ('hover', 'hover/settle', 'fallback/safe_stop', ...)."""

    class _Holder:
        state: str

    return set(compiled.machine(_Holder()).get_nested_state_names())


def _scenario(item: Node, errs: _Errors, states: set[str] | None, compiled: Any) -> Scenario | None:
    from aerohumanoid.control.fault_specs import FAULT_ADAPTER

    if item.kind != "map":
        errs.at(item, "a scenario is a mapping with 'name', 'faults' and 'expect'")
        return None
    n0 = len(errs.list)
    for key in item.value:
        if key not in ("name", "description", "seed", "faults", "expect"):
            errs.at(item.key_pos(key), f"unknown key '{key}' (known: name, description, seed, faults, expect)")
    name_node = item.get("name")
    name = plain(name_node)
    if name_node is None:
        errs.at(item, "missing key 'name'")
    elif not isinstance(name, str) or not SCENARIO_NAME.fullmatch(name):
        errs.at(name_node, f"bad scenario name {name!r}: use [a-z][a-z0-9_]*")
    seed = plain(item.get("seed")) if item.get("seed") is not None else 0
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= SEED_MAX:
        errs.at(item.get("seed") or item, f"'seed' is a whole number from 0 to 2**32 - 1 (got {seed!r})")
    prefix = f"scenario '{name}': " if isinstance(name, str) else ""
    faults = []
    fnode = item.get("faults")
    if fnode is not None and fnode.kind != "seq":
        errs.at(fnode, f"{prefix}'faults' is a list")
    for f in (fnode.value if fnode is not None and fnode.kind == "seq" else []):
        try:
            spec = FAULT_ADAPTER.validate_python(plain(f))
        except ValidationError as e:
            errs.pydantic(e, f, f"{prefix}fault: ")
            continue
        faults.append(spec)
        _check_fault(spec, f, errs, prefix, states, compiled)
    enode = item.get("expect")
    expect = None
    if enode is None:
        errs.at(item, f"{prefix}missing key 'expect'")
    else:
        try:
            expect = Expect.model_validate(plain(enode))
        except ValidationError as e:
            errs.pydantic(e, enode, f"{prefix}expect: ")
    pnode = enode.get("path") if enode is not None else None
    if pnode is not None and pnode.kind == "seq" and states is not None:
        for snode in pnode.value:
            if isinstance(snode.value, str) and snode.value not in states:
                errs.at(snode, f"{prefix}no state '{snode.value}' in the mission{_near(snode.value, states)}")
    mnode = enode.get("metrics") if enode is not None else None
    if mnode is not None and mnode.kind == "map" and compiled is not None:
        from aerohumanoid.mission.metrics import MetricCatalog

        catalog = MetricCatalog.of(compiled.mission)
        for key in mnode.value:  # a name the run cannot report fails only after it (docs/testing.md)
            problem = catalog.problem(key)
            if problem is not None:
                errs.at(mnode.key_pos(key), prefix + problem)
    if len(errs.list) > n0 or expect is None:
        return None
    return Scenario(name, seed, faults, expect, str(plain(item.get("description")) or ""), item.line)


def _check_fault(spec: Any, node: Node, errs: _Errors, prefix: str, states: set[str] | None,
                 compiled: Any) -> None:
    if spec.on_enter is not None and states is not None and spec.on_enter not in states:
        errs.at(node.get("on_enter") or node, f"{prefix}no state '{spec.on_enter}' in the mission"
                                             f"{_near(spec.on_enter, states)}")
    joint = getattr(spec, "joint", None)
    if joint is not None:
        names = _joint_names(compiled)
        if joint not in names:
            errs.at(node.get("joint") or node, f"{prefix}no joint '{joint}' (joints: {', '.join(names)})")


def _joint_names(compiled: Any) -> list[str]:
    from aerohumanoid.control.model import build_model

    model = build_model(compiled.mission.robot) if compiled is not None else None
    return [lk.name for lk in model.links[1:] if lk.joint != "fixed"] if model is not None else []


def _near(name: str, names: set[str]) -> str:
    import difflib

    close = difflib.get_close_matches(name, sorted(names), n=1)
    return f"; did you mean '{close[0]}'?" if close else ""


# ---------------------------------------------------------------------------------------- running
@dataclass
class ScenarioResult:
    file: str
    mission: str
    scenario: Scenario
    outcome: str = "error"
    """the run's outcome; 'error' if it could not run."""
    failures: list[str] = field(default_factory=list)
    """Each expectation that did not hold (empty: passed)."""
    error: str | None = None
    wall_time: float = 0.0
    robot_time: float = 0.0
    path: list[tuple[float, str]] = field(default_factory=list)
    """(t, state) of every state entered."""
    final: dict[str, Any] = field(default_factory=dict)
    """Ground truth over the last second: standing, why not, pose, feet, rotors."""
    faults: list[dict[str, Any]] = field(default_factory=list)
    """Each fault: spec, when it started and ended, what triggered it, what it measured."""
    report: dict[str, Any] = field(default_factory=dict)
    rows: list[dict[str, Any]] = field(default_factory=list)
    output: str = ""
    """What the run printed."""

    @property
    def passed(self) -> bool:
        return self.error is None and not self.failures


class _Recorder:
    """Runner observer: the states entered and every tick's row."""

    def __init__(self, keep: bool) -> None:
        self.keep = keep
        self.path: list[tuple[float, str]] = []
        self.rows: list[dict[str, Any]] = []

    def on_start(self, runner: Any) -> None: ...

    def on_state(self, t: float, state: str) -> None:
        self.path.append((round(t, 6), state))

    def on_tick(self, t: float, row: Mapping[str, Any]) -> None:
        if self.keep:
            self.rows.append(dict(row))

    def on_message(self, t: float, text: str) -> None: ...
    def on_end(self, report: dict[str, Any]) -> None: ...


def output_paths(sf: ScenarioFile, scenario: Scenario, log_dir: Path) -> dict[str, Path]:
    """The log CSV and report JSON a scenario's run writes in ``log_dir`` (``mission test --out``):
    ``{"log_path": <mission>-<scenario>.csv, "report_path": <mission>-<scenario>.json}``."""
    stem = f"{sf.compiled.mission.name}-{scenario.name}"
    return {"log_path": log_dir / f"{stem}.csv", "report_path": log_dir / f"{stem}.json"}


def run_scenario(sf: ScenarioFile, scenario: Scenario, *, log_dir: Path | None = None,
                 keep_rows: bool = True) -> ScenarioResult:
    """Run one scenario (headless) and judge it; ``keep_rows``: keep every tick's row in the result."""
    from rich.console import Console

    from aerohumanoid.mission.api import mission_camera
    from aerohumanoid.mission.runner import Runner
    from aerohumanoid.worlds import create
    from aerohumanoid.worlds.faults import FaultError

    m = sf.compiled.mission
    res = ScenarioResult(sf.file, m.name, scenario)
    buf = io.StringIO()
    console = Console(file=buf, highlight=False, soft_wrap=True, emoji=False, width=120)
    wall0 = time.monotonic()
    backend = None
    try:
        # the world `mission run` builds: a camera only for a mission that looks (then a blackout on one
        # that never looks is an error, docs/testing.md)
        backend = create(m.world, m.world_params, m.robot, scenario.seed, camera=mission_camera(m))
        backend.faults.install(scenario.faults)
        rec = _Recorder(keep_rows)
        logs = {} if log_dir is None else output_paths(sf, scenario, log_dir)
        result = Runner(sf.compiled, backend, console=console, observers=[backend.faults, rec], **logs).run()
        res.outcome, res.report, res.path, res.rows = result.outcome, result.report, rec.path, rec.rows
        res.robot_time = float(result.report["robot_time"])
        res.faults = backend.faults.summary()
        res.final = standing(_afterwards(backend, AFTER_END)[-STAND_WINDOW:], backend)
    except FaultError as e:
        res.error = f"the fault cannot act on this world: {e}"
    except Exception as e:  # the world could not be built or run: the scenario errs, the others go on
        res.error = f"{type(e).__name__}: {e}"
    finally:
        if backend is not None:
            backend.close()
    res.wall_time = time.monotonic() - wall0
    res.output = buf.getvalue()
    if res.error is None:
        res.failures = judge(scenario.expect, res)
    return res


def _afterwards(backend: Any, ticks: int) -> list[dict[str, Any]]:
    """Telemetry rows of ``ticks`` more control ticks after the run, the last commands held."""
    rows = []
    for _ in range(ticks):
        backend.step()
        rows.append({"t": backend.time, **backend.telemetry()})
    return rows


def standing(rows: list[dict[str, Any]], backend: Any) -> dict[str, Any]:
    """Ground truth over ``rows`` (a second, ending 2 s after the mission did): whether the robot
    stands on its feet — rotors off throughout (and spun down at the end), each foot carrying at least
    FOOT_SHARE of the weight, upright, at standing height — and why not."""
    from aerohumanoid.control.model import build_model

    model = build_model(backend.params)
    stand_z = float(-model.sole_corners(model.postures["leg"])[:, 2].min())
    weight = backend.params.weight
    last = rows[-1] if rows else {}
    out: dict[str, Any] = {k: last.get(k) for k in ("x", "y", "z", "roll", "pitch", "yaw", "flight_mode",
                                                     "true_contact_left", "true_contact_right")}
    why: list[str] = []
    if len(rows) < STAND_WINDOW:
        why.append(f"the run lasted under {STAND_WINDOW} ticks")
    elif any(r.get("flight_mode") != "off" for r in rows):
        why.append("the rotors were on")
    elif max(float(rows[-1][f"thrust_{i}"]) for i in (1, 2, 3)) > ROTORS_OFF:
        why.append("a rotor still made thrust at the end")
    # a tick's contact manifold can miss a resting foot: judge each foot by its 10th percentile load
    feet = [sorted(float(r[k]) for r in rows)[len(rows) // 10] if rows else 0.0
            for k in ("true_contact_left", "true_contact_right")]
    if min(feet) < FOOT_SHARE * weight:
        why.append(f"a foot carried {min(feet):.1f} N (< {FOOT_SHARE * weight:.1f} N) on 10 % of the ticks")
    tilt = max((max(abs(float(r["roll"])), abs(float(r["pitch"]))) for r in rows), default=math.inf)
    if tilt > STAND_TILT:
        why.append(f"tilted {math.degrees(tilt):.0f}°")
    dz = max((abs(float(r["z"]) - stand_z) for r in rows), default=math.inf)
    if dz > STAND_Z_TOL:
        why.append(f"CoG frame {dz * 1000:.0f} mm off standing height")
    out["standing"] = not why
    out["why_not"] = "; ".join(why)
    return out


def judge(expect: Expect, res: ScenarioResult) -> list[str]:
    """Each expectation of ``expect`` that the run ``res`` did not meet."""
    out: list[str] = []
    if res.outcome != expect.outcome:
        out.append(f"outcome {res.outcome}, expected {expect.outcome}")
    states = [s for _, s in res.path]
    i = 0
    for want in expect.path:
        while i < len(states) and not (states[i] == want or states[i].startswith(want + "/")):
            i += 1
        if i == len(states):
            out.append(f"state '{want}' not entered (in this order)")
            break
        i += 1
    from aerohumanoid.mission.metrics import RUN_METRICS

    top_level = {m.name for m in RUN_METRICS}
    metrics = res.report.get("metrics", {})
    for name, b in expect.metrics.items():
        value: Any = metrics
        for part in name.split("."):
            if isinstance(value, list) and part.isdigit():
                value = value[int(part)] if int(part) < len(value) else None
            else:
                value = value.get(part) if isinstance(value, Mapping) else None
        if value is None:
            value = res.report.get(name) if name in top_level else None
        values = value if isinstance(value, list) else [value]
        if value is None or not all(isinstance(v, (int, float)) for v in values):
            out.append(f"metric '{name}' not in the report")
            continue
        for v in values:
            if (b.min is not None and v < b.min) or (b.max is not None and v > b.max):
                out.append(f"metric '{name}' = {_fmt(value)} outside [{b.min}, {b.max}]")
                break
    if expect.standing is not None and bool(res.final.get("standing")) != expect.standing:
        out.append("not standing at the end: " + res.final.get("why_not", "") if expect.standing
                   else "standing at the end, expected not to")
    if expect.message is not None:
        texts = [s.get("message", "") for s in res.report.get("steps", [])]
        texts += [m.get("message", "") for m in res.report.get("messages", [])]
        if not any(expect.message in t for t in texts):
            out.append(f"no message contains {expect.message!r}")
    return out


def _fmt(v: Any) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(f"{x:.4g}" for x in v) + "]"
    return f"{v:.4g}"
