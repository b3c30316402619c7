"""``mission sweep --ray``: end to end against a Ray head on loopback that the test starts and stops.

Skipped, with the reason, only where Ray is not installed (``pip install -e ".[cluster]"``; the ``test``
extra installs it too). The head runs with token authentication (Ray's default) using a token made
here, and with Ray's single-machine mode, in which every Ray server binds 127.0.0.1 only.

The head is started from this interpreter, so its workers have every dependency already: the sweep
runs with ``--ray-no-pip`` (its code still reaches the workers through ``runtime_env.py_modules``), as
docs/sweeps.md advises for such nodes. With ``pip``, Ray would clone this whole virtualenv for the job
(1.4 GB, 10-20 s here) to install nothing; ``SWEEP_RAY_PIP_TEST=1`` runs that path too. What the sweep
hands Ray for ``pip`` is checked without Ray in tests/test_sweep.py.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator

import pytest

from aerohumanoid.mission.sweep import Task, execute, read_rows

pytest.importorskip("ray", reason='Ray is not installed (pip install -e ".[cluster]")')
pytestmark = pytest.mark.realtime  # a Ray head with 2 CPUs: never beside a CPU-bound test at its priority

WAIT = """mission: waiter
params: {s: 0.2, t: 1.0}
steps:
  - wait: {seconds: "${s}"}
    timeout: "${t}"
"""


RUN_TIMEOUT = 12
"""s of wall time before a run counts as hung: the hanging run costs this much of the test; the others
take about 1 s each in a warm worker (several times that on a loaded machine), and the run after the
hang also waits for the worker Ray starts in place of the cancelled one (its imports, ~2 s unloaded)."""


RAY_NICE = 10
"""The Ray head's niceness, and so its workers' (the ``nice`` command's, where there is one)."""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def ray_head() -> Iterator[tuple[str, dict[str, str], int]]:
    """(address, environment, Ray Client port) of a 2-CPU Ray head on 127.0.0.1, in its own session
    (stopped by signalling that session's process group, so nothing else on the machine is touched)."""
    ray_exe = shutil.which("ray", path=os.path.dirname(sys.executable)) or shutil.which("ray")
    if ray_exe is None:
        pytest.skip("the 'ray' command is not installed")
    port, client, agent, m1, m2 = (_free_port() for _ in range(5))  # Ray's fixed defaults may be taken
    tmp = tempfile.mkdtemp(prefix="ray-")  # short: Ray's socket paths must fit in 107 characters
    env = {**os.environ, "RAY_AUTH_TOKEN": secrets.token_hex(32), "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0",
           "AUTOSCALER_METRIC_PORT": str(m1), "DASHBOARD_METRIC_PORT": str(m2)}
    # below the real-time tests beside it, above the CPU-bound ones (tests/conftest.py, NICE): its runs
    # are batch work, a SITL's ticks are not
    nice = [n, "-n", str(RAY_NICE)] if (n := shutil.which("nice")) else []
    head = subprocess.Popen([*nice, ray_exe, "start", "--head", "--block", "--node-ip-address=127.0.0.1",
                             f"--port={port}", f"--ray-client-server-port={client}",
                             f"--dashboard-agent-listen-port={agent}", "--num-cpus=2", "--include-dashboard=false",
                             f"--temp-dir={tmp}", "--disable-usage-stats"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and head.poll() is None:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.5)
        else:
            out = head.communicate(timeout=10)[0] if head.poll() is not None else ""
            pytest.fail(f"the Ray head did not start:\n{out}")
        yield f"127.0.0.1:{port}", env, client
    finally:
        for sig, wait in ((signal.SIGTERM, 5), (signal.SIGKILL, 5)):
            try:
                os.killpg(head.pid, sig)
            except ProcessLookupError:
                break
            try:
                head.wait(wait)
                time.sleep(1)  # let its children go too
            except subprocess.TimeoutExpired:
                continue
        try:
            os.killpg(head.pid, signal.SIGKILL)  # whatever of the session is still there
        except ProcessLookupError:
            pass
        shutil.rmtree(tmp, ignore_errors=True)


@pytest.mark.parametrize("pip", [
    False,
    pytest.param(True, marks=pytest.mark.skipif(not os.environ.get("SWEEP_RAY_PIP_TEST"), reason="opt-in "
                 "(SWEEP_RAY_PIP_TEST=1): Ray clones the whole virtualenv of the head for a pip runtime_env")),
], ids=["py_modules", "pip"])
def test_a_sweep_runs_on_ray_with_its_runtime_env(tmp_path, ray_head, pip):
    """The project's code (and, with ``pip``, its dependencies) reach the workers through runtime_env;
    failing and hanging runs are recorded as on the local pool (a hang: ray.cancel(force=True) after the
    run timeout)."""
    address, env, _ = ray_head
    file = tmp_path / "m.yaml"
    file.write_text(WAIT)
    # the clutch design of the mission's robot, once, into the session's design cache (the workers read
    # it there: the head's environment names the folder), so that no run's wall time holds the seconds
    # of a cold design and the run timeout can be short
    assert execute(Task(0, 0, {}, WAIT, str(file)))["outcome"] == "succeeded"
    out = tmp_path / "o"
    done = subprocess.run([sys.executable, "-m", "aerohumanoid.mission.cli", "sweep", str(file), "--runs", "6",
                           "--seed", "6", "--vary", "params.s=choice([0.2, 1.5, 1000000.0])",
                           "--vary", "params.t=choice([1.0, 10000000.0])", "--run-timeout", str(RUN_TIMEOUT),
                           "--ray", address, *([] if pip else ["--ray-no-pip"]), "-o", str(out)],
                          env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    rows = read_rows(out)
    assert [r["run"] for r in rows] == list(range(6))
    for r in rows:
        s, t = r["values"]["params.s"], r["values"]["params.t"]
        if s == 1e6 and t == 1e7:
            assert r["outcome"] == "error" and "its Ray task was cancelled" in r["message"], r
        else:
            assert r["outcome"] == ("succeeded" if s < t else "failed"), r
    assert {r["outcome"] for r in rows} == {"succeeded", "failed", "error"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["session"]["backend"] == "ray" and summary["session"]["workers"] == 2
    (code,) = summary["session"]["worker_code"]
    assert "runtime_resources" in code and code.endswith(os.path.join("aerohumanoid", "mission")), code


@pytest.mark.skipif(not os.environ.get("SWEEP_RAY_CLIENT_TEST"), reason="opt-in (SWEEP_RAY_CLIENT_TEST=1): Ray "
                    "Client's per-job server once failed to start inside Ray under a fully loaded machine")
def test_a_sweep_runs_through_ray_client(tmp_path, ray_head):
    """``--ray ray://HOST:PORT`` (Ray Client, for a driver outside the cluster) runs the same runs."""
    _, env, client = ray_head
    file = tmp_path / "m.yaml"
    file.write_text(WAIT)
    out = tmp_path / "o"
    done = subprocess.run([sys.executable, "-m", "aerohumanoid.mission.cli", "sweep", str(file), "--runs", "3",
                           "--vary", "params.s=choice([0.2, 1.5])", "--ray", f"ray://127.0.0.1:{client}",
                           "--ray-no-pip", "-o", str(out)], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    rows = read_rows(out)
    assert [r["outcome"] for r in rows] == ["succeeded" if r["values"]["params.s"] < 1.0 else "failed" for r in rows]
    assert json.loads((out / "summary.json").read_text())["session"]["address"].startswith("ray://")
