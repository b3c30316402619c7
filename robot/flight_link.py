"""The runner's MAVLink 2 link to the flight unit, through pymavlink (docs/robot.md, "Messages").

Streams the pose setpoint and the forwarded motion-capture pose every tick; sends commands
(arm, disarm, mode, clutch, integrator reset, land) as COMMAND_LONG, resent every
``RESEND`` s until the unit's COMMAND_ACK arrives (and the safety limits as PARAM_SET until its
PARAM_VALUE does), so a lossy link delays a command but does not
lose it; keeps the unit's latest telemetry. Nothing here blocks except :meth:`wait_heartbeat` and
:meth:`command_wait` (pre-flight and shutdown).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aerohumanoid.control.types import FlightSetpoint, Mode
from aerohumanoid.robot import wire
from aerohumanoid.robot.config import FlightUnitLink
from aerohumanoid.robot.wire import mavlink

RESEND = 0.1
"""s between resends of an unacknowledged command."""


@dataclass
class _Pending:
    params: tuple[float, ...]
    sent: float
    tries: int = 1


@dataclass
class Telemetry:
    """The flight unit's latest report (world frame, SI units; monotonic receive times)."""

    heartbeat: float = -math.inf
    armed: bool = False
    flight: int = wire.FLIGHT_OFF
    mode: Mode = Mode.LEG
    rpy: np.ndarray = field(default_factory=lambda: np.zeros(3))
    omega: np.ndarray = field(default_factory=lambda: np.zeros(3))
    attitude_t: float = -math.inf
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    position_t: float = -math.inf
    thrusts: np.ndarray = field(default_factory=lambda: np.zeros(3))
    alphas: np.ndarray = field(default_factory=lambda: np.zeros(3))
    clutch: float = 0.0
    battery: float | None = None
    """V."""
    texts: list[str] = field(default_factory=list)


