"""The MCAP record of a run: read back with the ``mcap`` library, every channel and count checked
against what the run did (its CSV log, its report, the camera frames it took)."""

from __future__ import annotations

import csv
import io
import json
import math
import xml.etree.ElementTree as ET

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader
from rich.console import Console

from aerohumanoid.control.model import build_model
from aerohumanoid.control.params import load_robot_params
from aerohumanoid.mission.cli import main
from aerohumanoid.mission.compiler import compile_mission
from aerohumanoid.mission.language import load_mission
from aerohumanoid.mission.record import STATE_RATE, McapRecorder
from aerohumanoid.mission.runner import Runner

MODEL = build_model(load_robot_params())
WAIT = """\
mission: waiting
world: flat
steps:
  - wait: {seconds: 0.6}
  - wait: {seconds: 0.3}
    name: second
"""

LOOK = """\
mission: looking
world: wall
world_params:
  marker: {id: 7, size: 0.10, position: [0.9, 0.0, 0.36]}
steps:
  - wait: {seconds: 0.8}
"""


def read_mcap(path):
    """(summary, {topic: [(log_time, schema name, data bytes)]}, attachments, metadata)."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        out: dict[str, list] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((message.log_time, schema.name if schema else None, message.data))
        attachments = {a.name: a.data for a in reader.iter_attachments()}
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    return summary, out, attachments, metadata


def csv_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def entered(rows):
    """The states the run entered, in order, from the log's state column."""
    out = []
    for r in rows:
        if not out or out[-1] != r["state"]:
            out.append(r["state"])
    return out


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rec")
    (tmp / "wait.yaml").write_text(WAIT)
    rc = main(["run", str(tmp / "wait.yaml"), "--log", str(tmp / "run.csv"), "--report", str(tmp / "run.json")])
    return rc, tmp


def test_the_record_sits_beside_the_log_and_counts_match_the_run(cli_run):
    rc, tmp = cli_run
    assert rc == 0
    report = json.loads((tmp / "run.json").read_text())
    assert report["record"] == str(tmp / "run.mcap")
    rows = csv_rows(tmp / "run.csv")
    summary, msgs, attachments, metadata = read_mcap(tmp / "run.mcap")
    counts = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
    assert counts == {t: len(v) for t, v in msgs.items()}
    # one telemetry message per control tick, with the log's values
    assert counts["/robot/telemetry"] == len(rows)
    tel = [json.loads(d) for _, _, d in msgs["/robot/telemetry"]]
    assert [m["state"] for m in tel] == [r["state"] for r in rows]
    for m, r in zip(tel, rows, strict=True):
        assert m["t"] == pytest.approx(float(r["t"]), abs=1e-8)
        assert [m["x"], m["y"], m["z"]] == pytest.approx([float(r[k]) for k in "xyz"], rel=1e-7, abs=1e-9)
        assert m["x_des"] is None and r["x_des"] == "nan"  # rotors off: null, not NaN (JSON has none)
    # one state message per state entered
    states = [json.loads(d) for _, _, d in msgs["/mission/state"]]
    assert [s["state"] for s in states] == entered(rows) == ["wait_0", "second", "succeeded"]
    assert [s["previous"] for s in states] == [None, "wait_0", "second"]
    # the state channels at STATE_RATE of the 100 Hz ticks
    assert counts["/tf"] == counts["/robot/joints"] == counts["/robot/setpoint"] == counts["/robot/contacts"]
    assert counts["/tf"] == math.ceil(len(rows) / round(100 / STATE_RATE))
    events = [json.loads(d) for _, _, d in msgs["/mission/events"]]
    assert [e["event"] for e in events] == ["start", "end"]
    assert events[-1]["detail"]["outcome"] == report["outcome"] == "succeeded"
    assert "/mission/log" not in counts and report["messages"] == []  # wait says nothing
    assert metadata["run"]["outcome"] == "succeeded"
    assert json.loads(attachments["report.json"])["outcome"] == "succeeded"
    assert ET.fromstring(attachments["robot.urdf"]).tag == "robot"


def test_foxglove_schemas_and_times(cli_run):
    _, tmp = cli_run
    summary, msgs, _, _ = read_mcap(tmp / "run.mcap")
    schemas = {t: v[0][1] for t, v in msgs.items()}
    assert schemas["/tf"] == "foxglove.FrameTransforms"
    assert schemas["/robot/joints"] == "foxglove.JointStates"
    encodings = {c.topic: c.message_encoding for c in summary.channels.values()}
    assert encodings["/tf"] == "protobuf" and encodings["/robot/telemetry"] == "json"
    tel = msgs["/robot/telemetry"]
    times = np.array([t for t, _, _ in tel], dtype=np.int64)
    assert np.all(np.diff(times) > 0)
    ts = np.array([json.loads(d)["t"] for _, _, d in tel])
    assert np.diff(times) / 1e9 == pytest.approx(np.diff(ts), abs=1e-6)  # log time advances with robot time


