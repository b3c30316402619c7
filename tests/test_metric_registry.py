"""The metric registry (docs/missions.md, "Metrics"): every behaviour declares the metrics it puts, the
declarations are true to the code, and a scenario's ``expect.metrics`` names are checked against
them before anything runs (docs/testing.md, "Expectations") — fast, nothing is simulated."""

from __future__ import annotations

import ast
import importlib
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import pytest

import aerohumanoid.behaviors as behaviors_package
from aerohumanoid.behaviors.base import Behavior
from aerohumanoid.behaviors.registry import BEHAVIORS
from aerohumanoid.behaviors.safe import SafeStop
from aerohumanoid.mission.cli import main
from aerohumanoid.mission.errors import MissionInvalid
from aerohumanoid.mission.language import load_mission
from aerohumanoid.mission.metrics import MetricsRecorder
from aerohumanoid.mission.scenarios import load_scenarios

# What the change adds is imported in the tests that use it, so that the scenario tests run (and fail)
# against code without the registry too.

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"
SHIPPED_SCENARIOS = sorted(MISSIONS.glob("*.test.yaml"))
BEHAVIOR_SOURCES = sorted(Path(behaviors_package.__file__).parent.glob("*.py"))
PUTS = ("put", "put_max", "sample")
"""The recorder's methods that name a metric (mission/metrics.py)."""


# ------------------------------------------------------------------------- the declarations are true
@dataclass
class Put:
    line: int
    cls: str | None
    """The top-level class the call is in (None: a module-level function)."""
    name: str | None
    """The metric's name, or None if it is not a literal string."""


def metric_puts(source: str) -> list[Put]:
    """Every ``<...metrics...>.put/put_max/sample(NAME, ...)`` call in ``source``, also through a name
    or attribute the recorder was assigned to (``m = ctx.metrics; m.put_max(...)``)."""
    out: list[Put] = []
    for stmt in ast.parse(source).body:
        aliases = {ast.unparse(t) for n in ast.walk(stmt) if isinstance(n, (ast.Assign, ast.AnnAssign))
                   and n.value is not None and "metrics" in ast.unparse(n.value)
                   for t in (n.targets if isinstance(n, ast.Assign) else [n.target])}
        for n in ast.walk(stmt):
            if not (isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute) and n.func.attr in PUTS):
                continue
            receiver = ast.unparse(n.func.value)
            if "metrics" not in receiver and receiver not in aliases:
                continue  # a queue's put, a distribution's sample
            arg = n.args[0] if n.args else next((k.value for k in n.keywords if k.arg == "name"), None)
            literal = isinstance(arg, ast.Constant) and isinstance(arg.value, str)
            out.append(Put(n.lineno, stmt.name if isinstance(stmt, ast.ClassDef) else None,
                           arg.value if literal else None))
    return out


def _declaring() -> dict[str, type[Behavior]]:
    """Behaviour key → the class whose ``metrics`` a step of that key has (the fallback's too)."""
    return {**dict(BEHAVIORS.items()), SafeStop.name: SafeStop}


def undeclared(source: str, module: ModuleType) -> list[str]:
    """Each put in ``source`` (``module``'s text) of a name its behaviour does not declare."""
    owners = _declaring()
    problems: list[str] = []
    for p in metric_puts(source):
        where = f"{module.__name__}:{p.line}"
        cls = getattr(module, p.cls) if p.cls is not None else None
        if p.name is None:
            problems.append(f"{where}: the metric's name is not a literal string (the check cannot read it)")
            continue
        if isinstance(cls, type) and issubclass(cls, Behavior) and getattr(cls, "name", None) in owners:
            keys = [cls.name]
        elif p.cls is None:  # a module-level helper: a behaviour of this module declares it
            keys = sorted({c.name for c in vars(module).values() if isinstance(c, type) and issubclass(c, Behavior)
                           and c.__module__ == module.__name__ and getattr(c, "name", None) in owners})
        else:
            problems.append(f"{where}: '{p.name}' is put in {p.cls}, which is no registered behaviour or part")
            continue
        if not any(p.name in {m.name for m in owners[k].metrics} for k in keys):
            problems.append(f"{where}: puts '{p.name}', which {' or '.join(keys) or 'no behaviour'} does not "
                            "declare (Behavior.metrics, docs/missions.md \"Metrics\")")
    return problems


