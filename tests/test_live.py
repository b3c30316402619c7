"""``mission run --live``: foxglove-sdk's WebSocket server on loopback, read by a real WebSocket client
(``websockets``) speaking Foxglove's WebSocket protocol: it advertises the record's channels and
streams the run's messages as they happen."""

from __future__ import annotations

import csv
import io
import json
import struct
import threading
import time

import pytest
from rich.console import Console
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from aerohumanoid.mission.compiler import compile_mission
from aerohumanoid.mission.language import load_mission
from aerohumanoid.mission.live import LiveServer
from aerohumanoid.mission.record import FoxglovePublisher
from aerohumanoid.mission.record_options import build_observers
from aerohumanoid.mission.runner import Runner

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
"""foxglove-sdk ≥ 0.30 speaks foxglove.sdk.v1 (the successor of foxglove.websocket.v1)."""
MISSION = """\
mission: live
world: flat
steps:
  - wait: {seconds: 0.8}
  - wait: {seconds: 0.2}
    name: last
"""
STATIC_TOPICS = {"/mission/state", "/mission/events", "/mission/log", "/tf", "/robot/joints", "/robot/setpoint",
                 "/robot/contacts", "/perception/detections", "/camera/left/image", "/camera/right/image",
                 "/camera/left/calibration", "/camera/right/calibration"}


def _json_ops(ws, until: set[str], timeout: float = 5.0) -> dict[str, list[dict]]:
    """JSON messages by op until every op in ``until`` was seen."""
    ops: dict[str, list[dict]] = {}
    while not until <= set(ops):
        msg = ws.recv(timeout=timeout)
        if isinstance(msg, str):
            d = json.loads(msg)
            ops.setdefault(d["op"], []).append(d)
    return ops


def _subscribe(ws, sub: int, channel: int) -> None:
    ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": sub, "channelId": channel}]}))


def _wait_subscribed(ws, pub: FoxglovePublisher) -> None:
    """Subscribing has no reply: log probe events on /mission/events until one arrives."""
    for _ in range(50):
        pub.on_event(0.0, "probe")
        try:
            msg = ws.recv(timeout=0.1)
        except TimeoutError:
            continue
        if isinstance(msg, bytes):
            return
    raise AssertionError("the subscription never took effect")


def test_server_advertises_the_channels_on_loopback():
    pub = FoxglovePublisher()
    server = LiveServer(pub.context, port=0)  # the OS picks a free port
    try:
        assert server.host == "127.0.0.1" and server.port > 0
        with connect(f"ws://127.0.0.1:{server.port}", subprotocols=SUBPROTOCOLS, open_timeout=5) as ws:
            assert ws.subprotocol in SUBPROTOCOLS
            ops = _json_ops(ws, {"serverInfo", "advertise"})
        assert ops["serverInfo"][0]["name"] == "aerohumanoid"
        channels = {c["topic"]: c for c in ops["advertise"][0]["channels"]}
        assert set(channels) == STATIC_TOPICS
        assert channels["/tf"]["schemaName"] == "foxglove.FrameTransforms"
        assert channels["/camera/left/image"]["schemaName"] == "foxglove.CompressedImage"
        assert channels["/mission/log"]["schemaName"] == "foxglove.Log"
        assert channels["/perception/detections"]["schemaName"] == "foxglove.SceneUpdate"
        assert channels["/mission/state"]["encoding"] == "json"
    finally:
        server.stop()


