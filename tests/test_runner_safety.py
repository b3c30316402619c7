"""What a run does when its outputs, its process or its fallback fail: it still ends safe and says so.

Stub-robot tests for the runner's own guards, and a few end-to-end runs in PyBullet through the CLI
in a subprocess (signals, a log that cannot be written).
"""

from __future__ import annotations

import dis
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import stub_robot
from stub_robot import StubRobot
from test_runner import run, steps_of

from aerohumanoid.control.types import FlightMode, FlightSetpoint
from aerohumanoid.mission.cli import main
from aerohumanoid.mission.logwriter import LogBusy, LogWriter

SHORT_HOVER = """mission: short_hover
steps:
  - transform: {to: air, height: 0.6}
  - fly: {to: [0, 0, 0.6], hover: 6}
  - transform: {to: leg}
"""


@pytest.fixture(autouse=True)
def _reset():
    stub_robot.reset()


def test_a_log_that_cannot_be_written_stops_logging_not_the_mission(tmp_path):
    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full on this system")
    from rich.console import Console
    from stub_robot import TEST_BEHAVIORS

    from aerohumanoid.mission.compiler import compile_mission
    from aerohumanoid.mission.language import load_mission
    from aerohumanoid.mission.runner import Runner

    compiled = compile_mission(load_mission("t.yaml", text="mission: f\nsteps:\n  - wait: {seconds: 0.3}\n",
                                            behaviors=TEST_BEHAVIORS))
    robot = StubRobot()
    result = Runner(compiled, robot, log=LogWriter("/dev/full"), report_path=tmp_path / "r.json",
                    console=Console(quiet=True)).run()
    assert result.outcome == "succeeded" and robot.ticks == 31  # the whole mission ran
    assert "No space left" in (result.output_error or "")
    report = json.loads((tmp_path / "r.json").read_text())
    assert "logging stopped" in report["log_error"]


def test_a_live_runs_log_is_refused_to_another_run(tmp_path, capsys):
    log = tmp_path / "run.csv"
    holder = LogWriter(log)
    holder.write({"t": 0.0, "state": "x"})
    holder.flush()
    with pytest.raises(LogBusy):
        LogWriter(log)
    mission = tmp_path / "m.yaml"
    mission.write_text("mission: m\nsteps:\n  - wait: {seconds: 0.1}\n")
    assert main(["run", str(mission), "--log", str(log), "--report", str(tmp_path / "r.json")]) == 2
    assert "being written by another run" in capsys.readouterr().err
    assert log.read_text().startswith("t,state")  # the live run's log was not emptied
    holder.close()
    LogWriter(log).close()  # free again once the other run closed it


def test_a_failed_run_that_leaves_the_robot_on_its_feet_cuts_the_rotors(tmp_path):
    robot = StubRobot()
    robot.set_flight(FlightSetpoint(mode=FlightMode.POSE, position=np.zeros(3)))
    result, robot, out, _ = run("mission: f\non_failure: none\nsteps:\n  - script: {outcome: failed}\n",
                                tmp_path, robot)
    assert result.outcome == "failed"
    assert robot.setpoint.mode is FlightMode.OFF
    left = result.report["robot_left"]
    assert left["on_feet"] and left["rotors"] == "off" and left["rotors_cut_by_runner"]
    assert "robot left standing on its feet, rotors off" in out


def test_a_succeeded_run_keeps_what_the_mission_commanded(tmp_path):
    robot = StubRobot()
    robot.set_flight(FlightSetpoint(mode=FlightMode.POSE, position=np.zeros(3)))
    result, robot, _, _ = run("mission: s\nsteps:\n  - script: {}\n", tmp_path, robot)
    assert result.outcome == "succeeded" and robot.setpoint.mode is FlightMode.POSE
    assert result.report["robot_left"]["rotors"] == "on"


