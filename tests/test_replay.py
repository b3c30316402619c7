"""``mission run --replay REPORT``: a run's report keeps what it needs to be run again (seed,
overrides, the mission file and its hash), and the replay runs it again to the same log."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from aerohumanoid.mission.cli import main

WAIT = "mission: waiting\nworld: flat\nparams: {t: 0.5}\nsteps:\n  - wait: {seconds: \"${t}\"}\n"


def _run(tmp_path: Path, name: str, *args: str) -> tuple[int, Path, Path]:
    log, report = tmp_path / f"{name}.csv", tmp_path / f"{name}.json"
    rc = main(["run", *args, "--log", str(log), "--report", str(report), "--no-record"])
    return rc, log, report


@pytest.fixture
def first(tmp_path):
    mission = tmp_path / "w.yaml"
    mission.write_text(WAIT, encoding="utf-8")
    rc, log, report = _run(tmp_path, "a", str(mission), "--seed", "5", "--set", "t=0.3")
    assert rc == 0
    return mission, log, report


def test_a_replay_runs_the_same_file_seed_and_overrides_to_the_same_log(tmp_path, first, capsys):
    mission, log, report = first
    run = json.loads(report.read_text())["run"]
    assert run["seed"] == 5 and run["set"] == ["t=0.3"] and run["file"] == str(mission) and run["robot"] is None
    assert len(run["file_sha256"]) == 64
    rc, again, again_report = _run(tmp_path, "b", "--replay", str(report))
    assert rc == 0
    assert again.read_bytes() == log.read_bytes()  # the same noise, the same 0.3 s
    assert json.loads(again_report.read_text())["robot_time"] == pytest.approx(0.3, abs=0.011)
    rc, other, _ = _run(tmp_path, "c", str(mission), "--set", "t=0.3")  # seed 0: other noise
    assert rc == 0 and other.read_bytes() != log.read_bytes()
    assert "warning" not in capsys.readouterr().err


def test_a_changed_mission_file_is_replayed_as_it_is_now_after_a_warning(tmp_path, first, capsys):
    mission, _, report = first
    mission.write_text(WAIT.replace("waiting", "waiting_longer"), encoding="utf-8")
    rc, _, again = _run(tmp_path, "b", "--replay", str(report))
    assert rc == 0
    assert "has changed since the run" in capsys.readouterr().err
    assert json.loads(again.read_text())["mission"] == "waiting_longer"


def test_what_cannot_be_replayed_is_said_in_one_line_with_exit_2(tmp_path, first, capsys):
    mission, _, report = first
    for extra in ([str(mission)], ["--seed", "1"], ["--set", "t=1"]):
        assert main(["run", "--replay", str(report), *extra]) == 2
        assert "give none of them" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{\n  'seed': 1}\n", encoding="utf-8")
    assert main(["run", "--replay", str(bad)]) == 2
    assert capsys.readouterr().err.startswith(f"{bad}:2:3: error: not a JSON report")
    old = tmp_path / "old.json"
    old.write_text(json.dumps({"mission": "waiting", "outcome": "succeeded"}), encoding="utf-8")
    assert main(["run", "--replay", str(old)]) == 2
    assert "no 'run' section" in capsys.readouterr().err
    assert main(["run", "--replay", str(tmp_path / "missing.json")]) == 2
    assert capsys.readouterr().err.startswith(f"{tmp_path / 'missing.json'}:1:1: error: cannot read the file")
    data = json.loads(report.read_text())
    data["run"]["file"] = data["run"]["file_absolute"] = str(tmp_path / "gone.yaml")
    report.write_text(json.dumps(data), encoding="utf-8")
    assert main(["run", "--replay", str(report)]) == 2
    assert "is gone" in capsys.readouterr().err
    assert main(["run"]) == 2
    assert "needs a mission FILE" in capsys.readouterr().err


def test_a_report_that_is_a_device_a_pipe_or_damaged_is_refused_without_reading_it_all(tmp_path, first, capsys):
    """/dev/zero would be read without end, a FIFO would wait for a writer; a report's seed is checked
    as --seed is; JSON nested past Python's recursion limit is not a report."""
    import os

    _, _, report = first
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    for path in ("/dev/zero", str(fifo)):
        assert main(["run", "--replay", path]) == 2
        assert "not a regular file (a run's report is a JSON file)" in capsys.readouterr().err
    data = json.loads(report.read_text())
    for seed in (-5, True, 2**70, "5"):
        data["run"]["seed"] = seed
        report.write_text(json.dumps(data), encoding="utf-8")
        assert main(["run", "--replay", str(report)]) == 2
        assert "'run.seed' must be a whole number from 0 to 2**32 - 1" in capsys.readouterr().err
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100000 + "]" * 100000, encoding="utf-8")
    assert main(["run", "--replay", str(deep)]) == 2
    assert "not a run's report (RecursionError" in capsys.readouterr().err


def test_a_long_runs_report_of_megabytes_is_replayed(tmp_path, first):
    """A report holds every step's record and message: a long run's may pass the 1 MiB a mission file
    may have, and is still a report."""
    _, _, report = first
    data = json.loads(report.read_text())
    data["messages"] = [{"t": 0.0, "message": "x" * 1000}] * 2000  # 2 MB
    report.write_text(json.dumps(data), encoding="utf-8")
    rc, _, _ = _run(tmp_path, "big", "--replay", str(report))
    assert rc == 0
