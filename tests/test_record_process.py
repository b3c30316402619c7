"""The MCAP record written by a process of its own (mission/record_process.py): the same messages as the
in-process recorder, a complete file after the run is killed or interrupted, and a run that goes on
when the record's process dies."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from aerohumanoid.mission import record, record_process
from aerohumanoid.mission.cli import main

WAIT = """\
mission: waiting
world: flat
steps:
  - wait: {seconds: 0.6}
  - wait: {seconds: "${s}"}
    name: second
params: {s: 0.3}
"""


def _clear_stamps(message) -> None:
    """Every ``timestamp`` of a decoded protobuf message cleared (they are the wall clock's date)."""
    for field, value in list(message.ListFields()):
        if field.name == "timestamp":
            message.ClearField(field.name)
        elif field.message_type is not None:
            for m in value if hasattr(value, "add") or isinstance(value, list) else [value]:
                _clear_stamps(m)


def _messages(path: Path) -> dict[str, list[bytes]]:
    """topic → each message's data; protobuf ones decoded, stamps cleared and encoded again."""
    out: dict[str, list[bytes]] = {}
    factory, decoders = DecoderFactory(), {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            data = message.data
            if channel.message_encoding == "protobuf":
                decode = decoders.get(schema.id) or decoders.setdefault(
                    schema.id, factory.decoder_for(channel.message_encoding, schema))
                decoded = decode(data)
                _clear_stamps(decoded)
                data = decoded.SerializeToString()
            out.setdefault(channel.topic, []).append(data)
    return out


def _run(tmp_path: Path, name: str, *extra: str) -> tuple[int, dict]:
    file = tmp_path / "wait.yaml"
    file.write_text(WAIT)
    rc = main(["run", str(file), "--log", str(tmp_path / f"{name}.csv"), "--report", str(tmp_path / f"{name}.json"),
               *extra])
    return rc, json.loads((tmp_path / f"{name}.json").read_text())


def test_the_record_process_writes_what_the_in_process_recorder_writes(tmp_path, monkeypatch):
    """Message for message, on every channel, the same as McapRecorder in the run's own process, but for
    the stamps (the wall clock's date at the start)."""
    rc, report = _run(tmp_path, "child")
    assert rc == 0 and report["record"] == str(tmp_path / "child.mcap")
    monkeypatch.setattr(record_process, "RecordProcess",
                        lambda path, images=True: record.McapRecorder(path, images=images))
    assert _run(tmp_path, "here")[0] == 0
    child, here = _messages(tmp_path / "child.mcap"), _messages(tmp_path / "here.mcap")
    ticks = (tmp_path / "child.csv").read_text().count("\n") - 1  # the log's rows, under its header
    assert set(child) == set(here) and len(child["/robot/telemetry"]) == ticks > 80
    for topic in here:
        assert child[topic] == here[topic], topic


def _wait_for_rows(log: Path, rows: int, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        try:  # not there yet, or `mission run`'s write probe of it (mission/outputs.py) just removed it
            if log.read_text().count("\n") > rows:  # the probe's file has 4 lines
                return
        except FileNotFoundError:
            pass
        time.sleep(0.05)
    raise AssertionError(f"the run wrote no {rows} rows (exit {proc.poll()})")


def _summary(path: Path, timeout: float = 30.0):
    """The finished file's summary, once its writer has finished it (None: it never did)."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            with open(path, "rb") as f:
                summary = make_reader(f).get_summary()
            if summary is not None:
                return summary
        except Exception:
            pass
        if time.monotonic() > deadline:
            return None
        time.sleep(0.1)


@pytest.fixture
def spawn(tmp_path: Path) -> Iterator[Callable[[], tuple[subprocess.Popen, Path]]]:
    """Start `mission run` of a 900 s wait (tens of seconds of wall time at any speed: a stop sent late
    still lands in the run) in a session of its own; one a failed test left running is killed."""
    procs: list[subprocess.Popen] = []

    def start() -> tuple[subprocess.Popen, Path]:
        file = tmp_path / "wait.yaml"
        file.write_text(WAIT)
        log = tmp_path / "run.csv"
        proc = subprocess.Popen([sys.executable, "-m", "aerohumanoid.mission.entry", "run", str(file), "--set",
                                 "s=900", "--log", str(log), "--report", str(tmp_path / "run.json")],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
        procs.append(proc)
        return proc, log

    yield start
    for proc in procs:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()


def test_a_killed_run_still_leaves_a_complete_record(tmp_path, spawn):
    """SIGKILL of the run's process (nothing of it runs again): its record's process sees the pipe close
    and finishes the file, summary and all, with every tick it had been sent."""
    proc, log = spawn()
    _wait_for_rows(log, 150, proc)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=30)
    summary = _summary(tmp_path / "run.mcap")
    assert summary is not None, "the record was left unfinished"
    counts = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
    assert counts["/robot/telemetry"] >= 100 and counts["/mission/state"] >= 1


def test_a_ctrl_c_aborts_the_run_and_its_record_ends_with_it(tmp_path, spawn):
    """Ctrl-C to the whole process group, as a terminal sends it: the run aborts through its fallback, and
    the record (its process in a session of its own) takes the run to its end: an ``end`` event with
    the outcome, and as many telemetry messages as the log has rows."""
    proc, log = spawn()
    _wait_for_rows(log, 150, proc)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, err
    with open(tmp_path / "run.mcap", "rb") as f:
        reader = make_reader(f)
        events = [json.loads(m.data) for _, c, m in reader.iter_messages(topics=["/mission/events"])]
    with open(tmp_path / "run.mcap", "rb") as f:
        ticks = sum(1 for _ in make_reader(f).iter_messages(topics=["/robot/telemetry"]))
    assert events[-1]["event"] == "end" and events[-1]["detail"]["outcome"] == "aborted", events
    assert ticks == log.read_text().count("\n") - 1  # the header line


def test_a_record_process_that_dies_drops_the_record_not_the_run(tmp_path, monkeypatch, capsys):
    start = record_process.RecordProcess.on_start

    def dies(self, runner):
        start(self, runner)
        self._proc.kill()

    monkeypatch.setattr(record_process.RecordProcess, "on_start", dies)
    rc, report = _run(tmp_path, "run", "--set", "s=1.0")
    assert rc == 0 and report["outcome"] == "succeeded"
    out = capsys.readouterr().out
    assert "observer RecordProcess dropped: RecordError" in out and "the record's process ended" in out, out


@pytest.mark.parametrize("images", [True, False])
def test_closing_the_record_of_a_run_that_never_started_ends_its_process(tmp_path, images):
    """What the CLI does when a run is refused or interrupted before its first tick: by the time close()
    returns, the process has exited, and it has written no file (nor does one whose pipe closes first)."""
    rec = record_process.RecordProcess(tmp_path / "r.mcap", images=images)
    rec.close()
    assert rec._proc.poll() == 0 and not (tmp_path / "r.mcap").exists()
    rec.close()  # again: nothing more to do
    gone = record_process.RecordProcess(tmp_path / "g.mcap", images=images)
    os.close(gone._out)  # as when the run's process dies before its first tick
    assert gone._proc.wait(timeout=30) == 0 and not (tmp_path / "g.mcap").exists()
    os.close(gone._back)


def test_an_error_in_the_record_process_comes_back_saying_what_it_was(tmp_path):
    """The child's recorder raises on a message (a time that is not a number): the child says why and
    ends, and the run's side raises that (the runner then drops the observer and prints it)."""
    rec = record_process.RecordProcess(tmp_path / "r.mcap")
    rec._send("on_state", "not a time", "s")
    with pytest.raises(record_process.RecordError, match="the record's process failed: TypeError"):
        rec.on_end({})
    assert rec._proc.poll() == 1