def test_pause_holds_the_step_and_its_timeout_does_not_count_paused_time(tmp_path):
    def operator(robot):
        if robot.ticks == 10:
            runner.command("pause")
        if robot.ticks == 60:
            runner.command("resume")

    robot = StubRobot(on_step=operator)
    from test_runner import make

    runner, robot, out = make("mission: p\nsteps:\n  - wait: {seconds: 0.5}\n    timeout: 0.7\n", tmp_path,
                              robot)
    result = runner.run()
    assert result.outcome == "succeeded"
    (step,) = result.report["steps"]
    assert step["end"] == pytest.approx(1.0, abs=0.011)  # 0.5 s waited + 0.5 s paused, no timeout
    (pause,) = result.report["pauses"]
    assert pause["start"] == pytest.approx(0.1, abs=0.011) and pause["end"] == pytest.approx(0.6, abs=0.011)
    assert "paused" in out.getvalue() and "resumed after 0.50 s" in out.getvalue()


def test_a_stop_signal_between_two_ticks_is_the_runs_not_an_escape(tmp_path, monkeypatch):
    """SIGTERM raised in the runner's bookkeeping between two ticks (its progress line) stops the run like
    one in a tick: the fallback runs and the report is written. It escaped the run's loop, which ended
    with no report and the CLI's bare "interrupted" (seen in CI, about 1 run in 20)."""
    from aerohumanoid.mission import runner as runner_mod

    real, sent = runner_mod.Runner._progress, []

    def progress(self, status):
        if self.backend.ticks == 20 and not sent:
            sent.append(True)
            os.kill(os.getpid(), signal.SIGTERM)  # its handler runs at the next bytecode boundary, here
        return real(self, status)

    monkeypatch.setattr(runner_mod.Runner, "_progress", progress)
    result, *_ = run("mission: a\nsteps:\n  - forever: {}\n", tmp_path, StubRobot())
    assert sent and result.outcome == "aborted"
    assert ("fallback/safe_stop", "succeeded") in steps_of(result)
    assert json.loads((tmp_path / "run.json").read_text())["outcome"] == "aborted"


def _signal_at_the_loops_jump(signum: int, after: int):
    """A tracer that raises ``signum`` once the run loop's backward jump is about to execute for the
    ``after``-th time: Python then runs the handler inside the tracer, and an exception it raises is
    raised by that instruction of the runner's loop, outside every ``try`` of the loop body."""
    from aerohumanoid.mission.runner import Runner

    code, jumps = Runner.run.__code__, [0]
    jump_ops = {op for n, op in dis.opmap.items()  # the loop's back edge (3.11: its condition's jump)
                if ("BACKWARD" in n and "NO_INTERRUPT" not in n) or n == "JUMP_ABSOLUTE"}

    def local(frame, event, arg):
        if event == "opcode" and frame.f_code.co_code[frame.f_lasti] in jump_ops:
            jumps[0] += 1
            if jumps[0] == after:
                signal.raise_signal(signum)
        return local

    def tracer(frame, event, arg):
        if frame.f_code is code:
            frame.f_trace_opcodes = True
            return local
        return None

    return tracer, jumps


@pytest.mark.parametrize("after", [1, 20])
def test_a_stop_signal_at_the_loops_own_jump_is_the_runs_not_an_escape(tmp_path, after):
    """SIGTERM handled at the run loop's own backward jump (between the end of one tick's ``try`` and
    the next) stops the run like one in a tick: the fallback runs and the report is written. It was
    the last window where a stop signal escaped the run (docs/missions.md, "Operator control")."""
    tracer, jumps = _signal_at_the_loops_jump(signal.SIGTERM, after)
    sys.settrace(tracer)
    try:
        result, *_ = run("mission: a\nsteps:\n  - forever: {}\n", tmp_path, StubRobot())
    finally:
        sys.settrace(None)
    assert jumps[0] >= after and result.outcome == "aborted"
    assert ("forever_0", "aborted") in steps_of(result)
    assert ("fallback/safe_stop", "succeeded") in steps_of(result)
    report = json.loads((tmp_path / "run.json").read_text())
    assert report["outcome"] == "aborted"
    assert any("stopped by SIGTERM" in s.get("message", "") for s in report["steps"])


def test_operator_abort_runs_the_fallback(tmp_path):
    def operator(robot):
        if robot.ticks == 5:
            runner.command("abort")

    from test_runner import make

    runner, robot, _ = make("mission: a\nsteps:\n  - forever: {}\n", tmp_path, StubRobot(on_step=operator))
    result = runner.run()
    assert result.outcome == "aborted"
    assert ("forever_0", "aborted") in steps_of(result)
    assert ("fallback/safe_stop", "succeeded") in steps_of(result)


