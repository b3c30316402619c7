"""``mission sweep``: --vary parsing and checking, reproducibility across worker counts, resume after
Ctrl-C, failing, hanging and crashing runs (docs/sweeps.md)."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from aerohumanoid.mission.cli import main
from aerohumanoid.mission.sweep import Sweep, Task, execute, read_rows
from aerohumanoid.mission.sweep_dist import SweepUsageError, draw, parse_dist, parse_varies, parse_vary

# wait s seconds of robot time in a step that times out after t: s < t succeeds, s >= t fails by timeout
WAIT = """mission: waiter
params: {s: 0.2, t: 1.0}
steps:
  - wait: {seconds: "${s}"}
    timeout: "${t}"
"""
# a short flight: take off to `height` and hover there (real physics, about 4 s of robot time)
HOP = """mission: hop
params: {height: 0.8}
steps:
  - transform: {to: air, height: "${height}"}
    timeout: 15
  - fly: {to: [0.0, 0.0, "${height}"], hover: 0.3}
    timeout: 10
"""


def write(tmp_path: Path, text: str, name: str = "m.yaml") -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def sweep_cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "aerohumanoid.mission.cli", "sweep", *args]


# ---- --vary ------------------------------------------------------------------------------------


def test_dists_parse_and_draw_reproducibly():
    v = parse_vary("world_params.marker.position=[1.5, uniform(-0.5, 0.5), normal(1.2, 0.1)]")
    assert v.path == ("world_params", "marker", "position") and len(v.dist) == 3
    assert parse_vary("steps[2].fly.to=choice([[0, 0, 1], [1, 0, 1]])").path == ("steps", 2, "fly", "to")
    assert str(parse_dist("choice(['a', 'b'])")) == "choice(['a', 'b'])"
    varies = parse_varies(["params.cruise=uniform(1.0, 1.5)", "robot.payload_mass=choice([0, 0.1])"])
    a, b = draw(3, 17, varies), draw(3, 17, varies)
    assert a == b and draw(3, 18, varies) != a and draw(4, 17, varies) != a
    seed, values = a
    assert 0 <= seed < 2**32 and 1.0 <= values["params.cruise"] <= 1.5
    assert values["robot.payload_mass"] in (0, 0.1)


@pytest.mark.parametrize("text,why", [
    ("params.cruise", "KEY=DIST"),
    ("params.cruise=uniform(1.0", "cannot read"),
    ("params.cruise=gauss(0, 1)", "unknown distribution 'gauss'"),
    ("params.cruise=uniform(2, 1)", "a <= b"),
    ("params.cruise=normal(0, -1)", "s >= 0"),
    ("params.cruise=uniform(0, x)", "must be a number"),
    ("params.cruise=choice([])", "at least one value"),
    ("params.cruise=__import__('os').system('true')", "unknown distribution"),
    ("params..cruise=uniform(0, 1)", "bad key"),
    ("params.cruise=" + "-" * 3000 + "1", "nested more than 20 levels deep"),  # was a RecursionError
    ("params.cruise=1" + " + 1" * 600, "nested more than 20 levels deep"),  # ast.unparse's RecursionError
    ("params.cruise=" + "-" * 100_000 + "1", "a distribution of 100001 characters (at most 10000)"),  # MemoryError
])
def test_bad_vary_syntax_is_refused(text, why):
    with pytest.raises(SweepUsageError, match=re.escape(why)):
        parse_vary(text)


@pytest.mark.parametrize("vary,why", [
    ("params.z=uniform(0, 1)", "the mission has no parameter 'z'"),
    ("robot.payload_mas=uniform(0, 0.1)", "unknown parameter 'payload_mas'; did you mean 'payload_mass'?"),
    ("robot.sensing.position_noise=normal(-1, 0)", "position_noise"),
    ("world_params.marker.position=uniform(0, 1)", "world_params"),
    ("wrld.x=uniform(0, 1)", "unknown top-level key 'wrld'; did you mean 'world'?"),
    ("steps[5].wait.seconds=uniform(0, 1)", "no such list item"),
    ("params.s=uniform(1, 1 +)", "cannot read"),
    ("params.s=" + "-" * 3000 + "1", "nested more than 20 levels deep"),
])
def test_bad_or_unknown_keys_exit_2_before_anything_runs(tmp_path, capsys, vary, why):
    out = tmp_path / "out"
    assert main(["sweep", write(tmp_path, WAIT), "--runs", "3", "--vary", vary, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert why in err and "Traceback" not in err
    assert not out.exists()


def test_an_invalid_mission_file_is_refused_with_its_lines(tmp_path, capsys):
    bad = write(tmp_path, "mission: x\nsteps:\n  - flyy: {}\n")
    assert main(["sweep", bad, "--runs", "1", "-o", str(tmp_path / "o")]) == 2
    assert ":3:5: error: unknown behaviour 'flyy'" in capsys.readouterr().err


# ---- runs ----------------------------------------------------------------------------------------


def test_same_results_with_one_and_two_workers(tmp_path):
    file = write(tmp_path, HOP)
    varies = parse_varies(["params.height=uniform(0.6, 1.0)", "robot.payload_mass=choice([0.0, 0.25])"])
    results = []
    for workers in (1, 2):
        s = Sweep.prepare(file, varies, 3, seed=11, out=tmp_path / f"w{workers}")
        summary = s.run(workers=workers)
        assert summary["done"] == 3 and summary["session"]["workers"] == workers
        results.append([{k: r[k] for k in ("run", "seed", "values", "outcome", "robot_time", "metrics")}
                        for r in read_rows(s.out)])
    one, two = results
    assert one == two
    assert all(r["outcome"] == "succeeded" for r in one), one
    # the drawn values reached the simulation: the thrust while flying carries the payload (seed 11 draws
    # 0, 0 and 0.25 kg)
    thrust = {m: [r["metrics"]["mean_total_thrust"]["fly"] for r in one if r["values"]["robot.payload_mass"] == m]
              for m in (0.0, 0.25)}
    extra = sum(thrust[0.25]) / len(thrust[0.25]) - sum(thrust[0.0]) / len(thrust[0.0])
    assert extra == pytest.approx(0.25 * 9.81, rel=0.25)
    table = (tmp_path / "w2" / "results.csv").read_text().splitlines()
    assert table[0].startswith("run,seed,params.height,robot.payload_mass,outcome,message,failed_step,"
                               "robot_time,wall_time,")
    assert "hover_rms_position[0]" in table[0] and len(table) == 4


def test_failing_and_hanging_runs_are_recorded_and_the_sweep_completes(tmp_path):
    """s < t succeeds; s >= t fails by the step's timeout (robot time); s = 1e6 with t = 1e7 never ends
    in the 10 s run timeout (wall): a hang, killed and recorded as an error. Seed 6 draws one hang (run 2).
    The other runs take under 2 s each (a standing robot, at most 1.5 s of robot time), so 10 s leaves a
    loaded machine five times their time, and the hang's simulation burns 10 s of CPU, not 20."""
    file = write(tmp_path, WAIT)
    varies = parse_varies(["params.s=choice([0.2, 1.5, 1000000.0])", "params.t=choice([1.0, 10000000.0])"])
    s = Sweep.prepare(file, varies, 6, seed=6, out=tmp_path / "o", run_timeout=10.0)
    summary = s.run(workers=2)
    rows = read_rows(s.out)
    assert [r["run"] for r in rows] == list(range(6))
    seen = set()
    for r in rows:
        sec, t = r["values"]["params.s"], r["values"]["params.t"]
        want = "succeeded" if sec < t else "failed"
        if sec == 1e6 and t == 1e7:
            want = "error"
            assert r["message"].startswith("hung: no result after 10 s of wall time"), r
        elif want == "failed":
            assert r["message"] == "wait_0 timeout: timed out after 1 s" and r["failed_step"] == "wait_0"
            assert r["robot_time"] == pytest.approx(1.0, abs=0.05)
            kept = s.out / "failed" / f"run-{r['run']:05d}"
            report = json.loads((kept / "report.json").read_text())
            assert report["outcome"] == "failed" and (kept / "log.csv").stat().st_size > 0
            assert f"--seed {r['seed']}" in (kept / "command.txt").read_text()
        assert r["outcome"] == want, r
        seen.add(want)
    assert seen == {"succeeded", "failed", "error"}, "the seed should draw every case"
    assert summary["outcomes"]["error"] == sum(r["outcome"] == "error" for r in rows)
    for name in ("summary.json", "results.csv", "results.parquet", "outcomes.png", "varied.png"):
        assert (s.out / name).is_file(), name


