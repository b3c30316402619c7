"""The MCAP record written by a process of its own, off the control loop (docs/recording.md).

:class:`RecordProcess` is the runner observer ``mission run`` records with. It hands what the
in-process :class:`~aerohumanoid.mission.record.McapRecorder` would have logged to a child process
that runs that same recorder: the control loop only pickles each tick's row (in batches of
:data:`BATCH` rows, with the joints, setpoint and contacts on the state channels' ticks) and
writes it to a pipe without ever waiting for it (what the pipe cannot take yet waits in memory).
The JSON and protobuf encoding, the JPEG compression of the camera's frames and the file's writing
are the child's.

The child is in a session of its own: a terminal's Ctrl-C and a SIGTERM to the run do not reach it.
It ends when told to (the run ended or never started), or when the pipe closes under it (the run's
process died): either way it finishes the file, so even a killed run leaves a complete record.
Whatever goes wrong in it comes back as an error that drops this observer, with a line on the
run's console; the run goes on.
"""

from __future__ import annotations

import argparse
import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import time
from collections import deque
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from aerohumanoid.mission.record_options import STATE_RATE, _tap_detections, _untap_detections, state_every
from aerohumanoid.mission.signals import defer, resume

BATCH = 20
"""Rows per message to the child: one pickle and one write per 0.2 s of robot time."""
END_TIMEOUT = 60.0
"""s the run waits at its end for the child to finish the file."""
_HEADER = struct.Struct("<I")
_PIPE_SIZE = 1 << 20
"""bytes asked of Linux for the pipe to the child (F_SETPIPE_SZ; its default is 64 KiB)."""


def _frame(*msg: Any) -> bytes:
    """``msg`` as one message on the pipes: its pickle's length, then the pickle."""
    data = pickle.dumps(msg, protocol=pickle.HIGHEST_PROTOCOL)
    return _HEADER.pack(len(data)) + data


def _read_frame(fd: int) -> tuple[Any, ...] | None:
    """The next message :func:`_frame` wrote to ``fd`` (blocking); None at the pipe's end."""
    size = _read_exactly(fd, _HEADER.size)
    data = None if size is None else _read_exactly(fd, _HEADER.unpack(size)[0])
    return None if data is None else pickle.loads(data)


def _read_exactly(fd: int, n: int) -> bytes | None:
    data = b""
    while len(data) < n:
        chunk = os.read(fd, n - len(data))
        if not chunk:
            return None
        data += chunk
    return data


class RecordError(RuntimeError):
    """The record's process failed (the runner drops the observer and says this)."""


