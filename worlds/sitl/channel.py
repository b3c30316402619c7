"""The SITL's thin channel for the H7 board's servos and the motion capture (docs/robot.md, "The SITL channel").

Emulating the H7 board's memory map (what rcb4 talks to) or a mocap vendor's protocol (what
motioncapture talks to) is not worth it; the seam is the driver interface just below them
(:class:`~aerohumanoid.robot.devices.ServoBus`, :class:`~aerohumanoid.robot.devices.MocapSource`).
This serves those over TCP on loopback, one JSON object a line:

- the client's first line names its device: ``{"device": "servos"}`` or ``{"device": "mocap"}``;
- every tick the server sends the device's state: servos ``{"t", "joints": {name: rad},
  "feet": [N, N]}`` (a servo that does not answer is absent), mocap ``{"t", "bodies": {name:
  {"p": [x, y, z], "q": [x, y, z, w]}}}`` (an untracked body is absent);
- a servos client sends ``{"op": "joints", "targets": {name: rad}, "speed": rad/s | null}``,
  ``{"op": "grippers", "closed": bool}``, ``{"op": "hold", "hold": bool}`` and
  ``{"op": "missing"}``, answered by ``{"missing": [names]}``.

The servos start free, as the board's are at power-up: joint targets are dropped (as rcb4 drops
them for a free servo) until a client holds them. The simulated joints keep their posture meanwhile
(the SITL's robot does not fold; docs/robot.md, "Servo hold").
"""

from __future__ import annotations

import json
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aerohumanoid.robot.wire import rpy_to_xyzw
from aerohumanoid.worlds.sim import SimRobot
from aerohumanoid.worlds.sitl.limits import ROBOT_BODY


def servo_names(robot: SimRobot) -> list[str]:
    """The H7 board's servos of ``robot`` (not the flight unit's), in the model's order."""
    return [lk.name for lk in robot._actuated]


def tracked_bodies(robot: SimRobot) -> list[str]:
    """The rigid bodies the SITL's motion capture reports: the robot, then each world object with a pose."""
    return [ROBOT_BODY, *(name for name, obj in robot.world_objects.items() if hasattr(obj, "pose"))]


@dataclass
class _Conn:
    sock: socket.socket
    device: str | None = None
    buf: bytes = b""
    out: bytearray = field(default_factory=bytearray)


class ChannelServer:
    """Serves ``robot``'s servos and motion capture at ``host:port`` (0: the OS picks)."""

    def __init__(self, robot: SimRobot, host: str = "127.0.0.1", port: int = 0, *,
                 dead_servos: frozenset[str] = frozenset(), untracked: frozenset[str] = frozenset()) -> None:
        self.robot = robot
        self.listener = socket.create_server((host, port))
        self.listener.setblocking(False)
        self.address: tuple[str, int] = self.listener.getsockname()
        self.conns: list[_Conn] = []
        self.dead = dead_servos
        self.untracked = untracked
        self.servo_names = servo_names(robot)
        self.hold = False
        """Servo torque on; free (the start, like the board's at power-up) drops joint targets."""
        self.dropped = 0
        """Joint commands dropped because the servos were free."""
        self.t0 = time.monotonic()
        self.events: list[tuple[float, str]] = []
        """(s since ``t0``, "held" | "free") at each change of the servos' hold."""
        self.log: Callable[[str], None] = lambda text: None

    def sockets(self) -> list[socket.socket]:
        return [self.listener, *(c.sock for c in self.conns)]

    def poll(self) -> None:
        """Accept clients, apply their requests."""
        while True:
            try:
                sock, _ = self.listener.accept()
            except (BlockingIOError, InterruptedError):
                break
            sock.setblocking(False)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.conns.append(_Conn(sock))
        for c in list(self.conns):
            try:
                data = c.sock.recv(65536)
                if not data:
                    raise ConnectionResetError
            except (BlockingIOError, InterruptedError):
                continue
            except OSError:
                self._drop(c)
                continue
            c.buf += data
            *lines, c.buf = c.buf.split(b"\n")
            for line in lines:
                if line.strip():
                    self._request(c, line)

    def _request(self, c: _Conn, line: bytes) -> None:
        try:
            req: dict[str, Any] = json.loads(line)
        except ValueError:
            self.log(f"channel: not JSON: {line[:60]!r}")
            return
        if c.device is None:
            c.device = str(req.get("device"))
            return
        op = req.get("op")
        r = self.robot
        if c.device != "servos":
            return
        if op == "joints":
            live = {k: float(v) for k, v in dict(req.get("targets", {})).items() if k not in self.dead}
            speed = req.get("speed")
            if live and self.hold:
                r.set_joint_targets(live, None if speed is None else float(speed))
            elif live:
                self.dropped += 1
        elif op == "grippers":
            if self.hold:
                r.set_grippers(bool(req.get("closed")))
            else:
                self.dropped += 1
        elif op == "hold":
            hold = bool(req.get("hold"))  # free servos: new targets are dropped (the sim keeps its posture)
            if hold != self.hold:
                self.events.append((round(time.monotonic() - self.t0, 3), "held" if hold else "free"))
            self.hold = hold
        elif op == "missing":
            self._send(c, {"missing": sorted(self.dead)})

    def publish(self) -> None:
        """Send this tick's state to every client."""
        r = self.robot
        s = r.state()
        servos = {"t": r.time, "joints": {n: float(s.joints[n]) for n in self.servo_names if n not in self.dead},
                  "feet": [float(f) for f in s.foot_forces]}
        bodies: dict[str, Any] = {}
        if ROBOT_BODY not in self.untracked:
            bodies[ROBOT_BODY] = {"p": s.position.tolist(), "q": rpy_to_xyzw(_mocap_rpy(r)).tolist()}
        for name, obj in r.world_objects.items():
            if hasattr(obj, "pose") and name not in self.untracked:
                T = obj.pose()
                bodies[name] = {"p": T[:3, 3].tolist(), "q": _xyzw(T[:3, :3]).tolist()}
        mocap = {"t": r.time, "bodies": bodies}
        for c in list(self.conns):
            if c.device == "servos":
                self._send(c, servos)
            elif c.device == "mocap":
                self._send(c, mocap)

    def _send(self, c: _Conn, obj: dict[str, Any]) -> None:
        c.out += json.dumps(obj, separators=(",", ":")).encode() + b"\n"
        try:
            n = c.sock.send(c.out)
            del c.out[:n]
        except (BlockingIOError, InterruptedError):
            pass
        except OSError:
            self._drop(c)
            return
        if len(c.out) > 1 << 20:  # a client that does not read: let it go
            self._drop(c)

    def _drop(self, c: _Conn) -> None:
        if c in self.conns:
            self.conns.remove(c)
        c.sock.close()

    def close(self) -> None:
        for c in list(self.conns):
            self._drop(c)
        self.listener.close()


def _mocap_rpy(r: SimRobot) -> np.ndarray:
    """The robot body's attitude as motion capture sees it: the truth plus the mocap's orientation noise."""
    return r.truth()["rpy"] + r.rng.normal(0.0, r.params.sensing.attitude_noise, 3)


def _xyzw(R: np.ndarray) -> np.ndarray:
    """(x, y, z, w) quaternion of a rotation matrix."""
    w = np.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    x = np.copysign(np.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2, R[2, 1] - R[1, 2])
    y = np.copysign(np.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2, R[0, 2] - R[2, 0])
    z = np.copysign(np.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2, R[1, 0] - R[0, 1])
    return np.array([x, y, z, w])
