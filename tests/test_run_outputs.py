"""What `mission run` does to files already at its output paths: a run that never starts (refused by
the robot, a busy --live port) leaves an earlier run's log, record and report as they were; one that
starts replaces them whole; and no output may be one of its inputs (the robot file, the replayed
report) (docs/missions.md, "What a run leaves")."""

from __future__ import annotations

import json
import socket
from pathlib import Path

import pytest

from aerohumanoid.mission.cli import main

WAIT = "mission: waiter\nsteps:\n  - wait: {seconds: 0.2}\n"
NOWHERE = """\
robot: lab
flight_unit: {link: "udpout:127.0.0.1:9", heartbeat_timeout: 0.3}
servos: {driver: sitl, port: "tcp://127.0.0.1:9"}
mocap: {driver: sitl, hostname: "tcp://127.0.0.1:9", robot_body: aerohumanoid}
"""
EARLIER = {"log.csv": b"t,state\n0.0,an earlier run\n" * 200, "log.mcap": b"an earlier record",
           "report.json": b'{"outcome": "an earlier run"}'}


def _earlier(tmp_path: Path) -> dict[str, Path]:
    paths = {}
    for name, data in EARLIER.items():
        (tmp_path / name).write_bytes(data)
        paths[name] = tmp_path / name
    return paths


def _outputs(tmp_path: Path) -> list[str]:
    return ["--log", str(tmp_path / "log.csv"), "--report", str(tmp_path / "report.json")]


def _as_before(paths: dict[str, Path]) -> None:
    for name, path in paths.items():
        assert path.read_bytes() == EARLIER[name], f"{name} was changed by a run that never started"


@pytest.fixture
def mission(tmp_path: Path) -> str:
    (tmp_path / "m.yaml").write_text(WAIT)
    return str(tmp_path / "m.yaml")


def test_a_run_the_robot_refuses_leaves_the_earlier_outputs_as_they_were(tmp_path, mission, capsys):
    (tmp_path / "robot.yaml").write_text(NOWHERE)
    paths = _earlier(tmp_path)
    assert main(["run", mission, "--robot", str(tmp_path / "robot.yaml"), *_outputs(tmp_path)]) == 2
    assert "pre-flight checks failed, nothing armed" in capsys.readouterr().err
    _as_before(paths)


def test_a_busy_live_port_leaves_the_earlier_outputs_as_they_were(tmp_path, mission, capsys):
    paths = _earlier(tmp_path)
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert main(["run", mission, "--live", "--live-port", str(port), *_outputs(tmp_path)]) == 2
    assert f"cannot serve --live on port {port}" in capsys.readouterr().err
    _as_before(paths)


def test_a_run_that_starts_replaces_the_earlier_outputs_whole(tmp_path, mission):
    _earlier(tmp_path)
    assert main(["run", mission, *_outputs(tmp_path)]) == 0
    log = (tmp_path / "log.csv").read_text()
    assert "an earlier run" not in log and log.startswith("t,") and len(log.splitlines()) > 10
    assert json.loads((tmp_path / "report.json").read_text())["outcome"] == "succeeded"
    assert (tmp_path / "log.mcap").read_bytes()[:8] == b"\x89MCAP0\r\n"


def test_no_output_may_be_the_robot_file_or_the_replayed_report(tmp_path, mission, capsys):
    robot = tmp_path / "robot.yaml"
    robot.write_text(NOWHERE)
    assert main(["run", mission, "--robot", str(robot), "--log", str(robot), "--report", str(tmp_path / "r.json"),
                 "--no-record"]) == 2
    assert "the robot file" in capsys.readouterr().err and robot.read_text() == NOWHERE
    assert main(["run", mission, "--no-record", *_outputs(tmp_path)]) == 0
    report = tmp_path / "report.json"
    kept = report.read_bytes()
    for option in ("--log", "--report"):
        out = {"--log": str(tmp_path / "l2.csv"), "--report": str(tmp_path / "r2.json"), option: str(report)}
        assert main(["run", "--replay", str(report), "--no-record", *(x for kv in out.items() for x in kv)]) == 2
        assert "the replayed report" in capsys.readouterr().err and report.read_bytes() == kept