class RecordProcess:
    """A runner observer: the run's MCAP record at ``path``, written by a child process (module doc).
    ``images``, ``state_rate``: as :class:`~aerohumanoid.mission.record.McapRecorder`'s."""

    def __init__(self, path: str | Path, images: bool = True, *, state_rate: float = STATE_RATE) -> None:
        self.path = Path(path)
        self.images = images
        self.state_rate = state_rate
        self.counts: dict[str, int] = {}
        """topic → messages logged (from the child, once it has finished the file)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        to_child, self._out = os.pipe()
        self._back, from_child = os.pipe()
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "aerohumanoid.mission.record_process", str(to_child), str(from_child),
                 str(self.path), "1" if images else "0", repr(float(state_rate))],
                pass_fds=(to_child, from_child), start_new_session=True, stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        except BaseException:  # a Ctrl-C in the middle, say: a child, if made, sees the pipe close and goes
            os.close(self._out)
            os.close(self._back)
            raise
        finally:
            os.close(to_child)
            os.close(from_child)
        os.set_blocking(self._out, False)
        try:
            import fcntl

            fcntl.fcntl(self._out, getattr(fcntl, "F_SETPIPE_SZ", 1031), _PIPE_SIZE)
        except (ImportError, OSError):
            pass
        self._pending: deque[memoryview] = deque()
        """What the pipe has not taken yet, in order (the first one perhaps in part)."""
        self._rows: list[tuple[float, Any, Any]] = []
        self._every = 0
        self._tick = 0
        self.backend: Any = None
        self._done = False

    # ---- to the child ----
    def _send(self, *msg: Any) -> None:
        self._pending.append(memoryview(_frame(*msg)))  # one step: a Ctrl-C lands before it or after
        self._write()

    def _write(self, wait: bool = False) -> None:
        """Write what the pipe takes now (all of it, with ``wait``); a child gone is a RecordError."""
        try:
            while self._pending:
                full = False
                defer()  # a stop signal between a write and the note of what it took would send bytes twice
                try:
                    n = os.write(self._out, self._pending[0])
                    if n == len(self._pending[0]):
                        self._pending.popleft()
                    else:
                        self._pending[0] = self._pending[0][n:]
                except BlockingIOError:
                    if not wait:
                        return
                    full = True
                finally:
                    resume()
                if full:  # and waiting for it to take more: is the child still there?
                    self._reply(0.01)  # an error it sent, if any
                    if self._proc.poll() is not None:
                        raise BrokenPipeError
        except BrokenPipeError:
            raise RecordError(self._why_gone()) from None

    def _flush(self) -> None:
        if self._rows:
            defer()  # the batch is on its way or still here, not lost between the two
            try:
                rows, self._rows = self._rows, []
                self._send("ticks", rows)
            finally:
                resume()

    # ---- from the child ----
    def _reply(self, timeout: float) -> tuple[Any, ...] | None:
        """The child's message, if one comes within ``timeout`` s; its error raised as a RecordError."""
        if not select.select([self._back], [], [], timeout)[0]:
            return None
        msg = _read_frame(self._back)
        if msg is None:
            raise RecordError(self._why_gone())
        if msg[0] == "error":
            raise RecordError(f"the record's process failed: {msg[1]}")
        return msg

    def _why_gone(self) -> str:
        """Why the child is gone: the error it sent before it went, or its exit code."""
        try:
            code = self._proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            code = None
        try:
            msg = _read_frame(self._back) if select.select([self._back], [], [], 0)[0] else None
        except (OSError, pickle.UnpicklingError, EOFError):
            msg = None
        if msg is not None and msg[0] == "error":
            return f"the record's process failed: {msg[1]}"
        return f"the record's process ended (exit code {code}) before the run did"

    # ---- RunObserver ----
    def on_start(self, runner: Any) -> None:
        b = self.backend = runner.backend
        dt = float(runner.ctx.dt)
        self._every = state_every(dt, self.state_rate)  # the ticks the child publishes the state on
        try:
            row = b.telemetry()
        except Exception:  # then the child makes the channel from the first tick's row
            row = None
        self._send("start", {"t0": float(b.time), "epoch_ns": time.time_ns(), "dt": dt, "model": b.model,
                             "camera": getattr(b, "camera", None), "row": row, "mission": runner.mission.name,
                             "world": runner.mission.world})
        if self.images and hasattr(b, "image_hooks"):
            b.image_hooks.append(self._on_images)
        if getattr(b, "camera", None) is not None:
            _tap_detections(self._on_detections)

    def on_tick(self, t: float, row: Any) -> None:
        extra = None
        if self._every and self._tick % self._every == 0:
            b = self.backend
            contacts = b.contacts() if callable(getattr(b, "contacts", None)) else []
            extra = (dict(b.state().joints), b.setpoint, contacts)
        self._rows.append((t, dict(row), extra))
        self._tick += 1
        if len(self._rows) >= BATCH:
            self._flush()
        elif self._pending:
            self._write()

    def on_state(self, t: float, state: str) -> None:
        self._flush()
        self._send("on_state", t, state)

    def on_message(self, t: float, text: str) -> None:
        self._flush()
        self._send("on_message", t, text)

    def on_pause(self, t: float) -> None:
        self._flush()
        self._send("on_pause", t)

    def on_resume(self, t: float) -> None:
        self._flush()
        self._send("on_resume", t)

    def _on_images(self, t: float, left: Any, right: Any, T_world_left: Any) -> None:  # noqa: N803
        self._flush()
        self._send("images", t, left, right, T_world_left)

    def _on_detections(self, result: Any) -> None:
        markers = [{"id": int(d.id), "position": [float(v) for v in d.position], "rotation": [
            [float(v) for v in r] for r in d.rotation], "side_length": float(d.side_length),
            "distance": float(d.distance)} for d in result.markers]
        self._flush()
        self._send("detections", float(self.backend.time), markers)

    def on_end(self, report: dict[str, Any]) -> None:
        """Hand the report over and wait until the child has finished the file."""
        report["record"] = str(self.path)
        self._detach()
        self._flush()
        self._send("on_end", report)
        self._finish()

    def close(self) -> None:
        """Finish the file without a report (a run that never started, or one the CLI abandons)."""
        self._detach()
        if self._done:
            return
        try:
            self._flush()
            self._send("close")
            self._finish()
        except RecordError:
            pass

    def _finish(self) -> None:
        self._done = True
        try:
            self._write(wait=True)
            deadline = time.monotonic() + END_TIMEOUT
            while time.monotonic() < deadline:
                msg = self._reply(0.1)
                if msg is not None and msg[0] == "done":
                    self.counts = msg[1]
                    break
                if msg is None and self._proc.poll() is not None:
                    raise RecordError(self._why_gone())
            else:
                raise RecordError(f"the record's process did not finish the file within {END_TIMEOUT:g} s")
        finally:
            os.close(self._out)
            try:
                self._proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
            os.close(self._back)

    def _detach(self) -> None:
        b = self.backend
        if b is not None and self._on_images in getattr(b, "image_hooks", ()):
            b.image_hooks.remove(self._on_images)
        _untap_detections(self._on_detections)


