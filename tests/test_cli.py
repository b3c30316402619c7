"""The ``mission`` command: exit codes, messages without tracebacks, outputs."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import stub_robot
from lost_signal import LostInterrupt
from signal_child import signal_after
from stub_robot import StubRobot

import aerohumanoid.worlds
from aerohumanoid.mission.cli import main

FIX = Path(__file__).parent / "fixtures"


@pytest.fixture
def stub_world(monkeypatch):
    """``mission run`` builds a StubRobot instead of a PyBullet world; returns the calls made."""
    calls = []

    def create(world, world_params, params, seed=0, gui=False, camera=None):
        robot = StubRobot(params)
        calls.append({"world": world, "world_params": world_params, "params": params, "seed": seed,
                      "gui": gui, "camera": camera, "robot": robot})
        return robot

    monkeypatch.setattr(aerohumanoid.worlds, "create", create)
    stub_robot.reset()
    return calls


def write(tmp_path: Path, text: str, name: str = "m.yaml") -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


WAIT = "mission: waiter\nparams: {s: 0.2}\nsteps:\n  - wait: {seconds: '${s}'}\n"


def test_validate_exit_codes_and_messages(capsys):
    assert main(["validate", str(FIX / "valid_full.yaml"), str(FIX / "valid_min.yaml")]) == 0
    out = capsys.readouterr().out
    assert "valid_full.yaml: ok" in out and "valid_min.yaml: ok" in out
    assert main(["validate", str(FIX / "valid_min.yaml"), str(FIX / "many_errors.yaml")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 12
    assert err[0] == f"{FIX / 'many_errors.yaml'}:1:10: error: bad mission name 'Bad-Name': use " \
                     "[a-z][a-z0-9_]* (lower case, digits, '_'), at most 64 characters"
    assert all(": error: " in line for line in err)


def test_validate_notes_unimplemented_and_missing_file(capsys, tmp_path, pending_behavior):
    assert main(["validate", str(FIX / "valid_unimplemented.yaml")]) == 0
    assert "4:5: note: behaviour 'hop' is not implemented yet" in capsys.readouterr().out
    assert main(["validate", str(tmp_path / "missing.yaml")]) == 2
    assert "cannot read the file" in capsys.readouterr().err


def test_validate_via_the_console_script():
    exe = shutil.which("mission")
    cmd = [exe] if exe else [sys.executable, "-m", "aerohumanoid.mission.cli"]
    ok = subprocess.run([*cmd, "validate", str(FIX / "valid_min.yaml")], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    bad = subprocess.run([*cmd, "validate", str(FIX / "python_tag.yaml")], capture_output=True, text=True)
    assert bad.returncode == 2
    assert "python_tag.yaml:3:11: error: tag '!!python/object/apply:os.system'" in bad.stderr
    assert "Traceback" not in bad.stderr


def test_run_succeeds_with_default_paths(tmp_path, monkeypatch, capsys, stub_world):
    monkeypatch.chdir(tmp_path)
    assert main(["run", write(tmp_path, WAIT), "--seed", "7"]) == 0
    out = capsys.readouterr().out
    reports = list((tmp_path / "runs").glob("waiter-*.json"))
    logs = list((tmp_path / "runs").glob("waiter-*.csv"))
    assert len(reports) == 1 and len(logs) == 1
    assert f"report: runs/{reports[0].name}" in out and f"log: runs/{logs[0].name}" in out
    assert "[    0.00 s] wait_0" in out and "succeeded" in out
    assert json.loads(reports[0].read_text())["outcome"] == "succeeded"
    (call,) = stub_world
    assert call["world"] == "flat" and call["seed"] == 7 and call["gui"] is False
    assert call["robot"].closed


def test_run_set_report_and_log_paths(tmp_path, capsys, stub_world):
    rep, log = tmp_path / "out" / "r.json", tmp_path / "out" / "l.csv"
    assert main(["run", write(tmp_path, WAIT), "--set", "s=0.5", "--report", str(rep), "--log", str(log)]) == 0
    report = json.loads(rep.read_text())
    assert report["params"] == {"s": 0.5}
    assert report["steps"][0]["end"] == pytest.approx(0.5)
    assert log.read_text().startswith("t,state,mode,")


def test_run_refuses_unwritable_report_or_log_before_creating_the_world(tmp_path, capsys, stub_world):
    mission = write(tmp_path, WAIT)
    assert main(["run", mission, "--report", str(tmp_path)]) == 2
    assert "it is a directory" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["run", mission, "--log", str(blocker / "l.csv")]) == 2
    assert "a folder on its path is a file" in capsys.readouterr().err
    assert stub_world == []


def test_run_failed_and_aborted_exit_1(tmp_path, capsys, stub_world, monkeypatch):
    failing = "mission: f\nsteps:\n  - wait: {seconds: 1}\n    timeout: 0.1\n"
    code = main(["run", write(tmp_path, failing), "--report", str(tmp_path / "r.json"),
                 "--log", str(tmp_path / "l.csv")])
    assert code == 1
    assert json.loads((tmp_path / "r.json").read_text())["outcome"] == "failed"

    def interrupt(robot):
        if robot.ticks == 3:
            raise KeyboardInterrupt

    monkeypatch.setattr(StubRobot, "step", _step_then(interrupt))
    code = main(["run", write(tmp_path, WAIT), "--report", str(tmp_path / "a.json"),
                 "--log", str(tmp_path / "a.csv")])
    assert code == 1
    assert json.loads((tmp_path / "a.json").read_text())["outcome"] == "aborted"
    assert "aborted" in capsys.readouterr().out


def _step_then(hook):
    original = StubRobot.step

    def step(self):
        original(self)
        hook(self)

    return step


def test_run_refuses_invalid_and_unimplemented_before_creating_the_world(tmp_path, capsys, stub_world,
                                                                         pending_behavior):
    assert main(["run", str(FIX / "many_errors.yaml")]) == 2
    assert main(["run", str(FIX / "valid_unimplemented.yaml")]) == 2
    err = capsys.readouterr().err
    assert f"{FIX / 'valid_unimplemented.yaml'}:4:5: error: behaviour 'hop' is not implemented yet" in err
    assert stub_world == []
    assert main(["run", write(tmp_path, WAIT), "--set", "nope"]) == 2
    assert main(["run", write(tmp_path, WAIT), "--set", "x=1"]) == 2
    assert "no parameter 'x'" in capsys.readouterr().err


def test_run_reports_a_world_that_cannot_be_created(tmp_path, capsys, monkeypatch):
    def create(*a, **k):
        raise RuntimeError("no display")

    monkeypatch.setattr(aerohumanoid.worlds, "create", create)
    assert main(["run", write(tmp_path, WAIT)]) == 1
    err = capsys.readouterr().err
    assert "cannot create world 'flat': RuntimeError: no display" in err and "Traceback" not in err


def test_graph_formats(tmp_path, capsys, monkeypatch):
    assert main(["graph", str(FIX / "valid_full.yaml")]) == 0
    mmd = capsys.readouterr().out
    assert mmd.splitlines()[3] == "stateDiagram-v2"
    assert "state patrol {" in mmd and "patrol__fly_0 --> patrol__rest : succeeded" in mmd
    assert "state patrol__fly_0 {" in mmd  # phases nested
    assert main(["graph", str(FIX / "valid_full.yaml"), "-o", str(tmp_path / "g.dot")]) == 0
    dot = (tmp_path / "g.dot").read_text()
    assert dot.startswith('digraph "full_demo"') and 'subgraph "cluster_patrol"' in dot
    assert main(["graph", str(FIX / "valid_full.yaml"), "-o", str(tmp_path / "g.mmd")]) == 0
    assert (tmp_path / "g.mmd").read_text() == mmd
    monkeypatch.setattr(shutil, "which", lambda name: None)
    assert main(["graph", str(FIX / "valid_full.yaml"), "-o", str(tmp_path / "g.svg")]) == 2
    assert "needs Graphviz's 'dot' on PATH" in capsys.readouterr().err
    assert main(["graph", str(FIX / "valid_full.yaml"), "-o", str(tmp_path / "g.txt")]) == 2
    assert "unknown diagram format '.txt'" in capsys.readouterr().err
    assert main(["graph", str(FIX / "modes.yaml")]) == 2


@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz not installed")
def test_graph_svg_with_graphviz(tmp_path):
    assert main(["graph", str(FIX / "valid_full.yaml"), "-o", str(tmp_path / "g.svg")]) == 0
    assert "<svg" in (tmp_path / "g.svg").read_text()


def test_behaviors_lists_args_units_needs_and_pending(capsys, pending_behavior):
    assert main(["behaviors"]) == 0
    out = capsys.readouterr().out
    assert "fly\n" in out and "needs: mode air" in out
    assert "speed: number [m/s], default 0.3" in out
    assert "phases: travel → settle → hover" in out
    assert "phases: prepare → move → settle\n    ends: failed | succeeded | timeout\n" in out  # transform's on: keys
    assert "hop   [not implemented yet]" in out
    assert "to: air|leg|wheel, required" in out


def test_schema_is_json_with_a_branch_per_behaviour(capsys):
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    step = schema["$defs"]["step"]
    keys = set(step["propertyNames"]["enum"])
    assert {"fly", "transform", "wait", "sequence", "name", "timeout", "retry", "on"} <= keys
    assert schema["required"] == ["mission", "steps"]
    fly = next(b for b in step["allOf"] if b["if"] == {"required": ["fly"]})
    assert fly["then"]["additionalProperties"] is False
    assert schema["$defs"]["args_fly"]["required"] == ["to"]


def test_plot_writes_png_and_refuses_bad_logs(tmp_path, capsys, stub_world):
    log = tmp_path / "l.csv"
    assert main(["run", write(tmp_path, WAIT), "--log", str(log), "--report", str(tmp_path / "r.json")]) == 0
    assert main(["plot", str(log), "-o", str(tmp_path / "p.png")]) == 0
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"
    capsys.readouterr()
    assert main(["plot", str(tmp_path / "missing.csv")]) == 2
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    assert main(["plot", str(tmp_path / "bad.csv")]) == 2
    assert "missing columns" in capsys.readouterr().err
    lines = log.read_text().splitlines()
    (tmp_path / "nan.csv").write_text(lines[0] + "\n" + lines[1].replace(",leg,", ",leg,oops", 1) + "\n")
    assert main(["plot", str(tmp_path / "nan.csv")]) == 2
    assert "column 'x': not a number" in capsys.readouterr().err
    (tmp_path / "empty.csv").write_text("")
    assert main(["plot", str(tmp_path / "empty.csv")]) == 2


def test_usage_errors_exit_2(capsys):
    assert main([]) == 2
    assert main(["frobnicate"]) == 2
    assert main(["run"]) == 2
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "design" in out and "detect" in out


def test_validate_refuses_devices_and_directories(tmp_path, capsys):
    assert main(["validate", "/dev/zero", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("not a regular file") == 2


# ---- Ctrl-C before the run: exit 130, one line, no traceback -----------------------------------

def _interrupt_after(delay: float, *argv: str) -> subprocess.CompletedProcess:
    """Start the console script's module, wait until it is imported, Ctrl-C it ``delay`` s later."""
    return signal_after(signal.SIGINT, delay, *argv)