def _module(path: Path) -> ModuleType:
    return importlib.import_module(f"aerohumanoid.behaviors.{path.stem}")


def test_the_scan_finds_every_form_of_a_put():
    source = '''
class Fly:
    def tick(self, ctx):
        ctx.metrics.put("a", 1)
        m = ctx.metrics
        m.put_max("b", 2)
        self._rec: Any = ctx.metrics
        self._rec.sample(name="c", value=3)
        ctx.metrics.put(f"d_{1}", 4)
        queue.put("not a metric")

def helper(ctx):
    ctx.metrics.sample("e", 5, reduce="mean")
'''
    assert [(p.line, p.cls, p.name) for p in metric_puts(source)] == [
        (4, "Fly", "a"), (6, "Fly", "b"), (8, "Fly", "c"), (9, "Fly", None), (13, None, "e")]


def test_every_metric_a_behaviour_puts_is_declared():
    problems = [x for f in BEHAVIOR_SOURCES for x in undeclared(f.read_text(encoding="utf-8"), _module(f))]
    assert problems == []


def test_every_declared_metric_is_put_by_its_behaviour():
    """The other way round: a declared name nothing puts would validate and then always fail."""
    put: dict[str, set[str]] = {}
    for f in BEHAVIOR_SOURCES:
        module = _module(f)
        for p in metric_puts(f.read_text(encoding="utf-8")):
            cls = getattr(module, p.cls) if p.cls else None
            put.setdefault(getattr(cls, "name", ""), set()).add(p.name or "")
    declared = {key: {m.name for m in cls.metrics} for key, cls in _declaring().items()}
    assert {k: v for k, v in declared.items() if v} == {k: v for k, v in put.items() if k}
    assert declared["drive"] == {"drive_max_speed", "drive_max_pitch", "contact_rms_error", "drive_distance"}


def test_an_undeclared_put_fails_the_check():
    """What the check is for: ``ctx.metrics.put("new_name", ...)`` without declaring it fails."""
    from aerohumanoid.behaviors import drive, place_on_wall

    text = Path(place_on_wall.__file__).read_text(encoding="utf-8")
    assert undeclared(text, place_on_wall) == []
    added = text.replace('ctx.metrics.put("placement_error", err)',
                         'ctx.metrics.put("placement_error", err)\n            ctx.metrics.put("new_name", 1.0)')
    (problem,) = undeclared(added, place_on_wall)
    assert "puts 'new_name', which place_on_wall does not declare" in problem
    text = Path(drive.__file__).read_text(encoding="utf-8")
    renamed = text.replace('m.put_max("drive_max_speed"', 'm.put_max("drive_top_speed"')  # through `m = ctx.metrics`
    assert ["drive_top_speed" in x for x in undeclared(renamed, drive)] == [True]


def test_the_recorder_reports_only_what_it_declares():
    from aerohumanoid.mission.metrics import RECORDER_METRICS

    rec = MetricsRecorder()
    rec.behavior, rec.segment = "fly", "hover"
    row = {"x": 0.1, "y": 0.0, "z": 1.0, "x_des": 0.0, "y_des": 0.0, "z_des": 1.0, "roll": 0.0, "pitch": 0.1,
           "yaw": 0.0, "roll_des": 0.0, "pitch_des": 0.0, "yaw_des": 0.0, "thrust_1": 10.0, "thrust_2": 10.0,
           "thrust_3": 10.0}
    rec.add_row(row)
    assert set(rec.summary()) == {m.name for m in RECORDER_METRICS}
    shapes = {m.name: (m.axes, m.per_behavior) for m in RECORDER_METRICS}
    for name, value in rec.summary().items():
        axes, per_behavior = shapes[name]
        assert (len(value) == len(axes)) if axes else isinstance(value, dict) == per_behavior