def test_a_failed_runs_command_reruns_it_exactly(tmp_path):
    file = write(tmp_path, WAIT)
    s = Sweep.prepare(file, parse_varies(["params.s=uniform(1.2, 1.8)"]), 1, seed=5, out=tmp_path / "o")
    s.run(workers=1)
    (row,) = read_rows(s.out)
    assert row["outcome"] == "failed"
    command = (s.out / "failed" / "run-00000" / "command.txt").read_text().split()
    assert command[:2] == ["mission", "run"]
    assert main(command[1:]) == 1
    rerun = json.loads((s.out / "failed" / "run-00000" / "rerun.json").read_text())
    assert rerun["outcome"] == "failed" and rerun["robot_time"] == row["robot_time"]
    assert rerun["params"]["s"] == row["values"]["params.s"]


def crash_on_odd_runs(task: Task) -> dict:
    """A test-only run function: the worker process dies outright (as a segfault in a C extension
    would) on odd runs, and runs the real mission otherwise."""
    if task.index % 2:
        os._exit(7)
    return execute(task)


def test_a_crashing_worker_counts_as_error_and_the_sweep_goes_on(tmp_path):
    s = Sweep.prepare(write(tmp_path, WAIT), [], 4, out=tmp_path / "o")
    summary = s.run(workers=1, execute_fn=crash_on_odd_runs)
    rows = read_rows(s.out)
    assert [r["outcome"] for r in rows] == ["succeeded", "error", "succeeded", "error"]
    assert rows[1]["message"] == "the worker process died (exit code 7) during the run"
    assert summary["session"]["restarts"] == 2