@pytest.mark.parametrize("delay", [0.0, 0.02, 0.05, 0.1, 0.2, 0.35])
def test_ctrl_c_while_importing_parsing_or_checking_exits_130_quietly(delay):
    files = sorted(str(p) for p in (Path(__file__).parent.parent / "missions").glob("*.yaml"))
    r = _interrupt_after(delay, "validate", *files)
    assert "Traceback" not in r.stderr and "KeyboardInterrupt" not in r.stderr, r.stderr
    finished = r.stdout.count(": ok (") == len(files)
    # it had finished already: exit 0, or killed by the SIGINT as the interpreter tore down (Python
    # resets its handlers to the default there), with every file checked and said
    if not (finished and r.returncode in (0, -signal.SIGINT)):
        assert r.returncode == 130, (r.returncode, r.stdout, r.stderr)
        assert r.stderr.strip().splitlines() == ["mission: interrupted before the run started; nothing ran"]


def test_ctrl_c_before_the_runner_starts_writes_nothing_and_after_it_aborts(tmp_path):
    hover = (Path(__file__).parent.parent / "missions" / "hover.yaml").read_text()
    mission = write(tmp_path, hover.replace("hover: 30", "hover: 600").replace("timeout: 60", "timeout: 900"))
    # still hovering 4 s in, however fast the run (the step's own timeout of 60 s ended it at ~4 s at ×20)
    codes = set()
    for delay in (0.0, 0.3, 4.0):
        log, rep = tmp_path / f"l{delay}.csv", tmp_path / f"r{delay}.json"
        r = _interrupt_after(delay, "run", mission, "--log", str(log), "--report", str(rep))
        assert "Traceback" not in r.stderr, r.stderr
        assert r.returncode in (1, 130), r.stderr
        codes.add(r.returncode)
        if r.returncode == 130:
            assert not log.exists() and not rep.exists()
        else:  # the runner had started: the mission is aborted and its fallback run, log and report kept
            assert json.loads(rep.read_text())["outcome"] == "aborted"
    assert 130 in codes


