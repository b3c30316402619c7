"""The runner on a scripted stub robot: robot-time timeouts, retries, routing, fallback, Ctrl-C,
outcome checks, exceptions, log and report."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math

import numpy as np
import pytest
import stub_robot
from rich.console import Console
from stub_robot import TEST_BEHAVIORS, StubRobot

from aerohumanoid.behaviors.base import Outcome
from aerohumanoid.control.types import Mode
from aerohumanoid.mission import runner as runner_mod
from aerohumanoid.mission.backend import LOG_COLUMNS, Backend
from aerohumanoid.mission.compiler import compile_mission
from aerohumanoid.mission.errors import MissionInvalid
from aerohumanoid.mission.language import load_mission
from aerohumanoid.mission.logwriter import FLUSH_ROWS
from aerohumanoid.mission.runner import Runner


@pytest.fixture(autouse=True)
def _reset():
    stub_robot.reset()


def make(text: str, tmp_path, robot: StubRobot | None = None, **kw):
    compiled = compile_mission(load_mission("t.yaml", text=text, behaviors=TEST_BEHAVIORS))
    robot = robot or StubRobot()
    out = io.StringIO()
    r = Runner(compiled, robot, log_path=tmp_path / "run.csv", report_path=tmp_path / "run.json",
               console=Console(file=out, width=200), **kw)
    return r, robot, out


def run(text: str, tmp_path, robot: StubRobot | None = None, **kw):
    r, robot, out = make(text, tmp_path, robot, **kw)
    result = r.run()
    return result, robot, out.getvalue(), r


def steps_of(result) -> list[tuple[str, str]]:
    return [(s["name"], s["outcome"]) for s in result.report["steps"]]


def log_rows(tmp_path) -> list[dict[str, str]]:
    with open(tmp_path / "run.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_stub_is_a_backend():
    assert isinstance(StubRobot(), Backend)


def test_timeout_is_robot_time_not_wall_clock(tmp_path, monkeypatch):
    wall = iter(range(0, 10**9, 3600))  # every wall-clock reading an hour later
    monkeypatch.setattr(runner_mod.time, "monotonic", lambda: float(next(wall)))
    result, robot, _, _ = run("mission: t\non_failure: none\nsteps:\n  - forever: {}\n    timeout: 2\n", tmp_path)
    ((name, outcome),) = steps_of(result)
    assert (name, outcome) == ("forever_0", "timeout")
    step = result.report["steps"][0]
    assert step["start"] == 0.0 and step["end"] == pytest.approx(2.0, abs=1e-9)
    assert result.outcome == "failed"
    assert robot.ticks == 201  # 200 ticks of the behaviour, then the tick that ends it
    assert result.report["robot_time"] == pytest.approx(2.01)


def test_wait_runs_for_its_robot_time(tmp_path):
    result, _, _, _ = run("mission: w\nsteps:\n  - wait: {seconds: 0.5}\n", tmp_path)
    assert result.outcome == "succeeded"
    assert result.report["steps"][0]["end"] == pytest.approx(0.5, abs=1e-9)  # 50 ticks waited from t = 0


def test_retries_count_and_fresh_instances(tmp_path):
    text = "mission: r\nsteps:\n  - script: {ticks: 2, fail_times: 2}\n    retry: 2\n"
    result, _, _, _ = run(text, tmp_path)
    assert result.outcome == "succeeded"
    assert [(s["outcome"], s["attempt"]) for s in result.report["steps"]] == [
        ("failed", 1), ("failed", 2), ("succeeded", 3)]
    assert result.report["steps"][0]["message"] == "scripted failure 1"
    stub_robot.reset()
    result, _, _, _ = run(text.replace("retry: 2", "retry: 1"), tmp_path)
    assert result.outcome == "failed"
    assert steps_of(result)[:2] == [("script_0", "failed"), ("script_0", "failed")]
    assert ("fallback/safe_stop", "succeeded") in steps_of(result)


def test_on_routing_jumps_to_named_sibling(tmp_path):
    text = ("mission: o\nsteps:\n  - script: {outcome: failed}\n    on: {failed: recover}\n"
            "  - script: {ticks: 3}\n    name: skipped\n  - name: recover\n    script: {ticks: 4}\n")
    result, _, _, _ = run(text, tmp_path)
    assert result.outcome == "succeeded"
    assert steps_of(result) == [("script_0", "failed"), ("recover", "succeeded")]


def test_keyword_targets(tmp_path):
    text = ("mission: k\non_failure: none\nsteps:\n  - script: {}\n    on: {succeeded: succeed}\n"
            "  - script: {ticks: 3}\n")
    result, _, _, _ = run(text, tmp_path)
    assert result.outcome == "succeeded" and len(result.report["steps"]) == 1
    result, _, _, _ = run(text.replace("succeed}", "abort}"), tmp_path)
    assert result.outcome == "aborted"


def test_fallback_runs_on_failure_and_mission_ends_failed(tmp_path):
    text = "mission: f\nsteps:\n  - script: {outcome: failed}\n  - script: {ticks: 2}\n"
    result, _, out, _ = run(text, tmp_path)
    assert result.outcome == "failed"
    assert steps_of(result) == [("script_0", "failed"), ("fallback", "succeeded"),
                                ("fallback/safe_stop", "succeeded")]
    assert any(r["state"].startswith("fallback/") for r in log_rows(tmp_path))
    assert "fallback/safe_stop" in out


def test_fallback_list_and_none(tmp_path):
    text = ("mission: f\non_failure:\n  - script: {ticks: 2}\n    name: cleanup\nsteps:\n"
            "  - script: {outcome: failed}\n")
    result, _, _, _ = run(text, tmp_path)
    assert result.outcome == "failed" and ("fallback/cleanup", "succeeded") in steps_of(result)
    result, _, _, _ = run(text.replace("on_failure:\n  - script: {ticks: 2}\n    name: cleanup\n",
                                       "on_failure: none\n"), tmp_path)
    assert result.outcome == "failed" and steps_of(result) == [("script_0", "failed")]


def test_safe_stop_lands_with_transform_when_airborne(tmp_path, monkeypatch):
    from aerohumanoid.behaviors import safe

    made = []

    class FakeTransform(safe.Transform):
        def on_enter(self, ctx):
            made.append(self.args.to)
            self.n = 0

        def tick(self, ctx):
            self.n += 1
            if self.n == 2:
                self.set_phase("move")
            if self.n == 5:
                ctx.robot.set_mode(Mode.LEG)
                return Outcome.SUCCEEDED
            return None

    monkeypatch.setattr(safe, "Transform", FakeTransform)
    robot = StubRobot(mode=Mode.AIR)
    result, robot, _, _ = run("mission: s\nsteps:\n  - script: {outcome: failed}\n", tmp_path, robot)
    assert made == ["leg"] and robot.mode is Mode.LEG
    assert ("fallback/safe_stop", "succeeded") in steps_of(result)
    assert "fallback/safe_stop/move" in {r["state"] for r in log_rows(tmp_path)}
    made.clear()
    run("mission: s\nsteps:\n  - script: {outcome: failed}\n", tmp_path, StubRobot(mode=Mode.LEG))
    assert made == []  # on the feet already: nothing to do


def test_ctrl_c_aborts_runs_fallback_and_writes_log_and_report(tmp_path):
    text = ("mission: c\nsteps:\n  - script: {ticks: 3, interrupt: true}\n  - script: {ticks: 2}\n"
            "    name: never\n")
    result, _, out, _ = run(text, tmp_path)
    assert result.outcome == "aborted"
    assert steps_of(result)[0] == ("script_0", "aborted")
    assert result.report["steps"][0]["message"] == "interrupted (Ctrl-C)"
    assert ("fallback/safe_stop", "succeeded") in steps_of(result)
    assert "never" not in [n for n, _ in steps_of(result)]
    report = json.loads((tmp_path / "run.json").read_text())
    assert report["outcome"] == "aborted"
    assert len(log_rows(tmp_path)) >= 3
    assert "interrupted: running the fallback" in out


def test_second_ctrl_c_skips_the_rest_of_the_fallback(tmp_path):
    text = ("mission: c\non_failure:\n  - script: {ticks: 2, interrupt: true}\n    name: first\n"
            "  - script: {ticks: 2}\n    name: second\nsteps:\n  - script: {ticks: 2, interrupt: true}\n")
    result, _, _, _ = run(text, tmp_path)
    assert result.outcome == "aborted"
    names = [n for n, _ in steps_of(result)]
    assert "fallback/first" in names and "fallback/second" not in names


def test_ctrl_c_in_backend_step_also_aborts(tmp_path):
    def interrupt_at_5(robot):
        if robot.ticks == 5:
            raise KeyboardInterrupt

    result, _, _, _ = run("mission: c\nsteps:\n  - forever: {}\n", tmp_path, StubRobot(on_step=interrupt_at_5))
    assert result.outcome == "aborted"
    assert (tmp_path / "run.json").exists()


@pytest.mark.parametrize("outcome", ["timeout", "weird"])
def test_undeclared_outcome_is_rejected(tmp_path, outcome):
    result, _, _, _ = run(f"mission: u\nsteps:\n  - script: {{outcome: {outcome}}}\n", tmp_path)
    step = result.report["steps"][0]
    assert step["outcome"] == "failed"
    assert "which it does not declare" in step["message"]
    assert result.outcome == "failed"


def test_declared_outcomes_attribute_narrows_what_is_allowed(tmp_path, monkeypatch):
    monkeypatch.setattr(stub_robot.Script, "outcomes", frozenset({Outcome.SUCCEEDED}), raising=False)
    result, _, _, _ = run("mission: u\nsteps:\n  - script: {outcome: aborted}\n", tmp_path)
    assert result.report["steps"][0]["outcome"] == "failed"
    assert "(succeeded)" in result.report["steps"][0]["message"]


@pytest.mark.parametrize("where,piece", [("enter", "RuntimeError in script: boom in enter"),
                                         ("tick", "ValueError in script: boom in tick"),
                                         ("exit", "RuntimeError in on_exit: boom in exit")])
def test_exception_in_behaviour_fails_the_step_not_the_program(tmp_path, where, piece):
    result, _, out, _ = run(f"mission: e\nsteps:\n  - script: {{ticks: 2, raise_in: {where}}}\n", tmp_path)
    step = result.report["steps"][0]
    assert step["outcome"] == "failed" and piece in step["message"]
    assert result.outcome == "failed"
    assert ("fallback/safe_stop", "succeeded") in steps_of(result)
    assert "Traceback" not in out
    assert (tmp_path / "run.json").exists() and (tmp_path / "run.csv").exists()


def test_backend_error_ends_the_run_with_log_and_report(tmp_path):
    def broken(robot):
        if robot.ticks == 3:
            raise RuntimeError("physics exploded")

    result, _, _, _ = run("mission: b\nsteps:\n  - forever: {}\n", tmp_path, StubRobot(on_step=broken))
    assert result.outcome == "failed"
    assert "physics exploded" in result.report["error"]
    assert json.loads((tmp_path / "run.json").read_text())["outcome"] == "failed"


class ArmingStub(StubRobot):
    """A backend that arms (as the robot's does): its clock has run since it was made, and starts
    again at 0 when ``begin`` arms it."""

    def __init__(self, events: list[str], refuse: str | None = None) -> None:
        super().__init__(on_step=lambda robot: events.append("tick"))
        self.events, self.refuse = events, refuse
        self.time = 7.5

    def begin(self) -> str:
        self.events.append("begin")
        if self.refuse:
            raise RuntimeError(self.refuse)
        self.time = 0.0
        return "armed"


def _setups(monkeypatch, events: list[str], fail: bool = False) -> None:
    def setup(self, ctx) -> None:
        events.append("setup")
        if fail:
            raise RuntimeError("no design")

    monkeypatch.setattr(stub_robot.Script, "setup", setup)


TWO_SCRIPTS = "mission: a\nsteps:\n  - script: {ticks: 3}\n  - script: {ticks: 2}\n"


def test_a_backend_that_arms_is_armed_after_every_setup_and_before_the_first_tick(tmp_path, monkeypatch):
    events: list[str] = []
    _setups(monkeypatch, events)
    result, robot, out, _ = run(TWO_SCRIPTS, tmp_path, ArmingStub(events))
    assert result.outcome == "succeeded"
    assert events[:4] == ["setup", "setup", "begin", "tick"]
    assert stub_robot.Script.entries  # the steps ran, after it
    assert {"t": 0.0, "message": "armed"} in result.report["messages"] and "armed" in out
    # robot time counts from the arming: the 7.5 s the clock had run before are not the run's
    assert result.report["robot_time"] == pytest.approx(robot.ticks * robot.params.control.dt)


def test_a_setup_that_fails_never_arms_the_robot(tmp_path, monkeypatch):
    events: list[str] = []
    _setups(monkeypatch, events, fail=True)
    result, robot, _, _ = run(TWO_SCRIPTS, tmp_path, ArmingStub(events))
    assert events == ["setup"] and robot.ticks == 0
    assert result.outcome == "failed"
    assert result.report["error"] == "cannot start: RuntimeError in the setup of script_0: no design"
    assert json.loads((tmp_path / "run.json").read_text())["outcome"] == "failed"


def test_a_robot_that_refuses_to_arm_ends_the_run_before_anything_moves(tmp_path, monkeypatch):
    events: list[str] = []
    _setups(monkeypatch, events)
    robot = ArmingStub(events, refuse="flight unit: arming refused (no motion-capture pose)")
    result, robot, out, _ = run(TWO_SCRIPTS, tmp_path, robot)
    assert events == ["setup", "setup", "begin"] and robot.ticks == 0 and not stub_robot.Script.entries
    assert result.outcome == "failed"
    assert result.report["error"] == "cannot start: RuntimeError: flight unit: arming refused (no motion-capture pose)"
    assert "Traceback" not in out  # the CLI prints the error (mission/cli.py)
    assert (tmp_path / "run.json").exists() and (tmp_path / "run.csv").exists()


def test_sequence_timeout_stops_children_and_sequence_retry_reenters(tmp_path):
    text = ("mission: s\non_failure: none\nsteps:\n  - sequence:\n      name: seq\n      steps:\n"
            "        - script: {ticks: 3}\n        - forever: {}\n    timeout: 0.5\n    retry: 1\n")
    result, _, out, _ = run(text, tmp_path)
    assert result.outcome == "failed"
    seq = [s for s in result.report["steps"] if s["name"] == "seq"]
    assert [(s["outcome"], s["attempt"]) for s in seq] == [("timeout", 1), ("timeout", 2)]
    assert seq[0]["end"] == pytest.approx(0.5) and seq[1]["end"] == pytest.approx(1.0)
    inner = [s for s in result.report["steps"] if s["name"] == "seq/forever_1"]
    assert [s["outcome"] for s in inner] == ["aborted", "aborted"]
    assert inner[0]["message"].startswith("stopped: seq timed out")
    assert len([s for s in result.report["steps"] if s["name"] == "seq/script_0"]) == 2
    assert "retry 1/1 of seq" in out


def test_nested_sequence_outcome_bubbles_up(tmp_path):
    text = ("mission: n\nsteps:\n  - sequence:\n      name: a\n      steps:\n        - sequence:\n"
            "            name: b\n            steps:\n              - script: {ticks: 2}\n"
            "  - script: {ticks: 2}\n    name: after\n")
    result, _, _, _ = run(text, tmp_path)
    assert result.outcome == "succeeded"
    assert [n for n, _ in steps_of(result)] == ["a", "a/b", "a/b/script_0", "after"]


def test_phases_are_mirrored_and_states_printed_with_robot_time(tmp_path):
    result, _, out, r = run("mission: p\nsteps:\n  - script: {ticks: 4}\n", tmp_path)
    states = [row["state"] for row in log_rows(tmp_path)]
    assert states[0] == "script_0/first" and "script_0/second" in states and states[-1] == "succeeded"
    assert "[    0.00 s] script_0/first" in out
    assert "[    0.01 s] script_0/second" in out
    assert r.model.state == "succeeded"


def test_log_columns_rows_and_flushing(tmp_path):
    seen_rows = []

    def peek(robot):
        if robot.ticks == 25:  # the log is readable while the run goes on, FLUSH_ROWS rows at a time
            with open(tmp_path / "run.csv") as f:
                seen_rows.append(len(f.read().splitlines()))

    result, robot, _, _ = run("mission: l\nsteps:\n  - wait: {seconds: 0.3}\n", tmp_path, StubRobot(on_step=peek))
    with open(tmp_path / "run.csv", newline="") as f:
        header = next(csv.reader(f))
    assert header == [*LOG_COLUMNS, "extra_signal"]
    rows = log_rows(tmp_path)
    assert len(rows) == robot.ticks
    assert float(rows[0]["t"]) == pytest.approx(0.01) and rows[0]["mode"] == "leg"
    assert FLUSH_ROWS == 10
    assert seen_rows == [21]  # the header and the first 20 of the 24 rows written before this tick's row


def test_report_fields(tmp_path):
    result, _, _, _ = run("mission: rep\nsteps:\n  - script: {ticks: 3}\n", tmp_path)
    report = json.loads((tmp_path / "run.json").read_text())
    for key in ("mission", "outcome", "robot_time", "wall_time", "real_time_factor", "steps", "metrics"):
        assert key in report
    assert report["mission"] == "rep" and report["outcome"] == "succeeded"
    assert report["robot_time"] == pytest.approx(0.03)  # 3 ticks
    assert set(report["steps"][0]) >= {"name", "behavior", "start", "end", "outcome", "message"}
    assert report["steps"][0]["behavior"] == "script"


def test_metrics_hover_and_thrust(tmp_path):
    robot = StubRobot()
    robot.position = np.array([0.01, -0.02, 0.3])
    robot.desired = np.array([0.0, 0.0, 0.3])
    text = ("mission: m\nsteps:\n  - script: {ticks: 20, hover: true, thrust: 10.0}\n"
            "  - script: {ticks: 10, thrust: 5.0}\n    name: other\n")
    result, _, _, _ = run(text, tmp_path, robot)
    m = result.report["metrics"]
    assert m["hover_rms_position"] == pytest.approx([0.01, 0.02, 0.0])
    assert m["hover_max_position"] == pytest.approx([0.01, 0.02, 0.0])
    assert m["hover_rms_attitude"] == pytest.approx([0.0, 0.0, 0.0])
    assert m["mean_total_thrust"]["script"] == pytest.approx(30.0, rel=0.2)


def test_metrics_recorder_wraps_angles_and_generic_metrics():
    from aerohumanoid.mission.metrics import MetricsRecorder

    rec = MetricsRecorder()
    rec.segment = "hover"
    row = {c: 0.0 for c in LOG_COLUMNS if c not in ("state", "mode")}
    row.update(yaw=math.pi - 0.01, yaw_des=-math.pi + 0.01)
    rec.add_row(row)
    rec.segment = None
    rec.add_row({**row, "yaw_des": 3.0})  # outside hover: not counted
    rec.put("placement_error", 0.02)
    rec.put_max("drive_max_speed", 0.3)
    rec.put_max("drive_max_speed", 0.2)
    for v in (3.0, 4.0):
        rec.sample("contact_rms_error", v)
    rec.sample("walk_speed", 0.002, reduce="mean")
    rec.sample("walk_speed", 0.004)
    s = rec.summary()
    assert s["hover_rms_attitude"][2] == pytest.approx(0.02)
    assert s["placement_error"] == 0.02 and s["drive_max_speed"] == 0.3
    assert s["contact_rms_error"] == pytest.approx(math.sqrt(12.5))
    assert s["walk_speed"] == pytest.approx(0.003)


def test_unimplemented_behaviour_is_refused_before_moving(tmp_path, pending_behavior):
    compiled = compile_mission(load_mission("w.yaml", text="mission: w\nsteps:\n  - wait: {seconds: 1}\n"
                                            "  - hop: {height: 0.1}\n"))
    robot = StubRobot()
    with pytest.raises(MissionInvalid) as ei:
        Runner(compiled, robot)
    (e,) = ei.value.errors
    assert (e.line, e.col) == (4, 5)
    assert str(e) == "w.yaml:4:5: error: behaviour 'hop' is not implemented yet (a future issue)"
    assert robot.ticks == 0 and robot.setpoints == []


def test_realtime_paces_to_the_wall_clock(tmp_path, monkeypatch):
    sleeps = []
    monkeypatch.setattr(runner_mod.time, "sleep", lambda s: sleeps.append(s))
    monkeypatch.setattr(runner_mod.time, "monotonic", lambda: 0.0)
    run("mission: rt\nsteps:\n  - wait: {seconds: 0.05}\n", tmp_path, realtime=True)
    # 5 ticks waited, the sixth ends the step; each is paced to its robot time
    assert len(sleeps) == 6 and sleeps[-1] == pytest.approx(0.06)


def test_a_signal_the_process_ignores_stays_ignored_during_the_run(tmp_path):
    """``nohup`` ignores SIGHUP and a sweep's worker Ctrl-C (its parent stops the sweep): the run leaves
    them so, and still makes SIGTERM stop it like Ctrl-C."""
    import signal

    seen = []
    robot = StubRobot(on_step=lambda r: seen.append(
        (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGHUP), signal.getsignal(signal.SIGTERM))))
    old = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGHUP)}
    try:
        result, _, _, _ = run("mission: w\nsteps:\n  - wait: {seconds: 0.05}\n", tmp_path, robot)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN  # and given back so
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    assert result.outcome == "succeeded" and seen
    assert all(i is signal.SIG_IGN and h is signal.SIG_IGN and callable(t) for i, h, t in seen), seen


def test_a_fallback_that_starts_past_its_first_phase_is_said_in_the_phase_it_starts_in(tmp_path):
    """On the feet with the rotors on, ``safe_stop`` begins at ``stand_down``: the console and the observers
    see that phase, never its first (``prepare``, which the machine passes through at the same instant
    and which never runs), and the state line comes before what the fallback's start says."""
    from aerohumanoid.control.types import FlightMode, FlightSetpoint

    class States:
        def __init__(self) -> None:
            self.seen: list[str] = []

        def on_state(self, t: float, state: str) -> None:
            self.seen.append(state)

    def rotors_on(robot: StubRobot) -> None:
        robot.setpoint = FlightSetpoint(FlightMode.POSE)

    states = States()
    result, _, out, _ = run("mission: t\nsteps:\n  - script: {ticks: 3, outcome: failed}\n", tmp_path,
                            StubRobot(on_step=rotors_on), observers=[states])
    assert "fallback/safe_stop/stand_down" in states.seen, states.seen
    assert not any(s.startswith("fallback/safe_stop/prepare") for s in states.seen), states.seen
    assert "safe_stop/prepare" not in out, out
    lines = out.splitlines()
    said = next(i for i, line in enumerate(lines) if "fallback/safe_stop/stand_down" in line)
    assert "safe stop: on the feet with the rotors on" in lines[said + 1], out
    assert result.report["steps"][-1]["name"] == "fallback/safe_stop"


@pytest.mark.parametrize("flicker", [False, True])
def test_safe_stops_stand_down_ends_only_on_a_stance_that_held(tmp_path, flicker):
    """``safe_stop``'s stand-down judges the stance as ``transform`` does (HeldJudge): done once the heel
    sensors have read standing for STAND_HOLD s on end, not on one good tick; a foot that goes light every
    0.5 s keeps it from ever holding, and it fails at the window's end saying so."""
    from aerohumanoid.behaviors.transform_common import CHECK_WINDOW, STAND_CHECK, STAND_HOLD, UNLOAD_TIME
    from aerohumanoid.control.types import FlightMode, FlightSetpoint

    class Rocking(StubRobot):
        def state(self):
            s = super().state()
            return dataclasses.replace(s, foot_forces=(0.0, 10.0)) if flicker and self.ticks % 50 == 0 else s

    robot = Rocking(on_step=lambda r: setattr(r, "setpoint", r.setpoint if r.ticks > 3
                                              else FlightSetpoint(FlightMode.POSE)))
    result, _, _, _ = run("mission: t\nsteps:\n  - script: {ticks: 3, outcome: failed}\n", tmp_path, robot)
    (stop,) = [s for s in result.report["steps"] if s["name"] == "fallback/safe_stop"]
    took = robot.time - 3 * robot.params.control.dt
    if flicker:
        assert stop["outcome"] == "failed" and "not standing on both feet" in stop["message"], stop
        assert took > UNLOAD_TIME + STAND_CHECK + CHECK_WINDOW
    else:
        assert stop["outcome"] == "succeeded", stop
        assert took == pytest.approx(UNLOAD_TIME + STAND_CHECK + STAND_HOLD, abs=0.03)


def test_a_stop_signal_that_comes_while_deferred_is_raised_when_the_last_block_resumes():
    """During a run (stop_signals), signals.defer() keeps a SIGTERM back: nothing is raised inside the block,
    even a nested one, and the outermost resume() raises it (the runner's tick and the record's pipe use
    it). It works whatever thread the OS hands the signal to: the handler runs in the main thread."""
    import os
    import signal

    from aerohumanoid.mission.signals import defer, resume, stop_signals, taken

    with stop_signals():
        defer()
        defer()
        os.kill(os.getpid(), signal.SIGTERM)
        sum(range(10000))  # bytecodes enough for the handler to have run
        resume()  # the inner block: still held
        with pytest.raises(KeyboardInterrupt) as e:
            resume()
        assert taken(e.value) == "stopped by SIGTERM"


def test_a_stop_signal_that_comes_while_the_gate_is_shut_waits_for_check_or_the_end_of_held():
    """signals.GATE shut (the runner's loop, between its ``try`` blocks) keeps a SIGTERM for the next
    check(); one still kept when the run's outputs are written (held) is raised after them."""
    import os
    import signal

    from aerohumanoid.mission.signals import GATE, check, held, stop_signals, taken

    with stop_signals(gated=True):
        assert GATE.shut
        os.kill(os.getpid(), signal.SIGTERM)
        sum(range(10000))  # bytecodes enough for the handler to have run: nothing raised
        GATE.shut = False
        with pytest.raises(KeyboardInterrupt) as e:
            check()
        assert taken(e.value) == "stopped by SIGTERM"
        GATE.shut = True
        os.kill(os.getpid(), signal.SIGTERM)
        sum(range(10000))
        wrote = []
        with pytest.raises(KeyboardInterrupt), held():
            wrote.append(True)  # the block runs to its end first
        assert wrote
    assert not GATE.shut  # open again once the run's handlers are gone


def test_a_stop_signal_kept_as_the_run_ends_is_raised_as_the_blocks_end():
    """A SIGHUP kept by the shut gate as the run's block ends, which nothing acted on, is raised as
    KeyboardInterrupt as the block ends, once the handlers from before the run are back (not sent to
    them: SIGTERM's default action would kill the process before the world is closed). One raised
    inside the block is not raised twice."""
    import os
    import signal

    from aerohumanoid.mission.signals import GATE, stop_signals, taken

    got: list[int] = []
    before = signal.signal(signal.SIGHUP, lambda signum, frame: got.append(signum))
    try:
        with pytest.raises(KeyboardInterrupt) as e, stop_signals(gated=True) as gate:
            assert gate is GATE and gate.shut
            os.kill(os.getpid(), signal.SIGHUP)
            sum(range(10000))  # the runner's handler has run: kept, not raised
        assert taken(e.value) == "stopped by SIGHUP" and not got and not GATE.shut
        with pytest.raises(KeyboardInterrupt), stop_signals():
            os.kill(os.getpid(), signal.SIGHUP)
            sum(range(10000))
        sum(range(10000))
        assert not got
    finally:
        signal.signal(signal.SIGHUP, before)


def test_a_run_in_another_thread_sets_a_gate_of_its_own():
    """Off the main thread stop_signals installs nothing and yields a gate nothing reads: a run there
    never opens or shuts the main thread's (signals.GATE)."""
    import threading

    from aerohumanoid.mission.signals import GATE, stop_signals

    gates = []

    def run() -> None:
        with stop_signals(gated=True) as gate:
            gate.shut = False
            gates.append(gate)

    with stop_signals(gated=True):
        thread = threading.Thread(target=run)
        thread.start()
        thread.join()
        assert gates and gates[0] is not GATE and GATE.shut
