"""Operator control of a running mission: ``mission ctl`` over a private Unix socket."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from aerohumanoid.mission.control import ControlError, ControlServer, find, send

HOVER = """mission: ctl_hover
steps:
  - transform: {to: air, height: 0.6}
  - fly: {to: [0, 0, 0.6], hover: 600}
  - transform: {to: leg}
"""


def _ctl(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "aerohumanoid.mission.cli", "ctl", *args], env=env,
                          capture_output=True, text=True, timeout=30)


@pytest.mark.scenario
def test_mission_ctl_pauses_resumes_and_aborts_a_flight_from_another_process(tmp_path):
    env = {**os.environ, "XDG_RUNTIME_DIR": str(tmp_path / "rt"), "PYTHONUNBUFFERED": "1"}
    (tmp_path / "rt").mkdir(mode=0o700)
    (tmp_path / "m.yaml").write_text(HOVER)
    run = subprocess.Popen([sys.executable, "-m", "aerohumanoid.mission.cli", "run", str(tmp_path / "m.yaml"),
                            "--log", str(tmp_path / "run.csv"), "--report", str(tmp_path / "r.json")],
                           env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert run.stdout is not None
    for line in run.stdout:
        if "fly_1/hover" in line:
            break
    got = _ctl(env, "pause")
    assert got.returncode == 0, got.stderr
    assert "pause: sent; ctl_hover" in got.stdout
    time.sleep(1.0)
    reply = json.loads(_ctl(env, "status", "--json").stdout)
    assert reply["ok"] and reply["paused"] and reply["state"] == "fly_1/hover"
    assert _ctl(env, "resume", "ctl_hover").returncode == 0
    assert _ctl(env, "abort").returncode == 0
    out, err = run.communicate(timeout=120)
    assert run.returncode == 1, err
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["outcome"] == "aborted"
    assert ("fallback/safe_stop", "succeeded") in [(s["name"], s["outcome"]) for s in report["steps"]]
    assert report["robot_left"]["on_feet"] and report["robot_left"]["rotors"] == "off"
    (pause,) = report["pauses"]
    assert pause["end"] > pause["start"]
    import csv

    with open(tmp_path / "run.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if pause["start"] <= float(r["t"]) <= pause["end"]]
    xyz = np.array([[float(r[k]) for k in ("x", "y", "z")] for r in rows])
    assert len(rows) > 10 and np.max(np.linalg.norm(xyz - xyz[0], axis=1)) < 0.05  # held while paused
    assert _ctl(env, "status").returncode == 2  # the run is over: its socket is gone


def test_a_socket_owned_by_another_user_is_refused(tmp_path):
    if os.getuid() != 0:
        pytest.skip("needs root to give a file to another user")
    path = tmp_path / "other-1.sock"
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.bind(str(path))
    s.listen(1)
    os.chown(path, 65534, 65534)
    with pytest.raises(ControlError, match="belongs to another user"):
        send(path, "status")
    s.close()


def test_the_server_refuses_a_peer_of_another_user(tmp_path):
    if os.getuid() != 0:
        pytest.skip("needs root to connect as another user")

    class FakeRunner:
        paused = False

        def command(self, what: str) -> None:
            raise AssertionError("a refused peer's command reached the runner")

    import shutil
    import tempfile

    shared = Path(tempfile.mkdtemp(prefix="ctl-peer-", dir="/tmp"))  # pytest's own tmp is private to root
    shared.chmod(0o755)
    server = ControlServer("m", directory=shared)
    runner = FakeRunner()
    server.on_start(runner)
    try:
        os.chmod(server.path, 0o666)  # even where the file lets it in, the peer's uid is checked
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: another user, connecting to the run's socket
            try:
                os.setuid(65534)
                with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as c:
                    c.settimeout(5)
                    c.connect(str(server.path))
                    c.sendall(b'{"cmd": "abort"}\n')
                    os.write(write, c.makefile("rb").readline())
            except BaseException as e:  # say what went wrong in the child
                os.write(write, f"child: {type(e).__name__}: {e}".encode())
            finally:
                os._exit(0)
        os.close(write)
        os.waitpid(pid, 0)
        answer = os.read(read, 4096).decode()
        os.close(read)
        assert "not the user who started this run" in answer
        assert server.refused == 1
    finally:
        server.close()
        shutil.rmtree(shared, ignore_errors=True)
    assert not server.path.exists()


def test_find_names_the_runs_or_says_there_are_none(tmp_path):
    with pytest.raises(ControlError, match="no running mission"):
        find(None, tmp_path)
    for pid in (os.getpid(), os.getppid()):
        (tmp_path / f"m{pid}-{pid}.sock").touch()
    with pytest.raises(ControlError, match="2 missions are running"):
        find(None, tmp_path)
    assert find(str(os.getpid()), tmp_path) == tmp_path / f"m{os.getpid()}-{os.getpid()}.sock"
    (tmp_path / "gone-999999999.sock").touch()
    with pytest.raises(ControlError):
        find("gone", tmp_path)
    assert not (tmp_path / "gone-999999999.sock").exists()  # a dead run's socket is cleared away


@pytest.mark.parametrize("argv", [["status", "--json", "nosuch"], ["status", "nosuch", "--json"],
                                  ["--json", "status", "nosuch"]])
def test_the_run_may_come_after_the_json_option(argv, capsys):
    """argparse leaves an optional positional empty when an option comes before it: the CLI takes it."""
    from aerohumanoid.mission.cli import main

    assert main(["ctl", *argv]) == 2
    assert capsys.readouterr().err == "mission ctl: error: no running mission matches 'nosuch'\n"


def test_a_second_run_name_is_still_refused(capsys):
    from aerohumanoid.mission.cli import main

    assert main(["ctl", "status", "--json", "a", "b"]) == 2
    assert "unrecognized arguments: a b" in capsys.readouterr().err
