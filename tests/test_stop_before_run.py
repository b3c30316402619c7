"""SIGTERM and SIGHUP before the run end the command as Ctrl-C does: one line, 128 + the signal's
number, nothing written; one the process ignores stays ignored (docs/missions.md, "What a run leaves")."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest
from signal_child import signal_after

from aerohumanoid.mission.cli import main

MISSIONS = Path(__file__).parent.parent / "missions"
FIX = Path(__file__).parent / "fixtures"

def _files() -> list[str]:
    return sorted(str(p) for p in MISSIONS.glob("*.yaml"))


@pytest.mark.parametrize(("sig", "delay"), [(signal.SIGTERM, 0.0), (signal.SIGTERM, 0.05), (signal.SIGTERM, 0.2),
                                            (signal.SIGHUP, 0.05)])
def test_a_stop_signal_while_importing_parsing_or_checking_ends_the_command_with_one_line(sig, delay):
    files = _files()
    r = signal_after(sig, delay, "validate", *files)
    assert "Traceback" not in r.stderr and "KeyboardInterrupt" not in r.stderr, r.stderr
    finished = r.stdout.count(": ok (") == len(files)
    # it had finished already: exit 0, or killed as the interpreter tore down its handlers
    if not (finished and r.returncode in (0, -sig)):
        name = signal.Signals(sig).name
        assert r.returncode == 128 + sig, (r.returncode, r.stdout, r.stderr)
        assert r.stderr.strip().splitlines() == [f"mission: stopped by {name} before the run started; nothing ran"]


def test_a_hangup_the_process_ignores_stays_ignored_before_the_run():
    """``nohup mission validate ...``: the hangup changes nothing, every file is checked."""
    files = _files()
    r = signal_after(signal.SIGHUP, 0.05, "validate", *files, ignore_hup=True)
    assert r.returncode == 0, (r.returncode, r.stderr)
    assert r.stdout.count(": ok (") == len(files)


def test_sigterm_before_the_runner_starts_writes_nothing(tmp_path):
    hover = (MISSIONS / "hover.yaml").read_text()
    mission = tmp_path / "m.yaml"
    mission.write_text(hover.replace("hover: 30", "hover: 600").replace("timeout: 60", "timeout: 900"))
    codes = set()
    for delay in (0.0, 0.3):
        log, rep = tmp_path / f"l{delay}.csv", tmp_path / f"r{delay}.json"
        r = signal_after(signal.SIGTERM, delay, "run", str(mission), "--log", str(log), "--report", str(rep),
                          "--no-record")
        assert "Traceback" not in r.stderr, r.stderr
        assert r.returncode in (1, 143), r.stderr
        codes.add(r.returncode)
        if r.returncode == 143:
            said = r.stderr.strip().splitlines()[-1]
            assert said == "mission: stopped by SIGTERM before the run started; nothing ran"
            assert not log.exists() and not rep.exists()
        else:  # the runner had started: aborted, fallback run, log and report kept
            assert json.loads(rep.read_text())["outcome"] == "aborted"
    assert 143 in codes


def test_sigterm_while_checking_in_process_gives_its_handler_back(monkeypatch, capsys):
    import aerohumanoid.mission.language as language

    def stopped(*a: object, **k: object) -> None:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)

    monkeypatch.setattr(language, "load_mission", stopped)
    before = signal.getsignal(signal.SIGTERM)
    assert main(["validate", str(FIX / "valid_min.yaml")]) == 143
    assert capsys.readouterr().err == "mission: stopped by SIGTERM before the run started; nothing ran\n"
    assert signal.getsignal(signal.SIGTERM) is before


def test_sigterm_as_the_summary_is_printed_says_so_after_the_report(tmp_path, monkeypatch, capsys):
    """After the run, SIGTERM raises its KeyboardInterrupt like Ctrl-C (its default action had killed
    the process there, -15 and no word): the report is whole, and the command says what stopped it."""
    from aerohumanoid.mission.console import RunConsole

    printed = RunConsole.print
    sent: list[bool] = []

    def print_then_stop(self: RunConsole, *a: object, **k: object) -> None:
        if not sent and str(a[0]).startswith("[bold green]succeeded"):
            sent.append(True)
            os.kill(os.getpid(), signal.SIGTERM)
        printed(self, *a, **k)

    monkeypatch.setattr(RunConsole, "print", print_then_stop)
    mission = tmp_path / "m.yaml"
    mission.write_text("mission: w\nsteps:\n  - wait: {seconds: 0.2}\n")
    rep = tmp_path / "r.json"
    assert main(["run", str(mission), "--log", str(tmp_path / "l.csv"), "--report", str(rep), "--no-record"]) == 1
    assert sent
    assert "mission: error: stopped by SIGTERM" in capsys.readouterr().err
    assert json.loads(rep.read_text())["outcome"] == "succeeded"
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


NOWHERE = """\
robot: lab
flight_unit: {link: "udpout:127.0.0.1:9", heartbeat_timeout: 3.0}
servos: {driver: sitl, port: "tcp://127.0.0.1:9"}
mocap: {driver: sitl, hostname: "tcp://127.0.0.1:9", robot_body: aerohumanoid}
"""


def test_sigterm_during_the_robots_pre_flight_closes_its_links_and_arms_nothing(tmp_path, monkeypatch, capsys):
    """The pre-flight waits for the flight unit's heartbeat (3 s here, from nobody): SIGTERM there
    ends the command as before the run, with the links it had opened closed and no output written."""
    import threading

    from aerohumanoid.robot import preflight

    real = preflight.connect
    opened: list[object] = []

    def connect(*a: object, **k: object) -> object:
        timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGTERM))
        timer.start()
        t0 = time.monotonic()
        try:
            return real(*a, **k)
        finally:
            timer.cancel()  # connect failed first: no SIGTERM after main has returned (it would kill pytest)
            opened.append(time.monotonic() - t0)

    monkeypatch.setattr(preflight, "connect", connect)
    (tmp_path / "m.yaml").write_text("mission: w\nsteps:\n  - wait: {seconds: 0.2}\n")
    (tmp_path / "robot.yaml").write_text(NOWHERE)
    log, rep = tmp_path / "l.csv", tmp_path / "r.json"
    assert main(["run", str(tmp_path / "m.yaml"), "--robot", str(tmp_path / "robot.yaml"), "--log", str(log),
                 "--report", str(rep)]) == 143
    assert capsys.readouterr().err.endswith("mission: stopped by SIGTERM before the run started; nothing ran\n")
    assert opened and opened[0] < 2.0  # cut short, not the heartbeat's whole wait
    assert not log.exists() and not rep.exists()


def test_sigterm_as_the_command_returns_after_its_run_is_one_line_not_a_traceback(tmp_path, monkeypatch, capsys):
    """Between a run's end and the command's (its handlers raise KeyboardInterrupt by then) a SIGTERM
    escaped main as a traceback with exit 130."""
    from aerohumanoid.mission import cli

    command = cli._command

    def then_stopped(*a: object) -> int:
        code = command(*a)  # type: ignore[arg-type]
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(1.0)
        return code

    monkeypatch.setattr(cli, "_command", then_stopped)
    mission = tmp_path / "m.yaml"
    mission.write_text("mission: w\nsteps:\n  - wait: {seconds: 0.2}\n")
    rep = tmp_path / "r.json"
    assert main(["run", str(mission), "--log", str(tmp_path / "l.csv"), "--report", str(rep), "--no-record"]) == 1
    assert capsys.readouterr().err.endswith("mission: error: stopped by SIGTERM\n")
    assert json.loads(rep.read_text())["outcome"] == "succeeded"
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
