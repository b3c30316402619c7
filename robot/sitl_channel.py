"""The runner's side of the SITL's servo and motion-capture channel (docs/robot.md, "The SITL channel").

:class:`SitlServoBus` is a :class:`~aerohumanoid.robot.devices.ServoBus` and :class:`SitlMocap` a
:class:`~aerohumanoid.robot.devices.MocapSource`, over the JSON-lines TCP channel that
``mission sitl`` serves in place of the H7 board and the mocap server.
"""

from __future__ import annotations

import json
import socket
import time
from collections.abc import Mapping
from typing import Any
from urllib.parse import urlparse

import numpy as np

from aerohumanoid.robot.devices import RigidBodyPose


def _address(url: str) -> tuple[str, int]:
    u = urlparse(url)
    if u.scheme != "tcp" or not u.hostname or not u.port:
        raise ValueError(f"a SITL channel address is tcp://HOST:PORT, got {url!r}")
    return u.hostname, u.port


class _Channel:
    def __init__(self, url: str, device: str) -> None:
        self.url = url
        self.device = device
        self.sock: socket.socket | None = None
        self.buf = b""
        self.latest: dict[str, Any] | None = None
        self.latest_t = -1.0
        """time.monotonic() when ``latest`` came."""
        self.replies: list[dict[str, Any]] = []

    def connect(self, timeout: float = 3.0) -> None:
        self.sock = socket.create_connection(_address(self.url), timeout=timeout)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.sock.setblocking(False)
        self.send({"device": self.device})

    def send(self, obj: dict[str, Any]) -> None:
        if self.sock is None:
            raise ConnectionError(f"{self.device} channel {self.url} is not connected")
        data = json.dumps(obj, separators=(",", ":")).encode() + b"\n"
        self.sock.setblocking(True)
        try:
            self.sock.sendall(data)
        finally:
            self.sock.setblocking(False)

    def poll(self) -> None:
        if self.sock is None:
            return
        while True:
            try:
                data = self.sock.recv(1 << 20)
            except (BlockingIOError, InterruptedError):
                return
            if not data:
                raise ConnectionError(f"{self.device} channel {self.url} closed by the robot")
            self.buf += data
            *lines, self.buf = self.buf.split(b"\n")
            for line in lines:
                msg = json.loads(line)
                if "t" in msg:
                    self.latest, self.latest_t = msg, time.monotonic()
                else:
                    self.replies.append(msg)

    def request(self, obj: dict[str, Any], key: str, timeout: float = 2.0) -> dict[str, Any]:
        self.replies.clear()
        self.send(obj)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.poll()
            for r in self.replies:
                if key in r:
                    return r
            time.sleep(0.005)
        raise TimeoutError(f"{self.device} channel {self.url}: no answer to {obj.get('op')!r}")

    def wait_state(self, timeout: float = 2.0) -> dict[str, Any]:
        end = time.monotonic() + timeout
        while self.latest is None and time.monotonic() < end:
            self.poll()
            time.sleep(0.005)
        if self.latest is None:
            raise TimeoutError(f"{self.device} channel {self.url}: no state within {timeout:g} s")
        return self.latest

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()
            self.sock = None


class SitlServoBus:
    """The SITL's servos and heel force sensors."""

    def __init__(self, url: str) -> None:
        self._ch = _Channel(url, "servos")

    def connect(self) -> None:
        self._ch.connect()
        self._ch.wait_state()

    def missing(self) -> list[str]:
        return list(self._ch.request({"op": "missing"}, "missing")["missing"])

    def read_joints(self) -> dict[str, float]:
        self._ch.poll()
        return dict(self._ch.latest["joints"]) if self._ch.latest else {}

    def send_joints(self, targets: Mapping[str, float], speed: float | None = None) -> None:
        self._ch.send({"op": "joints", "targets": {k: float(v) for k, v in targets.items()}, "speed": speed})

    def set_hold(self, hold: bool) -> None:
        self._ch.send({"op": "hold", "hold": hold})

    def set_grippers(self, closed: bool) -> None:
        self._ch.send({"op": "grippers", "closed": closed})

    def read_foot_forces(self) -> tuple[float, float]:
        self._ch.poll()
        if not self._ch.latest:
            return (0.0, 0.0)
        left, right = self._ch.latest["feet"]
        return float(left), float(right)

    def close(self) -> None:
        self._ch.close()


class SitlMocap:
    """The SITL's motion capture: every tracked rigid body's latest pose."""

    def __init__(self, url: str) -> None:
        self._ch = _Channel(url, "mocap")

    def connect(self) -> None:
        self._ch.connect()
        self._ch.wait_state()

    def poses(self) -> dict[str, RigidBodyPose]:
        self._ch.poll()
        msg, t = self._ch.latest, self._ch.latest_t
        if not msg:
            return {}
        return {name: RigidBodyPose(np.array(b["p"], float), np.array(b["q"], float), t)
                for name, b in msg["bodies"].items()}

    def close(self) -> None:
        self._ch.close()
