"""A stop signal ends `mission test` after the run it aborted, with the table and the JUnit of what
ran; SIGTERM to the command alone stops its worker processes' runs too (docs/testing.md)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest

from aerohumanoid.mission.cli import main
from aerohumanoid.mission.scenario_pool import WORKER_GRACE

LONG = "mission: long\nsteps:\n  - wait: {seconds: 900}\n"
"""15 minutes of robot time: tens of seconds of wall time at any speed this machine runs it."""
THREE = ("mission: long.yaml\nscenarios:\n" + "".join(
    f"  - name: s{i}\n    faults: []\n    expect: {{outcome: succeeded}}\n" for i in range(3)))


def _files(tmp_path: Path) -> Path:
    (tmp_path / "long.yaml").write_text(LONG)
    (tmp_path / "long.test.yaml").write_text(THREE)
    return tmp_path / "long.test.yaml"


def _size(p: Path) -> int:
    try:
        return p.stat().st_size
    except FileNotFoundError:  # the command's write probe of it (mission/outputs.py), just removed
        return 0


def _when_a_log_has_rows(folder: Path, then: object, timeout: float = 120.0, logs: int = 1) -> threading.Thread:
    """Call ``then()`` once ``logs`` scenarios' logs under ``folder`` have rows (their runs are on)."""

    def watch() -> None:
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            if sum(_size(p) > 2000 for p in folder.glob("*.csv")) >= logs:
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


SHORT = "mission: short\nsteps:\n  - wait: {seconds: 1}\n"
ONE = "mission: short.yaml\nscenarios:\n  - name: s0\n    faults: []\n    expect: {outcome: succeeded}\n"


@pytest.fixture
def command():
    """Start `mission test ARGS` in a session of its own; what a failed test leaves running is killed
    (its workers, in groups of their own, end with it: PR_SET_PDEATHSIG)."""
    procs: list[subprocess.Popen] = []

    def start(*argv: str, stdout: Any = subprocess.PIPE) -> subprocess.Popen:
        proc = subprocess.Popen([sys.executable, "-m", "aerohumanoid.mission.entry", "test", *argv],
                                stdout=stdout, stderr=subprocess.PIPE, text=True, start_new_session=True)
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()


def _aborted_with_its_fallback(report: Path) -> None:
    steps = [(st["name"], st["outcome"], st.get("message", "")) for st in json.loads(report.read_text())["steps"]]
    assert steps[0][1:] == ("aborted", "stopped by SIGTERM"), steps
    fallback = [st for st in steps if st[0].startswith("fallback")]
    assert fallback and all(outcome == "succeeded" for _, outcome, _ in fallback), steps  # not cut by a second


@pytest.mark.parametrize("to", ["the command alone", "its process group"])
def test_sigterm_stops_the_workers_runs_once_each_with_their_fallbacks(tmp_path, command, to):
    """A CI job's timeout signals the command, or its whole group: either way each running scenario gets
    one SIGTERM (two had cut its fallback), and the command ends as soon as they have."""
    f, out = _files(tmp_path), tmp_path / "out"
    out.mkdir()
    proc = command(str(f), "-j", "2", "--out", str(out))
    sent: list[float] = []

    def stop() -> None:
        (proc.send_signal if to == "the command alone" else lambda s: os.killpg(proc.pid, s))(signal.SIGTERM)
        sent.append(time.monotonic())

    _when_a_log_has_rows(out, stop, logs=2)  # both workers in their runs
    stdout, stderr = proc.communicate(timeout=120)
    assert sent, (stdout, stderr)
    took = time.monotonic() - sent[0]
    assert took < WORKER_GRACE - 2.0, (f"killed at their grace, not stopped ({took:.1f} s)", stdout, stderr,
                                       {p.name: [(st["name"], st["outcome"], st.get("message")) for st in
                                                 json.loads(p.read_text())["steps"]] for p in out.glob("*.json")},
                                       sorted(p.name for p in out.iterdir()))
    assert proc.returncode == 1, (proc.returncode, stdout, stderr)
    assert "Traceback" not in stderr, stderr
    assert "stopped by SIGTERM after 0 of 3 scenarios; the rest do not run" in stdout, stdout
    assert sorted(p.name for p in out.glob("*.json")) == ["long-s0.json", "long-s1.json"]  # s2 never started
    for report in out.glob("*.json"):
        _aborted_with_its_fallback(report)


def test_an_idle_worker_takes_the_signal_as_its_end_not_the_pools(tmp_path, command):
    """One worker has finished its scenario and waits for work when SIGTERM comes: it had died of it and
    broken the pool, whose own SIGTERM to the other worker then cut that one's fallback."""
    _files(tmp_path)
    (tmp_path / "short.yaml").write_text(SHORT)
    (tmp_path / "short.test.yaml").write_text(ONE)
    out = tmp_path / "out"
    out.mkdir()
    said = tmp_path / "stdout.txt"
    with open(said, "w") as to:
        proc = command(str(tmp_path / "short.test.yaml"), str(tmp_path / "long.test.yaml"), "-j", "2", "--out",
                       str(out), stdout=to)
    sent: list[float] = []

    def stop() -> None:
        while "pass" not in said.read_text():  # the short one is done: its worker waits for work
            time.sleep(0.02)
        time.sleep(0.3)
        proc.send_signal(signal.SIGTERM)
        sent.append(time.monotonic())

    threading.Thread(target=stop, daemon=True).start()
    _, stderr = proc.communicate(timeout=120)
    stdout = said.read_text()
    assert sent, (stdout, stderr)
    assert time.monotonic() - sent[0] < WORKER_GRACE - 2.0, "a worker was killed at its grace"
    assert proc.returncode == 1 and "Traceback" not in stderr, (proc.returncode, stderr)
    assert "pass" in stdout and "stopped by SIGTERM after 1 of 4 scenarios" in stdout, stdout
    _aborted_with_its_fallback(out / "long-s0.json")


def test_a_second_signal_during_the_stop_does_not_hang_the_command(tmp_path, command):
    f, out = _files(tmp_path), tmp_path / "out"
    out.mkdir()
    proc = command(str(f), "-j", "2", "--out", str(out))

    def twice() -> None:
        proc.send_signal(signal.SIGTERM)
        time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)

    _when_a_log_has_rows(out, twice)
    stdout, stderr = proc.communicate(timeout=60)
    # exit 1; or, the second signal coming once the command had said all, its default action (-15)
    assert proc.returncode in (1, -signal.SIGTERM) and "Traceback" not in stderr, (proc.returncode, stdout, stderr)
    assert "stopped by SIGTERM after 0 of 3 scenarios" in stdout and "0 passed, 0 failed" in stdout, stdout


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


def test_a_worker_that_dies_costs_the_runs_it_took_not_the_table_or_the_junit(tmp_path, command):
    f, out, junit = _files(tmp_path), tmp_path / "out", tmp_path / "j.xml"
    out.mkdir()
    proc = command(str(f), "-j", "2", "--out", str(out), "--junit", str(junit))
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