@pytest.mark.parametrize("stdout", ["closed pipe", "/dev/full"])
def test_a_console_nobody_can_read_silences_the_console_not_the_run(tmp_path, mission, stdout):
    """``mission run … | head -1``: the reader goes away after a line. rich's own console exits the
    process there (the robot mid-mission, no report); the run must go on to its end and report."""
    import os
    import subprocess
    import sys

    (tmp_path / "m.yaml").write_text(WAIT.replace("0.2", "1.0"))
    cmd = [sys.executable, "-m", "aerohumanoid.mission.entry", "run", mission, *_outputs(tmp_path), "--no-record"]
    if stdout == "/dev/full":
        with open("/dev/full", "w") as full:
            rc = subprocess.run(cmd, stdout=full, stderr=subprocess.PIPE, timeout=120).returncode
    else:
        read, write = os.pipe()
        os.close(read)  # nobody reads: the first line written breaks the pipe
        try:
            rc = subprocess.run(cmd, stdout=write, stderr=subprocess.PIPE, timeout=120).returncode
        finally:
            os.close(write)
    assert rc == 0
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["outcome"] == "succeeded" and report["robot_time"] == pytest.approx(1.0, abs=0.05)
    assert len((tmp_path / "log.csv").read_text().splitlines()) > 90


def test_mission_test_with_nobody_reading_still_runs_its_scenarios_and_writes_junit(tmp_path, mission):
    import os
    import subprocess
    import sys

    scen = tmp_path / "m.test.yaml"
    scen.write_text("mission: m.yaml\nscenarios:\n  - name: a\n    faults: []\n    expect: {outcome: succeeded}\n")
    read, write = os.pipe()
    os.close(read)
    try:
        rc = subprocess.run([sys.executable, "-m", "aerohumanoid.mission.entry", "test", str(scen), "--junit",
                             str(tmp_path / "j.xml")], stdout=write, stderr=subprocess.PIPE, timeout=120).returncode
    finally:
        os.close(write)
    assert rc == 0 and 'failures="0"' in (tmp_path / "j.xml").read_text()


@pytest.mark.parametrize(("extra", "message"), [
    (["--record", ""], "--record: the path is empty"),
    (["--record", "x.mcap", "--no-record"], "--record and --no-record: give one"),
])
def test_a_record_option_that_says_nothing_or_two_things_is_refused(tmp_path, mission, capsys, extra, message):
    assert main(["run", mission, *_outputs(tmp_path), *extra]) == 2
    assert message in capsys.readouterr().err and not (tmp_path / "log.csv").exists()


def test_a_set_given_twice_with_two_values_is_refused(tmp_path, capsys):
    (tmp_path / "p.yaml").write_text("mission: p\nparams: {s: 0.1}\nsteps:\n  - wait: {seconds: '${s}'}\n")
    argv = ["run", str(tmp_path / "p.yaml"), *_outputs(tmp_path), "--no-record", "--set", "s=0.1"]
    assert main([*argv, "--set", "s=0.2"]) == 2
    assert "--set s is given twice ('0.1' and '0.2')" in capsys.readouterr().err
    assert main([*argv, "--set", "s=0.1"]) == 0  # the same twice says one thing


@pytest.fixture
def failing_setup(monkeypatch):
    """The stub robot's ``script`` behaviour, with a setup that raises: the run fails before it starts."""
    import stub_robot

    stub_robot.reset()

    def setup(self, ctx):
        ctx.say("looking for the design")
        raise RuntimeError("no design")

    monkeypatch.setattr(stub_robot.Script, "setup", setup)
    return "mission: a\nsteps:\n  - script: {ticks: 3}\n"


def _failing_run(tmp_path, text, **kw):
    import io

    from rich.console import Console
    from stub_robot import TEST_BEHAVIORS, StubRobot

    from aerohumanoid.mission.compiler import compile_mission
    from aerohumanoid.mission.language import load_mission
    from aerohumanoid.mission.runner import Runner

    compiled = compile_mission(load_mission("t.yaml", text=text, behaviors=TEST_BEHAVIORS))
    return Runner(compiled, StubRobot(), report_path=tmp_path / "report.json", console=Console(file=io.StringIO()),
                  **kw).run()


def test_a_run_whose_setup_fails_leaves_no_earlier_log_as_its_own(tmp_path, failing_setup):
    """The runner's own log (mission test --out, the Python API) is emptied when the run starts, not
    at its first row: a run with no rows left the earlier run's, which its report named."""
    _earlier(tmp_path)
    result = _failing_run(tmp_path, failing_setup, log_path=tmp_path / "log.csv")
    assert result.outcome == "failed" and "no design" in result.report["error"]
    assert "an earlier run" not in (tmp_path / "log.csv").read_text()