def test_ctrl_c_as_the_runner_takes_over_still_aborts_with_a_report(tmp_path, stub_world, monkeypatch):
    """A Ctrl-C between the CLI handing Ctrl-C to the runner and the runner's own handling of it
    (CI once hit that gap) is held back and lands inside the run: aborted, fallback, report."""
    import os
    import signal

    from aerohumanoid.mission.runner import Runner

    run = Runner.run

    def interrupted_run(self: Runner) -> object:
        os.kill(os.getpid(), signal.SIGINT)
        return run(self)

    monkeypatch.setattr(Runner, "run", interrupted_run)
    rep = tmp_path / "r.json"
    assert main(["run", write(tmp_path, WAIT), "--log", str(tmp_path / "l.csv"), "--report", str(rep)]) == 1
    assert json.loads(rep.read_text())["outcome"] == "aborted"


def test_ctrl_c_while_checking_in_process(tmp_path, capsys, monkeypatch):
    import os
    import signal
    import time

    import aerohumanoid.mission.language as language

    def interrupted(*a, **k):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(5)

    monkeypatch.setattr(language, "load_mission", interrupted)
    before = signal.getsignal(signal.SIGINT)  # SIG_IGN under `pytest &` in a script: bash ignores it there
    assert main(["validate", str(FIX / "valid_min.yaml")]) == 130
    assert capsys.readouterr().err == "mission: interrupted before the run started; nothing ran\n"
    assert signal.getsignal(signal.SIGINT) is before  # given back