def test_declarations_are_well_formed_and_listed(capsys):
    from aerohumanoid.behaviors.base import Metric
    from aerohumanoid.mission.metrics import RECORDER_METRICS, RUN_METRICS

    own = {m.name for m in (*RECORDER_METRICS, *RUN_METRICS)}
    for key, declared in BEHAVIORS.metrics().items():
        for m in declared:
            assert m.unit and m.meaning and m.name not in own, (key, m)
    assert BEHAVIORS.putters("placement_error") == ["place_on_wall"] and BEHAVIORS.putters("zzz") == []
    with pytest.raises(ValueError, match="bad metric name"):
        Metric("Bad.name", "m", "x")
    with pytest.raises(TypeError, match="distinct names"):
        type("Twice", (Behavior,), {"metrics": (Metric("a", "m", "x"), Metric("a", "m", "y"))})
    assert main(["behaviors"]) == 0
    out = capsys.readouterr().out
    assert "    metric placement_error [m] — " in out.split("place_on_wall\n")[1].split("\n\n")[0]
    assert "    metric hover_max_position [m], per axis x|y|z — " in out
    assert "    metric mean_total_thrust [N], per behaviour — " in out and "metric robot_time [s]" in out


# ------------------------------------------------------------------------------- scenario files
def _scenario(tmp_path: Path, metrics: str, mission: Path = MISSIONS / "hover.yaml") -> Path:
    f = tmp_path / "m.test.yaml"
    f.write_text(f"mission: {mission}\nscenarios:\n  - name: a\n    expect:\n      outcome: succeeded\n"
                 f"      metrics: {metrics}\n", encoding="utf-8")
    return f


def _errors(f: Path) -> list[str]:
    with pytest.raises(MissionInvalid) as e:
        load_scenarios(f)
    return [str(x) for x in e.value.errors]


def test_every_shipped_scenario_file_validates(capsys):
    assert SHIPPED_SCENARIOS, "no shipped scenario files"
    assert main(["validate", *map(str, SHIPPED_SCENARIOS)]) == 0, capsys.readouterr().err
    named = {n for f in SHIPPED_SCENARIOS for s in load_scenarios(f).scenarios for n in s.expect.metrics}
    assert {"placement_error", "hover_max_position.0", "mean_total_thrust.fly", "walk_distance"} <= named


def test_a_misspelt_metric_is_exit_2_at_its_key_for_validate_and_test(tmp_path, capsys):
    f = _scenario(tmp_path, "{hover_max_position: {max: 0.1}, hover_max_postion: {max: 0.08}}")
    for command in ("validate", "test"):
        assert main([command, str(f)]) == 2
        captured = capsys.readouterr()
        err = captured.err.splitlines()
        assert err == [f"{f}:6:49: error: scenario 'a': unknown metric 'hover_max_postion'; did you mean "
                       "'hover_max_position'?"], captured
        assert "Traceback" not in captured.err + captured.out


@pytest.mark.parametrize("name", ["hover_max_position", "hover_max_position.0", "hover_rms_attitude.2",
                                  "mean_total_thrust.fly", "mean_total_thrust.transform",
                                  "mean_total_thrust.safe_stop", "robot_time"])
def test_known_names_and_dotted_forms_validate(tmp_path, name):
    assert len(load_scenarios(_scenario(tmp_path, f"{{{name}: {{max: 100}}}}")).scenarios) == 1


@pytest.mark.parametrize(("name", "message"), [
    ("hover_max_position.3", "'hover_max_position.3': hover_max_position is per axis (x, y, z): index it .0 to .2"),
    ("hover_max_attitude.pitch", "is per axis (roll, pitch, yaw): index it .0 to .2; did you mean "
                                 "'hover_max_attitude.1'?"),
    ("hover_max_position.0.1", "'hover_max_position.0.1': hover_max_position is per axis (x, y, z): index it .0 "
                               "to .2"),
    ("mean_total_thrust", "'mean_total_thrust' is per behaviour: name one, as 'mean_total_thrust.fly' "
                          "(this mission's behaviours: fly, safe_stop, transform)"),
    ("mean_total_thrust.walk", "'mean_total_thrust.walk': this mission has no 'walk' behaviour (it has fly, "
                               "safe_stop, transform)"),
    ("mean_total_thrust.fyl", "no 'fyl' behaviour (it has fly, safe_stop, transform); did you mean 'fly'?"),
    ("robot_time.0", "'robot_time.0': robot_time is a single number (s), it has no '.0'"),
    ("placement_error", "placement_error is put by place_on_wall, which this mission does not use"),
    ("placement_error.0", "placement_error is put by place_on_wall, which this mission does not use"),
    ("walk_sped", "unknown metric 'walk_sped'; did you mean 'walk_speed'? (put by walk, which this mission "
                  "does not use)"),
    ("robot_tme", "unknown metric 'robot_tme'; did you mean 'robot_time'?"),
    ("zzz", "unknown metric 'zzz'"),
])
def test_a_name_the_run_cannot_report_is_an_error_at_it(tmp_path, name, message):
    f = _scenario(tmp_path, f"{{hover_max_position: {{max: 1}}, {name}: {{max: 1}}}}")
    (err,) = _errors(f)
    assert err.startswith(f"{f}:6:47: error: scenario 'a': ") and err.endswith(message), err