class FlightLink:
    """pymavlink connection to the flight unit described by ``cfg``."""

    def __init__(self, cfg: FlightUnitLink) -> None:
        from pymavlink import mavutil

        self.cfg = cfg
        self.conn: Any = mavutil.mavlink_connection(cfg.link, baud=cfg.baud, source_system=cfg.runner_system_id,
                                                    source_component=wire.RUNNER_COMPID, autoreconnect=True)
        key = cfg.key_bytes()
        if key is not None:
            self.conn.setup_signing(key, sign_outgoing=True)
        self.mav = self.conn.mav
        self.target = cfg.system_id
        self.tm = Telemetry()
        self.pending: dict[int, _Pending] = {}
        self.results: dict[int, int] = {}
        """command id → the last MAV_RESULT the unit answered."""
        self.sent = 0
        self.received = 0
        self.resent = 0
        self.t0 = time.monotonic()
        self._last_hb = -math.inf
        self._reset_id = 0
        self.params: dict[str, float] = {}
        """parameter name → the value the unit last said it holds (PARAM_VALUE)."""
        self.bad_signatures = 0
        """Messages refused for their signature (with a key: unsigned, or another key's)."""

    @property
    def signed_heard(self) -> int:
        """Signed messages received (counted whether or not this link has a key to check them with)."""
        return int(self.mav.signing.sig_count)

    # ---------------------------------------------------------------- receiving
    def poll(self) -> None:
        """Take every message waiting on the link."""
        while True:
            m = self.conn.recv_match(blocking=False)
            if m is None:
                return
            if m.get_type() == "BAD_DATA":
                if "signature" in str(getattr(m, "reason", "")).lower():
                    self.bad_signatures += 1  # unsigned, or signed with another key (pre-flight says so)
                continue
            if m.get_srcSystem() != self.target:
                continue
            self.received += 1
            self._take(m, time.monotonic())

    def _take(self, m: Any, now: float) -> None:
        kind = m.get_type()
        tm = self.tm
        if kind == "ATTITUDE":
            tm.rpy = np.array(wire.rpy_to_frd(np.array([m.roll, m.pitch, m.yaw])))
            tm.omega = np.array([m.rollspeed, -m.pitchspeed, -m.yawspeed])
            tm.attitude_t = now
        elif kind == "LOCAL_POSITION_NED":
            tm.position = wire.from_ned(m.x, m.y, m.z)
            tm.velocity = wire.from_ned(m.vx, m.vy, m.vz)
            tm.position_t = now
        elif kind == "ACTUATOR_OUTPUT_STATUS":
            a = m.actuator
            tm.thrusts, tm.alphas, tm.clutch = np.array(a[0:3]), np.array(a[3:6]), float(a[6])
        elif kind == "HEARTBEAT":
            tm.heartbeat = now
            tm.armed = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            tm.flight, tm.mode = wire.split_mode(m.custom_mode)
        elif kind == "SYS_STATUS":
            tm.battery = m.voltage_battery / 1000.0 if m.voltage_battery != 0xFFFF else None
        elif kind == "COMMAND_ACK":
            self.results[m.command] = m.result
            if m.result != mavlink.MAV_RESULT_IN_PROGRESS:
                self.pending.pop(m.command, None)
        elif kind == "PARAM_VALUE":
            self.params[wire.text_of(m.param_id)] = float(m.param_value)
        elif kind == "STATUSTEXT":
            text = m.text if isinstance(m.text, str) else bytes(m.text).decode(errors="replace")
            tm.texts.append(text.rstrip("\x00"))

    # ---------------------------------------------------------------- sending
    def _send(self, msg: Any) -> None:
        self.mav.send(msg)
        self.sent += 1

    def _ms(self) -> int:
        return int((time.monotonic() - self.t0) * 1000) & 0xFFFFFFFF

    def heartbeat(self, now: float) -> None:
        """HEARTBEAT at 1 Hz (a ground-control system's)."""
        if now - self._last_hb >= 1.0:
            self._last_hb = now
            self._send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                                         0, 0, mavlink.MAV_STATE_ACTIVE, 3))

    def send_setpoint(self, sp: FlightSetpoint, contact_force: float | None) -> None:
        """The pose setpoint of this tick (see docs/robot.md for how each part is carried)."""
        ms, tgt, comp = self._ms(), self.target, wire.FLIGHT_UNIT_COMPID
        x, y, z = wire.to_ned(sp.position)
        vx, vy, vz = wire.to_ned(sp.velocity)
        roll, pitch, yaw = wire.rpy_to_frd(sp.rpy)
        self._send(mavlink.MAVLink_set_position_target_local_ned_message(
            ms, tgt, comp, mavlink.MAV_FRAME_LOCAL_NED, wire.POSITION_TYPE_MASK, x, y, z, vx, vy, vz,
            0.0, 0.0, 0.0, yaw, 0.0))
        self._send(mavlink.MAVLink_set_attitude_target_message(
            ms, tgt, comp, wire.ATTITUDE_TYPE_MASK, wire.quaternion_wxyz(roll, pitch, yaw), 0.0, 0.0, 0.0, 0.0))
        lo, hi = sp.accel_z_limits if sp.accel_z_limits is not None else (math.nan, math.nan)
        self._send(mavlink.MAVLink_debug_vect_message(wire.LIMITS_NAME.encode(), ms * 1000, lo, hi,
                                                      wire.nan_or(sp.contact_force_target)))
        if contact_force is not None:
            self._send(mavlink.MAVLink_named_value_float_message(ms, wire.CONTACT_NAME.encode(), contact_force))

    def send_mocap(self, position: np.ndarray, rpy: np.ndarray, t_sample: float) -> None:
        """ATT_POS_MOCAP: the robot's motion-capture pose (``t_sample``: s, monotonic, when sampled)."""
        roll, pitch, yaw = wire.rpy_to_frd(rpy)
        x, y, z = wire.to_ned(position)
        self._send(mavlink.MAVLink_att_pos_mocap_message(int(t_sample * 1e6), wire.quaternion_wxyz(roll, pitch, yaw),
                                                         x, y, z, [math.nan] + [0.0] * 20))

    def command(self, command: int, *params: float) -> None:
        """Send a COMMAND_LONG now and resend it until acknowledged (a newer one of the same id replaces it)."""
        p = tuple(float(v) for v in params) + (0.0,) * (7 - len(params))
        self.results.pop(command, None)
        self.pending[command] = _Pending(p, time.monotonic())
        self._send_command(command, p, 0)

    def _send_command(self, command: int, p: tuple[float, ...], confirmation: int) -> None:
        self._send(mavlink.MAVLink_command_long_message(self.target, wire.FLIGHT_UNIT_COMPID, command,
                                                        min(confirmation, 255), *p))

    def service(self, now: float) -> None:
        """Resend what is still unacknowledged; keep the heartbeat."""
        self.heartbeat(now)
        for cmd, pend in self.pending.items():
            if now - pend.sent >= RESEND:
                pend.sent = now
                self._send_command(cmd, pend.params, pend.tries)
                pend.tries += 1
                self.resent += 1

    def set_mode(self, flight: int, mode: Mode) -> None:
        self.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                     wire.custom_mode(flight, mode))

    def reset_integrators(self) -> None:
        self._reset_id += 1
        self.command(wire.CMD_RESET_INTEGRATORS, self._reset_id)

    # ---------------------------------------------------------------- blocking (pre-flight, shutdown)
    def wait_heartbeat(self, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.heartbeat(time.monotonic())
            self.poll()
            if self.tm.heartbeat > -math.inf and self.tm.battery is not None:
                return True
            time.sleep(0.01)
        return self.tm.heartbeat > -math.inf

    def command_wait(self, command: int, *params: float, timeout: float = 2.0,
                     during: Callable[[], None] | None = None) -> int | None:
        """Send a command and wait for its result (None: no answer within ``timeout`` s); ``during`` is
        called while waiting (to keep streaming the mocap pose and the setpoint)."""
        self.command(command, *params)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if during is not None:
                during()
            self.poll()
            self.service(time.monotonic())
            if command in self.results and command not in self.pending:
                return self.results[command]
            time.sleep(0.005)
        self.pending.pop(command, None)
        return None

    def set_param(self, name: str, value: float, timeout: float = 2.0) -> float | None:
        """PARAM_SET ``name`` to ``value``, resent every RESEND s until the unit's PARAM_VALUE for it
        arrives; the value it then holds (MAVLink's float32), or None with no answer in ``timeout`` s."""
        self.params.pop(name, None)
        end, sent = time.monotonic() + timeout, -math.inf
        while time.monotonic() < end:
            now = time.monotonic()
            if now - sent >= RESEND:
                sent = now
                self._send(mavlink.MAVLink_param_set_message(self.target, wire.FLIGHT_UNIT_COMPID, name.encode(),
                                                             value, mavlink.MAV_PARAM_TYPE_REAL32))
            self.heartbeat(now)
            self.poll()
            if name in self.params:
                return self.params[name]
            time.sleep(0.005)
        return None

    def close(self) -> None:
        self.conn.close()
