"""A stop signal ends `mission test` after the run it aborted, with the table and the JUnit of what
ran; SIGTERM to the command alone stops its worker processes' runs too (docs/testing.md)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
import xml.etree.ElementTree as ET
from pathlib import Path

from aerohumanoid.mission.cli import main

LONG = "mission: long\nsteps:\n  - wait: {seconds: 900}\n"
"""15 minutes of robot time: tens of seconds of wall time at any speed this machine runs it."""
THREE = ("mission: long.yaml\nscenarios:\n" + "".join(
    f"  - name: s{i}\n    faults: []\n    expect: {{outcome: succeeded}}\n" for i in range(3)))


def _files(tmp_path: Path) -> Path:
    (tmp_path / "long.yaml").write_text(LONG)
    (tmp_path / "long.test.yaml").write_text(THREE)
    return tmp_path / "long.test.yaml"


def _when_a_log_has_rows(folder: Path, then: object, timeout: float = 60.0) -> threading.Thread:
    """Call ``then()`` once a scenario's log under ``folder`` has rows (its run is on)."""

    def size(p: Path) -> int:
        try:
            return p.stat().st_size
        except FileNotFoundError:  # the command's write probe of it (mission/outputs.py), just removed
            return 0

    def watch() -> None:
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            if any(size(p) > 2000 for p in folder.glob("*.csv")):
                then()  # type: ignore[operator]
                return
            time.sleep(0.02)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


def test_sigterm_aborts_the_running_scenario_and_the_rest_do_not_run(tmp_path, capsys):
    f, out, junit = _files(tmp_path), tmp_path / "out", tmp_path / "j.xml"
    out.mkdir()
    watcher = _when_a_log_has_rows(out, lambda: os.kill(os.getpid(), signal.SIGTERM))
    t0 = time.monotonic()
    assert main(["test", str(f), "--out", str(out), "--junit", str(junit)]) == 1
    watcher.join(1.0)
    said = capsys.readouterr().out
    assert "stopped by SIGTERM after 1 of 3 scenarios; the rest do not run" in said, said
    assert "0 passed, 1 failed" in said
    cases = list(ET.parse(junit).getroot().iter("testcase"))
    assert [c.get("name") for c in cases] == ["s0"]
    assert "aborted" in (cases[0].find("failure").get("message") or "")
    assert sorted(p.name for p in out.glob("*.json")) == ["long-s0.json"]
    assert time.monotonic() - t0 < 60.0  # not the three runs' 15 minutes of robot time
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_sigterm_to_the_command_alone_stops_its_workers(tmp_path):
    f, out = _files(tmp_path), tmp_path / "out"
    out.mkdir()
    proc = subprocess.Popen([sys.executable, "-m", "aerohumanoid.mission.entry", "test", str(f), "-j", "2",
                             "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    sent: list[float] = []
    _when_a_log_has_rows(out, lambda: (proc.send_signal(signal.SIGTERM), sent.append(time.monotonic())))
    stdout, stderr = proc.communicate(timeout=120)
    assert sent, (stdout, stderr)
    assert time.monotonic() - sent[0] < 30.0, "the workers ran on after the signal"  # their grace: 10 s
    assert proc.returncode == 1, (proc.returncode, stdout, stderr)
    assert "Traceback" not in stderr, stderr
    assert "stopped by SIGTERM after 0 of 3 scenarios; the rest do not run" in stdout, stdout


def _workers_of(pid: int) -> list[int]:
    """The scenario workers (multiprocessing's spawned processes) whose parent is ``pid`` (Linux /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
                cmdline = (entry / "cmdline").read_bytes()
            except OSError:
                continue
            if int(stat.rpartition(")")[2].split()[1]) == pid and b"spawn_main" in cmdline:
                found.append(int(entry.name))
    return found


def test_a_worker_that_dies_costs_the_runs_it_took_not_the_table_or_the_junit(tmp_path):
    f, out, junit = _files(tmp_path), tmp_path / "out", tmp_path / "j.xml"
    out.mkdir()
    proc = subprocess.Popen([sys.executable, "-m", "aerohumanoid.mission.entry", "test", str(f), "-j", "2",
                             "--out", str(out), "--junit", str(junit)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    killed: list[int] = []

    def kill_one() -> None:
        if workers := _workers_of(proc.pid):
            os.kill(workers[0], signal.SIGKILL)  # as the OOM killer does
            killed.append(workers[0])

    _when_a_log_has_rows(out, kill_one)
    stdout, stderr = proc.communicate(timeout=120)
    assert killed, (stdout, stderr)
    assert proc.returncode == 1, (proc.returncode, stdout, stderr)
    assert "Traceback" not in stderr and "internal error" not in stderr, stderr
    assert "0 passed, 3 failed" in stdout, stdout
    cases = list(ET.parse(junit).getroot().iter("testcase"))
    assert len(cases) == 3
    assert all("a worker process died" in (c.find("error").get("message") or "") for c in cases)