def test_a_ctrl_c_the_interpreter_loses_still_stops_the_command_quietly(tmp_path, capsys, monkeypatch, stub_world):
    import aerohumanoid.mission.language as language

    load = language.load_mission

    def loses_an_interrupt(*a, **k):
        LostInterrupt()
        return load(*a, **k)

    monkeypatch.setattr(language, "load_mission", loses_an_interrupt)
    assert main(["validate", str(FIX / "valid_min.yaml")]) == 130
    assert capsys.readouterr().err == "mission: interrupted before the run started; nothing ran\n"
    log, rep = tmp_path / "l.csv", tmp_path / "r.json"
    assert main(["run", write(tmp_path, WAIT), "--log", str(log), "--report", str(rep)]) == 130  # not run
    assert capsys.readouterr().err == "mission: interrupted before the run started; nothing ran\n"
    assert not log.exists() and not rep.exists()
    assert [c["robot"].closed for c in stub_world] == [True]  # the world it had built is closed
    monkeypatch.setattr(language, "load_mission", load)
    assert main(["run", write(tmp_path, WAIT), "--log", str(log), "--report", str(rep)]) == 0  # the next one runs


def test_a_ctrl_c_python_loses_during_the_run_still_aborts_it(tmp_path, capsys, monkeypatch, stub_world):
    """The runner raises a lost Ctrl-C again at its next tick: aborted, fallback, report, no traceback."""
    from aerohumanoid.behaviors.wait import Wait

    tick = Wait.tick

    def loses_an_interrupt(self, ctx):
        if abs(self.elapsed - 0.5) < 1e-6:
            LostInterrupt()
        return tick(self, ctx)

    monkeypatch.setattr(Wait, "tick", loses_an_interrupt)
    rep = tmp_path / "r.json"
    assert main(["run", write(tmp_path, WAIT), "--set", "s=3", "--log", str(tmp_path / "l.csv"),
                 "--report", str(rep)]) == 1
    r = json.loads(rep.read_text())
    assert r["outcome"] == "aborted" and r["steps"][0]["message"] == "interrupted (Ctrl-C)", r
    assert r["robot_time"] < 1.0  # stopped at once, not after the 3 s wait
    err = capsys.readouterr().err
    assert "Traceback" not in err and "Exception ignored" not in err, err