# ---- end to end, in PyBullet, through the CLI ----------------------------------------------------


def _mission(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "short_hover.yaml"
    path.write_text(text)
    return path


def _cli(tmp_path: Path, *extra: str, text: str = SHORT_HOVER, **popen) -> subprocess.Popen[str]:
    cmd = [sys.executable, "-m", "aerohumanoid.mission.cli", "run", str(_mission(tmp_path, text)),
           "--log", str(tmp_path / "run.csv"), "--report", str(tmp_path / "run.json"), *extra]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}  # its lines reach the test as they are printed
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, **popen)


def test_a_stop_signal_as_the_report_is_written_still_prints_where_the_run_left_it(tmp_path, monkeypatch, capsys):
    """SIGTERM while the report is being written waits until it is (signals.held) and is raised after: the
    run's summary, log and report lines are still printed, then one line says the signal came as the run
    ended, exit 1. Before, the command said only "interrupted", with no word of the report it had written."""
    from aerohumanoid.mission import runner as runner_mod

    real = runner_mod.write_report

    def write_report(path, report):
        os.kill(os.getpid(), signal.SIGTERM)
        return real(path, report)

    monkeypatch.setattr(runner_mod, "write_report", write_report)
    mission = _mission(tmp_path, "mission: w\nsteps:\n  - wait: {seconds: 0.2}\n")
    report, log = tmp_path / "run.json", tmp_path / "run.csv"
    code = main(["run", str(mission), "--report", str(report), "--log", str(log), "--no-record"])
    out, err = capsys.readouterr()
    assert code == 1
    assert json.loads(report.read_text())["outcome"] == "succeeded" and log.stat().st_size > 0
    assert f"report: {report}" in out and f"log: {log}" in out, out
    assert err.strip().splitlines()[-1] == ("mission: error: interrupted as the run ended, after its log and report "
                                            "were written"), err


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_a_stop_signal_after_the_reports_handlers_are_back_is_still_the_runs(tmp_path, monkeypatch, capsys, sig):
    """A stop signal landing after held() has put the runner's handlers back, as the run's block ends,
    is raised as KeyboardInterrupt (the run's), not sent to the handler from before the run: SIGTERM's
    default action killed the process before the world was closed, and Ctrl-C went to the CLI's own."""
    from aerohumanoid.mission import runner as runner_mod
    from aerohumanoid.mission import signals

    wrote, real_write, real_raise = [], runner_mod.write_report, signals._raise_pending

    def write_report(path, report):
        wrote.append(True)
        return real_write(path, report)

    def raise_pending():  # held()'s last step, after its handlers are restored
        if wrote and len(wrote) == 1:
            wrote.append(True)
            os.kill(os.getpid(), sig)
        return real_raise()

    monkeypatch.setattr(runner_mod, "write_report", write_report)
    monkeypatch.setattr(signals, "_raise_pending", raise_pending)
    mission = _mission(tmp_path, "mission: w\nsteps:\n  - wait: {seconds: 0.2}\n")
    report = tmp_path / "run.json"
    code = main(["run", str(mission), "--report", str(report), "--log", str(tmp_path / "run.csv"), "--no-record"])
    out, err = capsys.readouterr()
    assert len(wrote) == 2 and code == 1 and f"report: {report}" in out, (out, err)
    assert err.strip().splitlines()[-1].endswith("interrupted as the run ended, after its log and report were written")


def test_sigterm_between_the_command_and_the_runner_lands_in_the_run(tmp_path, monkeypatch):
    """SIGTERM after the command has started the run but before the runner's handlers are in: held
    (signals.hold) and raised inside the run, like Ctrl-C: aborted, fallback, report. Its default action
    had killed the process there, with the old log already emptied and no report."""
    from aerohumanoid.mission.runner import Runner

    real = Runner.run

    def run(self):
        os.kill(os.getpid(), signal.SIGTERM)
        return real(self)

    monkeypatch.setattr(Runner, "run", run)
    mission = _mission(tmp_path, "mission: w\nsteps:\n  - wait: {seconds: 0.2}\n")
    report = tmp_path / "run.json"
    assert main(["run", str(mission), "--report", str(report), "--log", str(tmp_path / "run.csv"), "--no-record"]) == 1
    assert json.loads(report.read_text())["outcome"] == "aborted"
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # given back after the run