# ---- the child -------------------------------------------------------------------------------------


class _Backend:
    """What the recorder reads of the run's backend, as the parent last sent it."""

    def __init__(self, start: dict[str, Any]) -> None:
        self.time = start["t0"]
        self.model = start["model"]
        self.camera = start["camera"]
        self._row = start["row"]
        self.joints: dict[str, float] = {}
        self.setpoint: Any = None
        self._contacts: list[tuple[str, float]] = []

    def telemetry(self) -> dict[str, Any]:
        if self._row is None:
            raise LookupError("no telemetry before the first tick")
        return dict(self._row)

    def state(self) -> Any:
        return self

    def contacts(self) -> list[tuple[str, float]]:
        return self._contacts


def _serve(fd_in: int, fd_out: int, path: str, images: bool, state_rate: float) -> int:
    import numpy as np

    from aerohumanoid.mission.record import McapRecorder

    def reply(*msg: Any) -> None:
        os.write(fd_out, _frame(*msg))

    rec: McapRecorder | None = None
    try:
        backend: Any = None
        while True:
            msg = _read_frame(fd_in)
            if msg is None:  # the run's process is gone: finish the file
                break
            kind, args = msg[0], msg[1:]
            if rec is None:  # a run that ends before it starts leaves no file
                if kind == "close":
                    break
                rec = McapRecorder(path, images=images, state_rate=state_rate)
                rec.tap_detections = False  # the run's process taps them and sends them here
            if kind == "ticks":
                for t, row, extra in args[0]:
                    if extra is not None:
                        backend.joints, backend.setpoint, backend._contacts = extra
                    backend.time = t
                    rec.on_tick(t, row)
            elif kind == "start":
                backend = _Backend(args[0])
                start = args[0]
                rec.on_start(SimpleNamespace(backend=backend, epoch_ns=start["epoch_ns"], ctx=SimpleNamespace(
                    dt=start["dt"]), mission=SimpleNamespace(name=start["mission"], world=start["world"])))
            elif kind == "images":
                rec._on_images(*args)
            elif kind == "detections":
                backend.time = args[0]
                markers = [SimpleNamespace(**{**m, "rotation": np.array(m["rotation"])}) for m in args[1]]
                rec._on_detections(SimpleNamespace(markers=markers))
            elif kind == "on_end":
                rec.on_end(args[0])
                break
            elif kind == "close":
                break
            else:
                getattr(rec, kind)(*args)
        if rec is not None:
            rec.close()
        reply("done", rec.counts if rec is not None else {})
        return 0
    except Exception as e:
        if rec is not None:
            try:
                rec.close()
            except Exception:
                pass
        reply("error", f"{type(e).__name__}: {e}")
        return 1


def main(argv: list[str] | None = None) -> int:
    for sig in (signal.SIGINT, signal.SIGHUP):  # a terminal's: the run's to act on, not ours
        signal.signal(sig, signal.SIG_IGN)
    ap = argparse.ArgumentParser(prog="aerohumanoid.mission.record_process")
    ap.add_argument("fd_in", type=int)
    ap.add_argument("fd_out", type=int)
    ap.add_argument("path")
    ap.add_argument("images", choices=("0", "1"))
    ap.add_argument("state_rate", type=float)
    a = ap.parse_args(argv)
    return _serve(a.fd_in, a.fd_out, a.path, a.images == "1", a.state_rate)


if __name__ == "__main__":
    sys.exit(main())
