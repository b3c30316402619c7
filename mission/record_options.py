"""What ``mission run`` records and serves, chosen without loading the Foxglove SDK (docs/recording.md).

The default record is written by a process of its own (mission/record_process.py), which loads the
SDK there: the run's own process imports it (~50 ms of start-up, docs/architecture.md "Start-up")
only for ``--live``, which publishes from it. :mod:`aerohumanoid.mission.record` has the channels.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from aerohumanoid.mission.argtypes import whole_number

if TYPE_CHECKING:
    from aerohumanoid.mission.record import FoxglovePublisher
    from aerohumanoid.mission.runner import RunObserver

STATE_RATE = 25.0
"""Hz, rate of the frame transforms, joint states, setpoint and contact channels (the telemetry
channel has every control tick); bench/bench_record.py measures what each costs."""


def _tap_detections(listener: Callable[[Any], None]) -> None:
    """Have ``listener(result)`` called with every result perception hands a behaviour while recording
    (``StereoMarkerDetector.detect``, or a detection made off the loop when the loop takes it); nothing
    extra is detected."""
    try:
        from aerohumanoid.perception.stereo import add_listener
    except ImportError:  # no OpenCV: no detections either
        return
    add_listener(listener)


def _untap_detections(listener: Callable[[Any], None]) -> None:
    stereo = sys.modules.get("aerohumanoid.perception.stereo")  # not loaded: never tapped (nor OpenCV loaded)
    if stereo is not None:
        stereo.remove_listener(listener)


def state_every(dt: float, state_rate: float) -> int:
    """Every how many control ticks of ``dt`` s the state channels publish at ``state_rate`` Hz (0: never)."""
    return max(1, round(1.0 / (dt * state_rate))) if state_rate > 0 else 0


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """``--record``, ``--no-record``, ``--no-images``, ``--live``, ``--live-port`` of ``mission run``."""
    p.add_argument("--record", metavar="PATH", help="MCAP record (default: beside the log, .mcap)")
    p.add_argument("--no-record", action="store_true", help="write no MCAP record")
    p.add_argument("--no-images", action="store_true", help="leave the camera images out of the record")
    p.add_argument("--live", action="store_true", help="serve the run live to Foxglove (WebSocket, loopback)")
    p.add_argument("--live-port", type=whole_number(0, 65535), default=8765, metavar="PORT",
                   help="port of --live (default 8765)")


def build_observers(args: argparse.Namespace, log_path: Path) -> tuple[list[RunObserver], str | None]:
    """The observers ``mission run`` asks for, or ([], why not) (an unwritable record, a busy port).
    The live server is started before the record is opened: a busy port leaves any file as it was."""
    observers: list[Any] = []
    images = not getattr(args, "no_images", False)
    live = getattr(args, "live", False)
    path = None
    if not getattr(args, "no_record", False):
        path = Path(args.record) if getattr(args, "record", None) else log_path.with_suffix(".mcap")
        if path.is_dir():
            return [], f"cannot write {path}: it is a directory"
        if path.resolve() == log_path.resolve():
            return [], f"the record and the log cannot both be {path}"
    server: Any = None
    if live:
        import foxglove

        from aerohumanoid.mission.live import LiveServer

        context = foxglove.Context()
        try:
            server = LiveServer(context, port=args.live_port)
        except Exception as e:
            return [], f"cannot serve --live on port {args.live_port}: {e}"
    publisher: FoxglovePublisher | None = None
    if path is not None:
        try:  # its own process, unless --live shares it with the live server
            if live:
                from aerohumanoid.mission.record import McapRecorder

                publisher = McapRecorder(path, images=images, context=context)
                observers.append(publisher)
            else:
                from aerohumanoid.mission.record_process import RecordProcess

                observers.append(RecordProcess(path, images=images))
        except Exception as e:
            if server is not None:
                server.stop()
            return [], f"cannot write {path}: {e}"
    if live:
        if publisher is None:
            from aerohumanoid.mission.record import FoxglovePublisher

            observers.append(FoxglovePublisher(context, images=images))
        observers.append(server)  # last: it stops at the end
    return observers, None
