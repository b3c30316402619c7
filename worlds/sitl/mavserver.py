"""The simulated flight unit's MAVLink 2 endpoint: one UDP socket, several clients (docs/robot.md).

Every address that sends a datagram becomes a client and gets all telemetry until it has been
silent for ``CLIENT_TIMEOUT`` s: the runner commands and any ground station watches the same
flight. Each client has its own parser (its own signing state). Only messages from the runner's
system id, and signed when a key is configured, are obeyed; anything else (except a HEARTBEAT,
which only keeps a watcher registered) is ignored and counted in ``rejected``.
"""

from __future__ import annotations

import socket
import time
from dataclasses import dataclass, field
from typing import Any

from aerohumanoid.robot.wire import FLIGHT_UNIT_COMPID, mavlink

CLIENT_TIMEOUT = 5.0
"""s of silence after which a client gets no more telemetry."""


def _heartbeat_only(mav: Any, msg_id: int) -> bool:
    return msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT


@dataclass
class _Client:
    address: tuple[str, int]
    parser: Any
    last_seen: float
    system_ids: set[int] = field(default_factory=set)


class MavServer:
    """UDP MAVLink endpoint of the flight unit at ``host:port`` (port 0: the OS picks one)."""

    def __init__(self, host: str, port: int, *, system_id: int, runner_system_id: int,
                 key: bytes | None = None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except BaseException:  # a busy port, an address not this machine's, a name that does not resolve
            self.sock.close()
            raise
        self.sock.setblocking(False)
        self.address: tuple[str, int] = self.sock.getsockname()
        self.runner_system_id = runner_system_id
        self.key = key
        self.out = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=FLIGHT_UNIT_COMPID)
        if key is not None:
            self._sign(self.out, sign_outgoing=True)
        self.clients: dict[tuple[str, int], _Client] = {}
        self.accepted = 0
        self.rejected = 0
        """Messages not obeyed: another system id, unsigned or badly signed (HEARTBEATs excepted)."""
        self.bad = 0
        self.sent = 0

    def _sign(self, mav: Any, sign_outgoing: bool) -> None:
        mav.signing.secret_key = self.key
        mav.signing.sign_outgoing = sign_outgoing
        mav.signing.link_id = 0
        # signing timestamps count 10 µs since 2015-01-01 (the MAVLink 2 signing spec)
        mav.signing.timestamp = int((time.time() - 1420070400) * 100000)
        mav.signing.allow_unsigned_callback = _heartbeat_only

    def fileno(self) -> int:
        return self.sock.fileno()

    def poll(self) -> list[Any]:
        """Every message received since the last call that the flight unit obeys, in order."""
        out: list[Any] = []
        now = time.monotonic()
        while True:
            try:
                data, addr = self.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ICMP port unreachable from a client that went away
                continue
            client = self.clients.get(addr)
            if client is None:
                parser = mavlink.MAVLink(None, srcSystem=0, srcComponent=0)
                parser.robust_parsing = True
                if self.key is not None:
                    self._sign(parser, sign_outgoing=False)
                client = self.clients[addr] = _Client(addr, parser, now)
            client.last_seen = now
            msgs = client.parser.parse_buffer(data) or []
            for m in msgs:
                if m.get_type() == "BAD_DATA":
                    if "signature" in str(getattr(m, "reason", "")).lower():
                        self.rejected += 1
                    else:
                        self.bad += 1
                    continue
                client.system_ids.add(m.get_srcSystem())
                if m.get_type() == "HEARTBEAT":
                    continue
                if m.get_srcSystem() != self.runner_system_id or (self.key is not None and not m._signed):
                    self.rejected += 1
                    continue
                self.accepted += 1
                out.append(m)
        return out

    def send(self, msg: Any) -> None:
        """Encode ``msg`` once (signed when a key is set) and send it to every live client."""
        buf = msg.pack(self.out)
        now = time.monotonic()
        for addr, c in list(self.clients.items()):
            if now - c.last_seen > CLIENT_TIMEOUT:
                del self.clients[addr]
                continue
            try:
                self.sock.sendto(buf, addr)
                self.sent += 1
            except OSError:
                pass

    def close(self) -> None:
        self.sock.close()