def test_values_the_checker_refuses_make_that_run_invalid(tmp_path):
    """Run 0 is checked before the sweep starts; a later run's refused values are that run's outcome."""
    s = Sweep.prepare(write(tmp_path, WAIT), parse_varies(["params.t=choice([1.0, 1.0, -1.0])"]), 6,
                      seed=2, out=tmp_path / "o")
    s.run(workers=1)
    rows = read_rows(s.out)
    for r in rows:
        if r["values"]["params.t"] < 0:
            assert r["outcome"] == "invalid" and "'timeout' must be a positive" in r["message"]
        else:
            assert r["outcome"] == "succeeded"
    assert {r["outcome"] for r in rows} == {"invalid", "succeeded"}


def test_a_folder_of_another_sweep_is_refused(tmp_path, capsys):
    file = write(tmp_path, WAIT)
    out = str(tmp_path / "o")
    assert main(["sweep", file, "--runs", "1", "-o", out, "--workers", "1"]) == 0
    capsys.readouterr()
    assert main(["sweep", file, "--runs", "1", "-o", out, "--seed", "3"]) == 2
    assert "holds another sweep (it differs in seed)" in capsys.readouterr().err


# ---- a damaged output folder ------------------------------------------------------------------------

VARY = "params.s=uniform(0.1, 0.2)"


@pytest.fixture(scope="module")
def done3(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, Path]:
    """(mission file, folder) of a finished 3-run sweep, for tests to copy and damage."""
    root = tmp_path_factory.mktemp("done3")
    file = write(root, WAIT)
    assert main(["sweep", file, "--runs", "3", "--workers", "1", "--vary", VARY, "-o", str(root / "o")]) == 0
    return file, root / "o"