@pytest.mark.realtime  # a paced run: its telemetry subscription must come while it runs
def test_a_running_mission_streams_its_states_and_ticks(tmp_path):
    pub = FoxglovePublisher()
    server = LiveServer(pub.context, port=0)
    m = load_mission("live.yaml", text=MISSION)
    from aerohumanoid.worlds import create

    backend = create(m.world, m.world_params, m.robot, 0)
    runner = Runner(compile_mission(m), backend, log_path=tmp_path / "live.csv", console=Console(file=io.StringIO()),
                    realtime=True, observers=[pub, server])
    got: dict[str, list[bytes]] = {"/mission/state": [], "/robot/telemetry": [], "/mission/events": []}
    try:
        with connect(f"ws://127.0.0.1:{server.port}", subprotocols=SUBPROTOCOLS, open_timeout=5) as ws:
            channels = {c["topic"]: c["id"] for c in _json_ops(ws, {"advertise"})["advertise"][0]["channels"]}
            subs = {1: "/mission/state", 3: "/mission/events"}
            for sub, topic in subs.items():
                _subscribe(ws, sub, channels[topic])
            _wait_subscribed(ws, pub)
            thread = threading.Thread(target=runner.run)
            thread.start()
            retries, telemetry_id = 0, -1
            while True:
                try:
                    msg = ws.recv(timeout=1.0)
                except TimeoutError:
                    if not thread.is_alive():
                        break
                    continue
                except ConnectionClosed:  # the run ended: the server stops
                    break
                if isinstance(msg, str):
                    d = json.loads(msg)
                    for c in d.get("channels", []) if d["op"] == "advertise" else []:
                        if c["topic"] == "/robot/telemetry":  # created when the run starts: subscribe then
                            subs[2], telemetry_id = c["topic"], c["id"]
                            _subscribe(ws, 2, telemetry_id)
                    if d["op"] == "status" and "Unknown channel" in d.get("message", "") and retries < 200:
                        # foxglove-sdk 0.30 may take a subscribe that follows an advertise at once before it
                        # knows the channel for this client; a client tries again, after a moment (at once,
                        # all the retries once went by before the server knew it, on a loaded machine)
                        retries += 1
                        time.sleep(0.005)
                        _subscribe(ws, 2, telemetry_id)
                    continue
                assert msg[0] == 1  # message data: op, subscription id (u32), time (u64), payload
                sub, _ = struct.unpack_from("<IQ", msg, 1)
                got[subs[sub]].append(msg[13:])
            thread.join()
    finally:
        backend.close()
        server.stop()
    with open(tmp_path / "live.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    states = [json.loads(d)["state"] for d in got["/mission/state"]]
    assert states == ["wait_0", "last", "succeeded"]
    assert [e for d in got["/mission/events"] if (e := json.loads(d)["event"]) != "probe"] == ["start", "end"]
    ticks = [json.loads(d)["t"] for d in got["/robot/telemetry"]]
    # subscribed while the run went on: how soon after the channel's advertise depends on the SDK and the
    # load (0.80 s into the 1 s run once, on a loaded 2-core machine), so no more than a tenth is asked for
    assert len(ticks) >= 10, (len(ticks), len(rows))
    tail = [float(r["t"]) for r in rows[-len(ticks):]]
    assert ticks == pytest.approx(tail, abs=1e-8)  # every tick since subscribing, in order, none lost


def test_busy_port_is_an_error_before_the_robot_moves(tmp_path):
    pub = FoxglovePublisher()
    server = LiveServer(pub.context, port=0)
    try:
        class Args:
            no_record, record, no_images, live, live_port = True, None, False, True, server.port

        observers, problem = build_observers(Args(), tmp_path / "x.csv")
        assert observers == [] and problem is not None and str(server.port) in problem
        Args.no_record, Args.record = False, str(tmp_path / "kept.mcap")  # an earlier run's record
        (tmp_path / "kept.mcap").write_bytes(b"an earlier record")
        observers, problem = build_observers(Args(), tmp_path / "x.csv")
        assert observers == [] and problem is not None and str(server.port) in problem
        assert (tmp_path / "kept.mcap").read_bytes() == b"an earlier record"  # untouched, not emptied
        assert sorted(p.name for p in tmp_path.iterdir()) == ["kept.mcap"]
    finally:
        server.stop()