def test_a_behaviours_metric_is_known_where_the_mission_uses_it(tmp_path):
    """Its steps, a sequence's, the mission's fallback and a step's own fallback all count."""
    from aerohumanoid.mission.metrics import metric_problem

    mission = tmp_path / "fb.yaml"
    mission.write_text("""mission: fb
steps:
  - sequence:
      name: up
      steps:
        - transform: {to: air, height: 1.0}
        - fly: {to: [0, 0, 1.0]}
    on_failure:
      - transform: {to: wheel}
      - drive: {distance: 0.5}
  - transform: {to: leg}
on_failure:
  - transform: {to: leg}
  - walk: {distance: 0.2}
""", encoding="utf-8")
    ok = "{drive_max_speed: {max: 1}, walk_distance: {min: 0}, mean_total_thrust.drive: {max: 50}}"
    assert len(load_scenarios(_scenario(tmp_path, ok, mission)).scenarios) == 1
    assert metric_problem("placement_error", load_mission(mission)) == (
        "placement_error is put by place_on_wall, which this mission does not use")
    assert metric_problem("placement_error", load_mission(MISSIONS / "place_on_wall.yaml")) is None
    assert metric_problem("mean_total_thrust.walk", load_mission(mission)) is None


@pytest.mark.parametrize("metrics", ["{'': {max: 1}}", "{'.0': {max: 1}}", "{\"a\\tb\\u0007\": {max: 1}}",
                                     "{" + "x" * 5000 + ".1: {max: 1}}", "{1: {max: 1}}", "[placement_error]",
                                     "{hover_max_position.: {max: 1}}", "{placement_error: 3}"])
def test_odd_names_are_one_line_errors_never_a_traceback(tmp_path, capsys, metrics):
    f = _scenario(tmp_path, metrics)
    assert main(["validate", str(f)]) == 2
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err and captured.err.strip()
    assert all(line.startswith(f"{f}:") and ": error: " in line for line in captured.err.splitlines())


@pytest.mark.parametrize("name", ["hover_max_position.2", "hover_rms_attitude"])
def test_a_hover_metric_needs_a_step_that_hovers(tmp_path, name):
    """The hover metrics are computed over hover segments, which only ``fly`` with ``hover`` > 0 opens: a
    mission without one never reports them, so its scenario is refused at validate, not after the run."""
    walk = _scenario(tmp_path, f"{{{name}: {{max: 1}}}}", MISSIONS / "walk.yaml")
    (err,) = _errors(walk)
    assert err.endswith(f"{name.split('.')[0]} is computed over hover segments, and no step of this mission "
                        "opens one (fly with hover > 0 does)"), err
    no_hover = tmp_path / "no_hover.yaml"
    no_hover.write_text("mission: nh\nsteps:\n  - transform: {to: air, height: 0.6}\n  - fly: {to: [0, 0, 0.6]}\n"
                        "  - transform: {to: leg}\n", encoding="utf-8")
    assert _errors(_scenario(tmp_path, f"{{{name}: {{max: 1}}}}", no_hover))
    no_hover.write_text(no_hover.read_text().replace("[0, 0, 0.6]}", "[0, 0, 0.6], hover: 1}"))
    assert len(load_scenarios(_scenario(tmp_path, f"{{{name}: {{max: 1}}}}", no_hover)).scenarios) == 1