def resume(file: str, out: Path, runs: int = 4) -> int:
    return main(["sweep", file, "--runs", str(runs), "--workers", "1", "--vary", VARY, "-o", str(out)])


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_cut_off_last_line_is_dropped_and_its_run_done_once(tmp_path, capsys, done3):
    """What kill -9 or a power loss in the middle of an append leaves: the last line cut short. It is
    dropped (one line says so), its run is run again, once, and every run is in the results once; it
    used to be kept, the rerun's line glued onto it, and that run lost from the results."""
    file, base = done3
    out = shutil.copytree(base, tmp_path / "o")
    runs = out / "runs.jsonl"
    os.truncate(runs, runs.stat().st_size - 30)
    assert resume(file, out) == 0
    err = capsys.readouterr().err
    assert f"mission: warning: {runs}:3: dropped its cut-off last line, left by an interrupted write (run 2, " \
           "which counts as not done)" in err and "resuming: 2 of 4 runs already done" in err, err
    lines = runs.read_text().splitlines()
    assert [json.loads(line)["run"] for line in lines] == [0, 1, 2, 3]
    keep = ("run", "seed", "values", "outcome", "robot_time")
    rows = [{k: r[k] for k in keep} for r in read_rows(out)]
    assert rows[:3] == [{k: r[k] for k in keep} for r in read_rows(base)] and [r["run"] for r in rows] == [0, 1, 2, 3]
    table = (out / "results.csv").read_text().splitlines()
    assert [line.split(",")[0] for line in table] == ["run", "0", "1", "2", "3"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["done"] == 4 and summary["outcomes"] == {"succeeded": 4}
    assert resume(file, out) == 0
    assert "resuming: 4 of 4 runs already done" in capsys.readouterr().err
    assert runs.read_text().splitlines() == lines, "nothing is run again"


def test_a_run_is_appended_on_a_line_of_its_own(tmp_path, done3):
    """A last line that lost only its newline is a whole run, kept; the next run goes on a fresh line
    instead of being glued onto it (and lost)."""
    file, base = done3
    out = shutil.copytree(base, tmp_path / "o")
    runs = out / "runs.jsonl"
    runs.write_bytes(runs.read_bytes().rstrip(b"\n"))
    assert resume(file, out) == 0
    assert [json.loads(line)["run"] for line in runs.read_text().splitlines()] == [0, 1, 2, 3]
    assert [r["run"] for r in read_rows(out)] == [0, 1, 2, 3]


def other_seed(base: Path) -> bytes:
    row = json.loads((base / "runs.jsonl").read_text().splitlines()[0])
    return json.dumps({**row, "run": 1, "seed": row["seed"] + 1}).encode() + b"\n"


@pytest.mark.parametrize("line,why", [
    (b'{"run": -1}\n', "'run' must be a run index (a whole number, 0 or more), got -1"),
    (b"\xff\xfe\n", "not UTF-8 text"),
    (b"\xff\xfe", "not UTF-8 text"),  # a last line without its newline, but no record's start: not cut off
    (b"hello\n", "not JSON"),
    (b"[]\n", "[] is not a run record"),
    (b'{"run": 7}', "run 7 has no 'seed'"),  # whole JSON, so not cut off, though its newline is missing
    (b'{"run": 1, "seed": 1, "values": {"params.s": 0.1}, "outcome": "succeeded", "metrics": []}\n',
     "run 1: 'metrics' cannot be []"),
    (b'{"run": 1, "seed": 1, "values": {}, "outcome": "succeeded"}\n', "run 1 has values for [], this sweep "
     "varies ['params.s']"),
    (other_seed, "not the one this sweep draws for it"),
    ((b'{"run": 1, "se\n', 2), "not JSON"),  # a cut-off line, but not the last one
])
def test_a_line_that_is_no_run_of_the_sweep_is_refused_and_nothing_changes(tmp_path, capsys, done3, line, why):
    file, base = done3
    out = shutil.copytree(base, tmp_path / "o")
    runs = out / "runs.jsonl"
    at = 4
    if callable(line):
        line = line(base)
    if isinstance(line, tuple):
        line, at = line
    lines = runs.read_bytes().splitlines(keepends=True)
    runs.write_bytes(b"".join([*lines[:at - 1], line, *lines[at - 1:]]))
    before = snapshot(out)
    assert resume(file, out) == 2
    err = capsys.readouterr().err
    assert f"mission: error: {runs}:{at}: not a run record of this sweep: " in err and why in err, err
    assert "Traceback" not in err and "internal error" not in err and len(err.splitlines()) == 1, err
    assert snapshot(out) == before


@pytest.mark.parametrize("content,why", [
    (b"[]", "sweep.json: not a sweep's sweep.json (a JSON object with mission_sha256, seed, vary)"),
    (b'{"seed": 0', "sweep.json: not a sweep's sweep.json: "),
    (b"\xff", "sweep.json: not a sweep's sweep.json: "),
    (None, "holds runs (runs.jsonl) but no sweep.json"),
])
def test_a_bad_or_missing_sweep_json_is_refused_and_nothing_changes(tmp_path, capsys, done3, content, why):
    file, base = done3
    out = shutil.copytree(base, tmp_path / "o")
    if content is None:
        (out / "sweep.json").unlink()
    else:
        (out / "sweep.json").write_bytes(content)
    before = snapshot(out)
    assert resume(file, out) == 2
    err = capsys.readouterr().err
    assert err.startswith("mission: error: ") and why in err and len(err.splitlines()) == 1, err
    assert "Traceback" not in err and "internal error" not in err, err
    assert snapshot(out) == before


RESUME_RUNS = 8
"""Runs of the interrupted sweep: Ctrl-C comes once 3 are done, so the resume has the rest to run."""


@pytest.mark.parametrize("stop", ["ctrl-c", "sigterm"])
def test_resume_after_ctrl_c(tmp_path, stop):
    """Ctrl-C (SIGINT to the whole process group, as a terminal sends it), or SIGTERM to the sweep alone (as
    a cluster's scheduler sends it), stops the sweep with the finished runs kept; the same command then
    runs only the rest, and the result equals an uninterrupted sweep."""
    file = write(tmp_path, WAIT)
    out = tmp_path / "o"
    args = sweep_cli(file, "--runs", str(RESUME_RUNS), "--vary", "params.s=uniform(0.5, 0.9)", "--workers", "1",
                     "-o", str(out))
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 60
    while len(read_rows(out)) < 3 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    if stop == "ctrl-c":
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, err
    said = "interrupted (Ctrl-C):" if stop == "ctrl-c" else "stopped by SIGTERM:"
    assert said in err and "rerun the same command to resume" in err and "Traceback" not in err, err
    first = read_rows(out)
    assert 3 <= len(first) < RESUME_RUNS and all(r["outcome"] == "succeeded" for r in first)
    again = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    assert f"resuming: {len(first)} of {RESUME_RUNS} runs already done" in again.stderr
    rows = read_rows(out)
    assert [r["run"] for r in rows] == list(range(RESUME_RUNS))
    lines = (out / "runs.jsonl").read_text().splitlines()
    assert len(lines) == RESUME_RUNS, "no run is done twice"
    fresh = Sweep.prepare(file, parse_varies(["params.s=uniform(0.5, 0.9)"]), RESUME_RUNS, out=tmp_path / "fresh")
    fresh.run(workers=2)
    keep = ("run", "seed", "values", "outcome", "robot_time")
    assert [{k: r[k] for k in keep} for r in rows] == [{k: r[k] for k in keep} for r in read_rows(fresh.out)]


def test_a_stop_signal_python_loses_stops_the_sweep_without_waiting_for_a_run(tmp_path, capsys, monkeypatch):
    """A Ctrl-C that lands where Python drops it (a ``__del__``) while the sweep waits for its first run,
    a minute of robot time: the sweep stops within a wait (0.2 s), with no run done, where it used to
    wait for that run to finish."""
    from lost_signal import LostInterrupt

    from aerohumanoid.mission import sweep_pool

    waits = []
    wait = sweep_pool.wait

    def losing_one(*args, **kwargs):
        waits.append(1)
        if len(waits) == 3:
            LostInterrupt()
        return wait(*args, **kwargs)

    monkeypatch.setattr(sweep_pool, "wait", losing_one)
    out = tmp_path / "o"
    file = write(tmp_path, WAIT.replace("{s: 0.2, t: 1.0}", "{s: 60.0, t: 100.0}"))
    assert main(["sweep", file, "--runs", "2", "--workers", "1", "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "interrupted (Ctrl-C): 0 of 2 runs are done" in err and len(waits) == 3, (len(waits), err)
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert read_rows(out) == []


def test_run_file_applies_values_through_the_checker(tmp_path):
    from aerohumanoid.mission.api import run_file
    from aerohumanoid.mission.errors import MissionInvalid

    file = write(tmp_path, WAIT)
    result = run_file(file, seed=4, values={"params.s": 0.3, "robot.payload_mass": 0.05},
                      report=tmp_path / "r.json")
    assert result.outcome == "succeeded" and result.report["robot_time"] == pytest.approx(0.31, abs=0.011)
    assert result.report["params"]["s"] == 0.3
    with pytest.raises(MissionInvalid, match="the mission has no parameter 'x'"):
        run_file(file, values={"params.x": 1})
    with pytest.raises(MissionInvalid, match="payload_mass"):
        run_file(file, values={"robot.payload_mass": -1.0})


def test_the_ray_runtime_env_ships_the_code_and_with_pip_the_base_dependencies(tmp_path):
    """What ``--ray`` hands Ray (tests/test_sweep_ray.py runs it on a head): a copy of the installed
    package for ``py_modules``, and for ``pip`` the project's base requirements as installed, no extra's;
    ``--ray-no-pip`` leaves ``pip`` out."""
    from importlib.metadata import requires

    from aerohumanoid.mission.sweep_pool import SUBPACKAGES, runtime_env

    with_pip = runtime_env(tmp_path / "a", pip=True)
    (mod,) = with_pip["py_modules"]
    assert Path(mod).name == "aerohumanoid" and all((Path(mod) / sub / "__init__.py").is_file() for sub in SUBPACKAGES)
    assert not list(Path(mod).rglob("__pycache__"))
    base = [r.split(";")[0].strip() for r in requires("aerohumanoid") or [] if "extra ==" not in r]
    assert with_pip["pip"] == base and any(r.startswith("pybullet") for r in base)
    assert not any(r.startswith("ray") for r in with_pip["pip"])  # the node's own Ray, never a second one
    assert set(runtime_env(tmp_path / "b", pip=False)) == {"py_modules"}


def test_a_sweep_of_many_runs_makes_each_task_only_when_it_is_sent(tmp_path, monkeypatch):
    """A task holds its run's mission text: made all at once, 100 000 runs took a minute before the
    first started. The pool gets them lazily; it is handed the sweep with at most one made."""
    from aerohumanoid.mission import sweep_pool

    s = Sweep.prepare(write(tmp_path, WAIT), parse_varies(["params.s=uniform(0.1, 0.2)"]), 100_000, seed=1,
                      out=tmp_path / "o")
    made = []
    task = s.task
    monkeypatch.setattr(s, "task", lambda i: made.append(i) or task(i))

    def pool(tasks, got, *, workers, execute_fn):
        assert len(tasks) == 100_000 and len(made) <= 1  # nothing made ahead but the check of the first
        queue = sweep_pool._Lazy(tasks)
        got({**execute(queue.popleft()), "run": 0})  # one run, then stop
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_pool, "run_local", pool)
    with pytest.raises(KeyboardInterrupt):
        s.run(workers=1)
    assert len(made) <= 3 and [r["run"] for r in read_rows(s.out)] == [0]


@pytest.mark.parametrize("name", ["runs.jsonl", "results.csv"])
def test_a_file_the_sweep_writes_that_is_not_a_regular_file_is_refused_before_any_run(tmp_path, capsys, name):
    """A FIFO as runs.jsonl hung the sweep; a folder as results.csv failed it after all its runs."""
    import os

    out = tmp_path / "out"
    out.mkdir()
    if name.endswith(".jsonl"):
        os.mkfifo(out / name)
    else:
        (out / name).mkdir()
    mission = tmp_path / "w.yaml"
    mission.write_text("mission: w\nsteps:\n  - wait: {seconds: 0.1}\n")
    assert main(["sweep", str(mission), "--runs", "1", "--workers", "1", "-o", str(out)]) == 2
    assert f"{name} there is not a regular file" in capsys.readouterr().err