# ---- outputs never destroy inputs, and are probed before the world is built ---------------------


@pytest.mark.parametrize("how", ["same", "symlink", "hardlink", "relative"])
def test_an_output_that_is_the_mission_file_is_refused(tmp_path, capsys, stub_world, monkeypatch, how):
    mission = Path(write(tmp_path, WAIT))
    before = mission.read_text()
    out = {"same": mission, "symlink": tmp_path / "link.yaml", "hardlink": tmp_path / "hard.yaml",
           "relative": Path("sub/../m.yaml")}[how]
    if how == "symlink":
        out.symlink_to(mission)
    elif how == "hardlink":
        out.hardlink_to(mission)
    monkeypatch.chdir(tmp_path)
    for option in ("--log", "--report"):
        (tmp_path / "sub").mkdir(exist_ok=True)
        assert main(["run", str(mission), option, str(out)]) == 2
        assert "is the mission file" in capsys.readouterr().err
    assert mission.read_text() == before and stub_world == []


def test_log_and_report_on_one_file_and_empty_paths_are_refused(tmp_path, capsys, stub_world):
    mission = write(tmp_path, WAIT)
    same = str(tmp_path / "x.out")
    assert main(["run", mission, "--log", same, "--report", same]) == 2
    assert "are the same file" in capsys.readouterr().err
    (tmp_path / "d").mkdir()
    (tmp_path / "alias").symlink_to(tmp_path / "d")
    assert main(["run", mission, "--log", str(tmp_path / "d/o"), "--report", str(tmp_path / "alias/o")]) == 2
    assert "are the same file" in capsys.readouterr().err
    for option in ("--log", "--report"):
        assert main(["run", mission, option, ""]) == 2
        assert f"{option}: the path is empty" in capsys.readouterr().err
    assert stub_world == [] and not (tmp_path / "x.out").exists()


@pytest.mark.parametrize("path", ["/dev/full", "/dev/null", "/proc/x.json", "/sys/x.csv", "/proc/self/status"])
def test_unwritable_devices_and_pseudo_files_are_refused_before_the_world(tmp_path, capsys, stub_world, path):
    if not Path(path).parent.exists():
        pytest.skip(f"no {Path(path).parent} here")
    mission = write(tmp_path, WAIT)
    for option in ("--log", "--report"):
        assert main(["run", mission, option, path]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"mission: error: cannot write {option} {path}: ") and err.count("\n") == 1
    assert stub_world == []


def test_the_probe_leaves_nothing_behind_and_keeps_an_existing_output(tmp_path, capsys, stub_world):
    from aerohumanoid.mission.outputs import probe

    assert probe(tmp_path / "new" / "x.csv") is None and list((tmp_path / "new").iterdir()) == []
    old = tmp_path / "old.csv"
    old.write_text("keep")
    assert probe(old) is None and old.read_text() == "keep"
    old.chmod(0o444)
    import os

    if os.geteuid() != 0:  # root may write anything
        assert probe(old) == "Permission denied"
    assert "File name too long" in (probe(tmp_path / ("n" * 300 + ".csv")) or "")