def test_frame_tree_and_joints_decode_as_foxglove_messages(cli_run):
    """/tf and /robot/joints decoded with the schemas in the file (mcap-protobuf-support): world →
    flight_unit is the log's pose, every model link hangs under its parent at the logged joint angles."""
    from mcap_protobuf.decoder import DecoderFactory

    from aerohumanoid.mission.record import _quat_rpy

    _, tmp = cli_run
    rows = {round(float(r["t"]), 6): r for r in csv_rows(tmp / "run.csv")}
    tel_t = [json.loads(d)["t"] for _, _, d in read_mcap(tmp / "run.mcap")[1]["/robot/telemetry"]]
    with open(tmp / "run.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        tfs = [m for _, c, _, m in reader.iter_decoded_messages(topics=["/tf"])]
    with open(tmp / "run.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        joints = [m for _, c, _, m in reader.iter_decoded_messages(topics=["/robot/joints"])]
    model = MODEL
    for k, (tf, js) in enumerate(zip(tfs, joints, strict=True)):
        row = rows[round(tel_t[round(100 / STATE_RATE) * k], 6)]
        base = tf.transforms[0]
        assert (base.parent_frame_id, base.child_frame_id) == ("world", "flight_unit")
        assert [base.translation.x, base.translation.y, base.translation.z] == pytest.approx(
            [float(row[c]) for c in "xyz"], abs=1e-7)
        q = _quat_rpy(*(float(row[c]) for c in ("roll", "pitch", "yaw")))
        r = base.rotation
        assert [r.x, r.y, r.z, r.w] == pytest.approx(q, abs=1e-7)
        frames = {t.child_frame_id: t for t in tf.transforms[1:]}
        # the head camera's left frame (the model's); the right one needs the calibration, which a
        # mission that never looks does not load (docs/recording.md)
        assert {lk.name for lk in model.links[1:]} | {"camera_left"} == set(frames)
        for lk in model.links[1:]:
            assert frames[lk.name].parent_frame_id == lk.parent
        angles = {j.name: j.position for j in js.joints}
        assert set(angles) == {j.name for j in model.joints}
        knee = frames["l_shin"].rotation  # a pitch joint: rotation about y by the joint angle
        assert 2 * math.atan2(knee.y, knee.w) == pytest.approx(angles["l_shin"], abs=1e-9)


def test_record_and_no_record_options(tmp_path):
    (tmp_path / "wait.yaml").write_text(WAIT.replace("0.6", "0.1").replace("0.3", "0.1"))
    common = ["run", str(tmp_path / "wait.yaml"), "--log", str(tmp_path / "a.csv"),
              "--report", str(tmp_path / "a.json")]
    assert main([*common, "--record", str(tmp_path / "sub" / "x.mcap")]) == 0
    assert (tmp_path / "sub" / "x.mcap").stat().st_size > 0 and not (tmp_path / "a.mcap").exists()
    assert main([*common, "--no-record"]) == 0
    assert not (tmp_path / "a.mcap").exists() and "record" not in json.loads((tmp_path / "a.json").read_text())
    (tmp_path / "dir.mcap").mkdir()
    assert main([*common, "--record", str(tmp_path / "dir.mcap")]) == 2


class _Eyes:
    """Stands in for a behaviour that looks: every ``every`` ticks, a stereo pair and a detection,
    the way behaviors/perceive.py ``look`` does it (the recorder sees only the real calls)."""

    def __init__(self, backend, every: int = 20) -> None:
        from aerohumanoid.perception.stereo import StereoMarkerDetector

        self.backend, self.every, self.ticks = backend, every, 0
        self.detector = StereoMarkerDetector(backend.camera)
        self.frames: list[tuple[np.ndarray, np.ndarray]] = []
        self.seen: list[list[int]] = []

    def __call__(self) -> None:
        self.ticks += 1
        if self.ticks % self.every == 0:
            left, right = self.backend.stereo_images()
            self.frames.append((left, right))
            self.seen.append([d.id for d in self.detector.detect(left, right)])


class _Pauses:
    """An observer ahead of the recorder that adds the ``pauses`` the lead's runner will report."""

    def on_start(self, runner): ...
    def on_state(self, t, state): ...
    def on_tick(self, t, row): ...
    def on_message(self, t, text): ...

    def on_end(self, report):
        report["pauses"] = [{"start": 0.2, "end": 0.35}]


def _run_looking(tmp_path, images: bool):
    from aerohumanoid.perception import load_calibration
    from aerohumanoid.worlds import create

    m = load_mission("look.yaml", text=LOOK)
    backend = create(m.world, m.world_params, m.robot, 0, camera=load_calibration())
    eyes = _Eyes(backend)
    backend.tick_hooks.append(eyes)
    rec = McapRecorder(tmp_path / "look.mcap", images=images)
    try:
        result = Runner(compile_mission(m), backend, log_path=tmp_path / "look.csv",
                        console=Console(file=io.StringIO()), observers=[_Pauses(), rec]).run()
    finally:
        backend.close()
    return result, eyes


def test_camera_frames_and_detections_are_recorded_at_camera_rate(tmp_path):
    result, eyes = _run_looking(tmp_path, images=True)
    assert result.outcome == "succeeded"
    assert len(eyes.frames) >= 3 and any(7 in ids for ids in eyes.seen), eyes.seen  # the marker is in view
    _, msgs, _, _ = read_mcap(tmp_path / "look.mcap")
    for side, topic in enumerate(("/camera/left/image", "/camera/right/image")):
        images = msgs[topic]
        assert len(images) == len(eyes.frames)
        assert {s for _, s, _ in images} == {"foxglove.CompressedImage"}
        assert len(msgs[topic.replace("image", "calibration")]) == len(eyes.frames)
        # the JPEG is the rendered frame (compression changes grey levels by a few at most, on average)
        jpeg = _jpeg_payload(images[-1][2])
        decoded = cv2.cvtColor(cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        rendered = eyes.frames[-1][side][..., :3]
        assert decoded.shape == rendered.shape
        assert np.abs(decoded.astype(float) - rendered).mean() < 3.0
    camera_tf = {t.child_frame_id: t.parent_frame_id for tf in _tf_messages(tmp_path / "look.mcap")
                 for t in tf.transforms}
    assert camera_tf["camera_left"] == "head" and camera_tf["camera_right"] == "camera_left"  # with the camera
    detections = msgs["/perception/detections"]
    assert len(detections) == len(eyes.seen)
    assert [b"marker_7" in d for _, _, d in detections] == [7 in ids for ids in eyes.seen]
    events = [json.loads(d) for _, _, d in msgs["/mission/events"]]
    assert [(e["event"], round(t, 2)) for e, t in zip(events, _rel_times(msgs["/mission/events"]), strict=True)] == [
        ("start", 0.0), ("pause", 0.2), ("resume", 0.35), ("end", round(result.report["robot_time"], 2))]


def test_no_images_leaves_the_frames_out_but_keeps_detections(tmp_path):
    _, eyes = _run_looking(tmp_path, images=False)
    _, msgs, _, _ = read_mcap(tmp_path / "look.mcap")
    assert "/camera/left/image" not in msgs
    assert len(msgs["/perception/detections"]) == len(eyes.seen) > 0


def test_perception_is_left_as_it_was_after_a_run(tmp_path):
    from aerohumanoid.perception import stereo

    before, analyse = list(stereo._listeners), stereo.StereoMarkerDetector.analyse
    _run_looking(tmp_path, images=False)
    assert stereo._listeners == before and stereo.StereoMarkerDetector.analyse is analyse


def _tf_messages(path):
    from mcap_protobuf.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [m for _, _, _, m in reader.iter_decoded_messages(topics=["/tf"])]


def _rel_times(messages):
    t0 = messages[0][0]
    return [(t - t0) / 1e9 for t, _, _ in messages]


def _jpeg_payload(data: bytes) -> bytes:
    """The JPEG inside a protobuf foxglove.CompressedImage: from its SOI to its EOI marker."""
    start, end = data.index(b"\xff\xd8\xff"), data.rindex(b"\xff\xd9")
    return data[start:end + 2]


def test_rotation_matrices_become_scipys_quaternions():
    from scipy.spatial.transform import Rotation

    from aerohumanoid.mission.record import matrix_quaternion

    turns = [np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])]
    for R in [*Rotation.random(200, random_state=1).as_matrix(), *turns]:
        a, b = np.array(matrix_quaternion(R)), Rotation.from_matrix(R).as_quat()
        assert min(np.abs(a - b).max(), np.abs(a + b).max()) < 1e-9


def test_an_observer_that_raises_is_dropped_and_the_run_goes_on(tmp_path):
    from stub_robot import StubRobot

    class Broken(_Pauses):
        ticks = 0

        def on_tick(self, t, row):
            Broken.ticks += 1
            if Broken.ticks == 3:
                raise ValueError("disk full")

    out = io.StringIO()
    rec = McapRecorder(tmp_path / "s.mcap", images=False)
    result = Runner(compile_mission(load_mission("w.yaml", text=WAIT.replace("world: flat\n", ""))), StubRobot(),
                    log_path=tmp_path / "s.csv", console=Console(file=out, width=200),
                    observers=[Broken(), rec]).run()
    assert result.outcome == "succeeded" and Broken.ticks == 3
    assert "observer Broken dropped: ValueError in on_tick: disk full" in out.getvalue()
    _, msgs, _, _ = read_mcap(tmp_path / "s.mcap")
    assert len(msgs["/robot/telemetry"]) == len(csv_rows(tmp_path / "s.csv"))