def test_a_second_stop_signal_acts_at_once_while_the_abort_itself_blocks(tmp_path):
    """The abort's own work (here an observer entering the fallback, blocked 10 s) is cut by a second
    stop signal at once, and the run ends aborted without the rest of its fallback: the gate is open
    inside the abort. Shut, the second signal had waited for the blocked call to return."""
    import threading

    from test_runner import make

    class Blocking:
        started = finished = False

        def on_state(self, t, state):
            if "fallback" in state and not self.started:
                self.started = True
                threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT)).start()
                time.sleep(10.0)  # a blocked write or link call
                self.finished = True

    def first(robot):
        if robot.ticks == 5:
            os.kill(os.getpid(), signal.SIGINT)

    blocking = Blocking()
    runner, *_ = make("mission: a\nsteps:\n  - forever: {}\n", tmp_path, StubRobot(on_step=first),
                      observers=[blocking])
    result = runner.run()
    assert blocking.started and not blocking.finished and result.outcome == "aborted"
    assert ("forever_0", "aborted") in steps_of(result)


@pytest.mark.scenario
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_and_sighup_act_like_ctrl_c_and_land(tmp_path, sig):
    proc = _cli(tmp_path, text=SHORT_HOVER.replace("hover: 6", "hover: 600"))  # it is stopped while hovering
    assert proc.stdout is not None
    for line in proc.stdout:  # wait until it hovers
        if "fly_1/hover" in line:
            break
    time.sleep(0.3)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err
    # it once (1 run in ~50) exited 1 with no report: say what it printed if that happens again
    assert (tmp_path / "run.json").exists(), f"no report; stdout ends {out[-2000:]!r}; stderr {err[-2000:]!r}"
    report = json.loads((tmp_path / "run.json").read_text())
    assert report["outcome"] == "aborted"
    names = [(s["name"], s["outcome"]) for s in report["steps"]]
    assert ("fly_1", "aborted") in names and ("fallback/safe_stop", "succeeded") in names
    assert f"stopped by {signal.Signals(sig).name}" in {s["message"] for s in report["steps"]}
    left = report["robot_left"]
    assert left["on_feet"] and left["rotors"] == "off" and left["position"][2] < 0.35
    assert "Traceback" not in err


@pytest.mark.scenario
def test_a_log_too_large_for_the_file_limit_does_not_skip_the_landing(tmp_path):
    def small_files() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (60_000, 60_000))

    proc = _cli(tmp_path, preexec_fn=small_files)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 1, err
    assert "File too large" in out + err
    report = json.loads((tmp_path / "run.json").read_text())
    assert report["outcome"] == "succeeded"  # the mission went on to its landing
    assert [s["name"] for s in report["steps"]][-1] == "transform_2"
    assert report["robot_left"]["on_feet"] and report["robot_left"]["rotors"] == "off"
    assert "logging stopped" in report["log_error"]
    assert os.path.getsize(tmp_path / "run.csv") <= 60_000


def test_a_stop_signal_while_a_failure_is_handled_still_records_every_step(tmp_path, monkeypatch):
    """The backend breaks (the run fails) and a stop signal lands while the steps are being exited:
    the rest are not exited, but each is still in the report, aborted by the signal, and the run ends
    failed with its report."""
    from stub_robot import Forever

    def broken(robot):
        if robot.ticks == 5:
            raise RuntimeError("link lost")

    def finish_interrupted(self, ctx, outcome):
        os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(Forever, "on_exit", finish_interrupted, raising=False)
    text = "mission: s\non_failure: none\nsteps:\n  - sequence:\n      name: seq\n      steps:\n        - forever: {}\n"
    result, *_ = run(text, tmp_path, StubRobot(on_step=broken))
    assert result.outcome == "failed" and "link lost" in result.report["error"]
    assert ("seq", "aborted") in steps_of(result), steps_of(result)
    seq = next(s for s in result.report["steps"] if s["name"] == "seq")
    assert seq["message"] == "stopped by SIGTERM"