def test_plot_and_graph_outputs_never_overwrite_their_input(tmp_path, capsys, stub_world):
    log = tmp_path / "l.csv"
    assert main(["run", write(tmp_path, WAIT), "--log", str(log), "--report", str(tmp_path / "r.json")]) == 0
    text = log.read_text()
    assert main(["plot", str(log), "-o", str(log)]) == 2
    trick = log.rename(tmp_path / "l.png")  # -o l: matplotlib writes l.png, the log
    assert main(["plot", str(trick), "-o", str(tmp_path / "l")]) == 2 and trick.read_text() == text
    trick.rename(log)
    assert main(["plot", "/dev/zero"]) == 2
    assert "not a regular file" in capsys.readouterr().err
    assert log.read_text() == text
    mission = write(tmp_path, WAIT, "g.mmd")
    assert main(["graph", mission, "-o", mission]) == 2
    assert "is the mission file" in capsys.readouterr().err


def test_plot_refuses_a_log_without_line_ends(tmp_path, capsys):
    (tmp_path / "one.csv").write_text("t," * 200_000)
    assert main(["plot", str(tmp_path / "one.csv")]) == 2
    assert "a line longer than" in capsys.readouterr().err


def test_ctrl_c_that_an_import_turns_into_an_import_error_still_exits_130(capsys, monkeypatch):
    """numpy's C import turns the interrupt raised inside it into an ImportError (seen in a clean run)."""
    import os
    import signal
    import time

    import aerohumanoid.mission.language as language

    def import_interrupted(*a, **k):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)
        except BaseException as e:  # as PyCapsule_Import does
            raise ImportError('PyCapsule_Import could not import module "datetime"') from e

    monkeypatch.setattr(language, "load_mission", import_interrupted)
    assert main(["validate", str(FIX / "valid_min.yaml")]) == 130
    assert capsys.readouterr().err == "mission: interrupted before the run started; nothing ran\n"


# ---- start-up: only the command being run has its module imported --------------------------


def _commands(parser):
    """{name: its help line} and {name: its own help text} of a ``mission`` parser."""
    import argparse

    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return ({a.dest: a.help for a in sub._choices_actions},
            {name: p.format_help() for name, p in sub.choices.items()})


def test_every_command_is_listed_and_defined_as_its_module_defines_it(monkeypatch):
    """The help lines cli.EXTERNAL gives for commands it does not import are the modules' own, and
    a parser built for one command defines that command exactly as the full parser does."""
    from aerohumanoid.mission import cli

    monkeypatch.setenv("COLUMNS", "100")
    full = cli.build_parser()
    lines, texts = _commands(full)
    assert {name: help for name, _, help in cli.EXTERNAL} == {n: lines[n] for n, _, _ in cli.EXTERNAL}
    assert cli.build_parser(None, only=True).format_help() == full.format_help()
    for name in texts:
        one = cli.build_parser(name, only=True)
        assert one.format_help() == full.format_help()
        assert _commands(one)[1][name] == texts[name]


_IMPORTED = ("import json, sys\nfrom aerohumanoid.mission.cli import main\nrc = main(sys.argv[1:])\n"
             "print(json.dumps([rc, sorted(sys.modules)]))\n")
HEAVY = {"scipy.optimize", "matplotlib", "ray", "pymavlink", "mcap", "websockets", "pyarrow"}


def _imported(tmp_path, *argv):
    """(exit code, modules imported) of ``mission ARGV`` in a fresh interpreter."""
    r = subprocess.run([sys.executable, "-c", _IMPORTED, *argv], capture_output=True, text=True, cwd=tmp_path,
                       timeout=120)
    rc, modules = json.loads(r.stdout.splitlines()[-1])
    return rc, set(modules)


def test_help_and_validate_import_no_command_module(tmp_path):
    rc, modules = _imported(tmp_path, "--help")
    assert rc == 0
    assert not modules & (HEAVY | {"numpy", "pydantic", "yaml", "cv2", "pybullet", "foxglove", "rich"})
    assert not [m for m in modules if m.startswith("aerohumanoid.") and m.endswith("_cli")]
    rc, modules = _imported(tmp_path, "validate", str(FIX / "valid_min.yaml"))
    assert rc == 0
    assert not modules & (HEAVY | {"pybullet", "foxglove", "aerohumanoid.mission.runner"})
    assert not [m for m in modules if m.startswith("aerohumanoid.") and m.endswith("_cli")]