@pytest.mark.parametrize("kind", ["in process", "record process"])
def test_a_run_whose_setup_fails_has_its_own_record_with_its_messages(tmp_path, failing_setup, kind):
    """The record opens at the run's first event, its setup's messages included: it is never an earlier
    run's file under this run's report, and a setup that says something is in the record."""
    from mcap.reader import make_reader

    from aerohumanoid.mission.record import McapRecorder
    from aerohumanoid.mission.record_process import RecordProcess

    paths = _earlier(tmp_path)
    record = McapRecorder(paths["log.mcap"]) if kind == "in process" else RecordProcess(paths["log.mcap"])
    result = _failing_run(tmp_path, failing_setup, observers=[record])
    assert result.report["record"] == str(paths["log.mcap"])
    with open(paths["log.mcap"], "rb") as f:
        reader = make_reader(f)
        topics = {c.topic for _, c, _ in reader.iter_messages()}
        f.seek(0)
        attached = {a.name for a in make_reader(f).iter_attachments()}
    assert "/mission/log" in topics and "report.json" in attached


def test_a_terminal_closed_under_a_spinner_silences_the_console(tmp_path):
    """rich's status spinner writes from its own thread and at stop, not through print: a terminal
    gone away (EIO) there ended Runner.run before its report."""
    import os
    import pty
    import time

    from aerohumanoid.mission.console import RunConsole

    master, slave = pty.openpty()
    with os.fdopen(slave, "w") as tty:
        console = RunConsole(file=tty, force_terminal=True)
        status = console.status("running")
        status.start()
        time.sleep(0.2)
        os.read(master, 65536)
        os.close(master)  # the terminal goes away
        time.sleep(0.3)  # the spinner writes into it meanwhile
        status.stop()  # would raise OSError: [Errno 5]
        assert console.quiet
        console.print("after")  # and a silenced console says nothing more, without raising


@pytest.mark.parametrize("log", ["/", "."])
def test_a_log_path_with_no_name_is_refused_not_an_internal_error(tmp_path, mission, capsys, log):
    """The default record is the log's name with .mcap: '/' and '.' have none (ValueError, internal error)."""
    assert main(["run", mission, "--log", log, "--report", str(tmp_path / "r.json")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"mission: error: cannot write --log {log}: ") and "internal" not in err, err


def test_a_run_started_without_a_standard_output_runs_and_its_log_is_its_own(tmp_path, mission):
    """``mission run m.yaml >&-``: Python made sys.stdout None (an internal error at the first print),
    and the free descriptor 1 would have been the next file opened, the log, where PyBullet's and the
    record process's output would have landed."""
    import os
    import subprocess
    import sys

    log, rep = tmp_path / "l.csv", tmp_path / "r.json"
    for argv in (["behaviors"], ["run", mission, "--log", str(log), "--report", str(rep)]):
        r = subprocess.run([sys.executable, "-m", "aerohumanoid.mission.entry", *argv], stderr=subprocess.PIPE,
                           text=True, preexec_fn=lambda: os.close(1), timeout=120)
        assert r.returncode == 0 and "internal error" not in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert json.loads(rep.read_text())["outcome"] == "succeeded"
    header, *rows = log.read_text().splitlines()
    assert rows and all(row.count(",") == header.count(",") for row in rows) and "pybullet" not in log.read_text()


@pytest.mark.parametrize("argv", [["sweep", "{m}", "--runs", "1", "-o="], ["test", "x.test.yaml", "--junit="],
                                  ["test", "x.test.yaml", "--out="], ["plot", "x.csv", "-o="]])
def test_an_empty_path_option_is_refused(tmp_path, mission, capsys, monkeypatch, argv):
    """``-o=`` had meant the current folder (a sweep's results.csv over one there) or nothing (--junit=)."""
    monkeypatch.chdir(tmp_path)
    assert main([a.format(m=mission) for a in argv]) == 2
    assert "the path is empty" in capsys.readouterr().err
    assert not (tmp_path / "results.csv").exists()


def test_gui_without_a_display_is_refused_before_anything_is_written(tmp_path, mission, capsys, monkeypatch):
    """PyBullet's GUI without a display ended the process from inside PyBullet (exit 1, no line of ours),
    leaving an empty log."""
    monkeypatch.delenv("DISPLAY", raising=False)
    log = tmp_path / "g.csv"
    assert main(["run", mission, "--gui", "--log", str(log), "--report", str(tmp_path / "g.json")]) == 2
    assert "--gui needs a display" in capsys.readouterr().err and not log.exists()


@pytest.mark.parametrize("port", ["-1", "65536", "99999999999999999999"])
def test_a_live_port_out_of_range_is_an_argument_error(tmp_path, mission, capsys, port):
    """It was a raw 'number too small to fit in target type' from the socket (found by fuzzing)."""
    assert main(["run", mission, "--live", "--live-port", port, *_outputs(tmp_path)]) == 2
    assert "--live-port: must be between 0 and 65535" in capsys.readouterr().err