def test_run_imports_only_what_the_run_uses(tmp_path):
    """A real (short) run in PyBullet: no other command's module, no optimiser, plotting, cluster or
    device library (the clutch design comes from the disk cache: computing it takes scipy.optimize),
    nor the Foxglove SDK: the record it writes is its own process's work."""
    from aerohumanoid.control.clutch import cached_clutch_design
    from aerohumanoid.control.model import build_model
    from aerohumanoid.control.params import load_robot_params

    cached_clutch_design(build_model(load_robot_params()))  # in the session's cache (conftest.py)
    rc, modules = _imported(tmp_path, "run", write(tmp_path, WAIT), "--log", str(tmp_path / "w.csv"))
    assert rc == 0
    assert "pybullet" in modules and "aerohumanoid.control.design" not in modules
    assert not modules & (HEAVY | {"foxglove", "aerohumanoid.mission.record"})
    assert (tmp_path / "w.mcap").stat().st_size > 0
    assert not [m for m in modules if m.startswith("aerohumanoid.") and m.endswith("_cli")]


def test_a_parser_of_the_clis_own_commands_is_built_once_and_parses_each_call_afresh(tmp_path, capsys):
    """``build_parser`` keeps the parsers that import no other command's module (the fuzzers call
    ``main`` a thousand times); the one parser then parses every call on its own: nothing of one call's
    arguments is left in the next."""
    from aerohumanoid.mission import cli

    assert cli.build_parser("validate", only=True) is cli.build_parser("validate", only=True)
    assert cli.build_parser("run", only=True) is cli.build_parser("run", only=True)
    assert cli.build_parser("sitl", only=True) is not cli.build_parser("sitl", only=True)  # imports robot_cli
    assert cli.build_parser() is not cli.build_parser()
    bad = write(tmp_path, "mission: x\nsteps: [{hop: {}}]\n", "bad.yaml")
    assert main(["validate", str(FIX / "valid_min.yaml"), bad]) == 2
    capsys.readouterr()
    assert main(["validate", str(FIX / "valid_min.yaml")]) == 0
    out = capsys.readouterr()
    assert out.out.count(": ok (") == 1 and "bad.yaml" not in out.out + out.err
    run = cli.build_parser("run", only=True)
    first = run.parse_args(["run", "a.yaml", "--set", "x=1", "--seed", "3"])
    second = run.parse_args(["run", "b.yaml"])
    assert (first.file, first.set, first.seed) == ("a.yaml", ["x=1"], 3)
    assert (second.file, second.set, second.seed) == ("b.yaml", None, None)  # None: 0, unless --replay gives it


def test_a_command_whose_module_cannot_be_imported_says_so(monkeypatch, capsys):
    from aerohumanoid.mission import cli

    monkeypatch.setattr(cli, "EXTERNAL", (*cli.EXTERNAL, ("nosuch", "aerohumanoid.no_such_module", "a command")))
    assert main(["--help"]) == 0
    assert "a command" in capsys.readouterr().out  # listed, not imported
    assert main(["nosuch"]) == 2
    assert "'nosuch' is unavailable: No module named 'aerohumanoid.no_such_module'" in capsys.readouterr().err
    import importlib
    import signal

    import_module = importlib.import_module

    def interrupted_import(name: str, *a: object) -> object:
        if name != "aerohumanoid.no_such_module":
            return import_module(name, *a)
        try:  # Ctrl-C while an extension module loads: it raises ImportError instead (numpy does)
            cli._interrupted(signal.SIGINT, None)
        except cli._Interrupted:
            raise ImportError("interrupted") from None

    monkeypatch.setattr(importlib, "import_module", interrupted_import)
    assert main(["nosuch"]) == 130
    assert capsys.readouterr().err == "mission: interrupted before the run started; nothing ran\n"
