"""The simulated flight unit's firmware: what the M5Stack does with the wire (docs/robot.md).

It obeys the runner's commands (arm, disarm, mode, clutch, integrator reset), takes the streamed
pose setpoint and the forwarded motion-capture pose, estimates position and velocity from them and
its IMU, and feeds the paper's 100 Hz controller (control/flight.py, the SimRobot's own instance)
with that estimate. It keeps the failsafes of docs/robot.md, "Failsafes": no setpoint for
``link_hold`` s → hold the position where the link was lost; for ``link_land`` s → land and disarm;
outside the geofence → land; MAV_CMD_NAV_LAND → land now. Those limits are its parameters, which the
runner sets at pre-flight (PARAM_SET, answered by PARAM_VALUE; not while armed).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aerohumanoid.control.types import FlightMode, FlightSetpoint, Mode
from aerohumanoid.robot import wire
from aerohumanoid.robot.config import Safety
from aerohumanoid.robot.wire import mavlink
from aerohumanoid.worlds.sim import SimRobot
from aerohumanoid.worlds.sitl.limits import VOLTAGE_MAX
from aerohumanoid.worlds.sitl.mavserver import MavServer

ACCEL_NOISE = 0.05
"""m/s², 1σ white noise of the simulated accelerometer (world-frame linear acceleration)."""
ACCEL_BIAS = 0.02
"""m/s², 1σ of its per-run bias (after the usual level calibration)."""
MOCAP_STALE = 0.1
"""s: without a mocap pose for this long the estimate runs on the IMU alone."""
LANDED_GAP = 0.1
"""m: landed when the landing target is this far below the estimate ..."""
LANDED_SPEED = 0.15
"""m/s: ... and the estimated vertical speed is below this ..."""
LANDED_TIME = 0.2
"""s: ... for this long."""
BATTERY_DRAIN = 2e-4
"""V per N·s of total thrust (a 6S pack; ≈0.4 V a minute of hover)."""


@dataclass
class Estimator:
    """Position and velocity from forwarded mocap poses (ATT_POS_MOCAP) and the IMU between them."""

    velocity_filter: float
    """per-10 ms low-pass gain on differentiated mocap positions (control/robot.yaml, sensing)."""
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    last_mocap: float = -math.inf
    """monotonic s of the last mocap pose."""
    _sample: tuple[np.ndarray, float] | None = None

    def predict(self, accel: np.ndarray, dt: float) -> None:
        """Dead reckoning on the IMU (from the first mocap pose on: before it there is no estimate)."""
        if self._sample is None:
            return
        self.velocity = self.velocity + accel * dt
        self.position = self.position + self.velocity * dt

    def mocap(self, position: np.ndarray, t_sample: float, now: float) -> None:
        """A mocap position (world frame) sampled at ``t_sample`` (s, the sender's clock)."""
        if self._sample is not None:
            dt = t_sample - self._sample[1]
            if dt <= 1e-4:  # a duplicate or reordered datagram
                return
            raw = (position - self._sample[0]) / dt
            k = 1.0 - (1.0 - self.velocity_filter) ** (dt / 0.01)
            self.velocity = self.velocity + k * (raw - self.velocity)
        self._sample = (position.copy(), t_sample)
        self.position = position.copy()
        self.last_mocap = now


@dataclass
class _Wire:
    """The latest of each streamed part of the runner's setpoint (world frame)."""

    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rpy: np.ndarray = field(default_factory=lambda: np.zeros(3))
    limits: tuple[float, float] | None = None
    contact_target: float | None = None
    contact_force: float | None = None
    received: float = -math.inf
    """monotonic s of the last SET_POSITION_TARGET_LOCAL_NED."""


class _WireController:
    """Stands in for SimRobot.controller: the controller runs on the firmware's estimate, not on
    the simulation's sensors (the IMU's attitude and rate stay, as they are on the unit)."""

    def __init__(self, inner: Any, firmware: Firmware) -> None:
        self.inner = inner
        self.firmware = firmware

    def update(self, t: float, position: np.ndarray, velocity: np.ndarray, rpy: np.ndarray, omega: np.ndarray,
               setpoint: FlightSetpoint, contact_force: float | None = None, dt: float = 0.01) -> Any:
        est = self.firmware.estimator
        return self.inner.update(t, est.position, est.velocity, rpy, omega, setpoint,
                                 contact_force=self.firmware.wire.contact_force, dt=dt)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


class Firmware:
    """The flight unit of ``robot`` behind ``server`` (see the module docstring)."""

    def __init__(self, robot: SimRobot, server: MavServer, safety: Safety, *, battery: float = 25.0,
                 seed: int = 0) -> None:
        self.robot = robot
        self.server = server
        self.safety = safety
        self.rng = np.random.default_rng(seed + 7)
        self.accel_bias = self.rng.normal(0.0, ACCEL_BIAS, 3)
        self.estimator = Estimator(robot.params.sensing.velocity_filter)
        self.estimator.position = robot.state().position.copy()
        self.wire = _Wire()
        robot.controller = _WireController(robot.controller, self)  # type: ignore[assignment]
        self.armed = False
        self.flight = wire.FLIGHT_OFF
        self.loco = Mode.LEG
        self.battery = battery
        self.t0 = time.monotonic()
        self.events: list[tuple[float, str]] = []
        """(s since start, what happened): failsafes and commands, for the ground-truth summary."""
        self._hold: FlightSetpoint | None = None
        self._land_since = 0.0
        self._landed_for = 0.0
        self._reset_ids: set[float] = set()
        self._reset_now = False
        self._last_v = robot.truth()["velocity"]
        self._last_hb = -math.inf
        self._last_status = -math.inf
        self.counts = {"setpoints": 0, "mocap": 0, "commands": 0}

    # ---------------------------------------------------------------- input
    def handle(self, msgs: list[Any], now: float) -> None:
        for m in msgs:
            kind = m.get_type()
            if kind == "SET_POSITION_TARGET_LOCAL_NED":
                self.wire.position = wire.from_ned(m.x, m.y, m.z)
                self.wire.velocity = wire.from_ned(m.vx, m.vy, m.vz)
                self.wire.rpy[2] = -m.yaw
                self.wire.received = now
                self.counts["setpoints"] += 1
            elif kind == "SET_ATTITUDE_TARGET":
                r, p, y = wire.euler_of(m.q)
                self.wire.rpy = np.array(wire.rpy_to_frd(np.array([r, p, y])))
            elif kind == "DEBUG_VECT" and m.name == wire.LIMITS_NAME:
                lo, hi = wire.value_or_none(m.x), wire.value_or_none(m.y)
                self.wire.limits = None if lo is None or hi is None else (lo, hi)
                self.wire.contact_target = wire.value_or_none(m.z)
            elif kind == "NAMED_VALUE_FLOAT" and m.name == wire.CONTACT_NAME:
                self.wire.contact_force = float(m.value)
            elif kind == "ATT_POS_MOCAP":
                self.estimator.mocap(wire.from_ned(m.x, m.y, m.z), m.time_usec * 1e-6, now)
                self.counts["mocap"] += 1
            elif kind == "COMMAND_LONG":
                self.counts["commands"] += 1
                self._ack(m.command, self._command(m, now))
            elif kind == "PARAM_SET":
                self._set_param(wire.text_of(m.param_id), float(m.param_value))
            elif kind == "PARAM_REQUEST_READ":
                self._send_param(wire.text_of(m.param_id))
            elif kind == "PARAM_REQUEST_LIST":
                for name in self.safety.params():
                    self._send_param(name)

    def _set_param(self, name: str, value: float) -> None:
        """A safety limit from the runner (docs/robot.md, "Failsafes"): taken if the limits stay sound
        (as the robot file's are checked), and answered with the value held either way."""
        if name not in self.safety.params():
            return  # not ours: no answer, as a unit without the parameter gives none
        if self.armed:
            self._event(f"{name} not changed while armed")
        else:
            try:
                self.safety = self.safety.with_params({name: value})
            except ValueError as e:  # pydantic's ValidationError is one
                self._event(f"{name} = {value:g} refused: {str(e).splitlines()[-1][:40]}")
        self._send_param(name)

    def _send_param(self, name: str) -> None:
        params = self.safety.params()
        if name in params:
            names = list(params)
            self.server.send(mavlink.MAVLink_param_value_message(
                name.encode(), params[name], mavlink.MAV_PARAM_TYPE_REAL32, len(names), names.index(name)))

    def _command(self, m: Any, now: float) -> int:
        ok, denied = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED
        if m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if m.param1 >= 0.5:
                if self.battery < self.safety.battery_min:
                    return self._refuse(f"arming refused: battery {self.battery:.1f} V")
                if now - self.estimator.last_mocap > MOCAP_STALE:
                    return self._refuse("arming refused: no motion-capture pose")
                if not self.armed:
                    self._event("armed")
                self.armed = True
                return ok
            if self.flight in (wire.FLIGHT_POSE, wire.FLIGHT_HOLD) and m.param2 != 21196:  # 21196: force
                return self._refuse("disarm refused while flying (land first)")
            self._disarm("disarmed by the runner")
            return ok
        if m.command == mavlink.MAV_CMD_DO_SET_MODE:
            flight, loco = wire.split_mode(int(m.param2))
            if self.flight == wire.FLIGHT_LAND:
                return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
            if flight == wire.FLIGHT_POSE and not self.armed:
                return self._refuse("pose mode refused: disarmed")
            if flight not in (wire.FLIGHT_OFF, wire.FLIGHT_POSE):
                return denied
            self.loco = loco
            self.robot.set_mode(loco)
            if flight != self.flight and not (flight == wire.FLIGHT_POSE and self.flight == wire.FLIGHT_HOLD):
                self._event(f"mode {wire.FLIGHT_NAMES[flight]}")
                self.flight = flight
            return ok
        if m.command == mavlink.MAV_CMD_NAV_LAND:
            if self.armed and self.flight in (wire.FLIGHT_POSE, wire.FLIGHT_HOLD):
                self._start_land("emergency stop (MAV_CMD_NAV_LAND)", now)
            elif self.armed and self.flight == wire.FLIGHT_OFF:  # rotors already off: on the ground
                self._disarm("emergency stop on the ground: disarmed")
            return ok  # already landing: it carries on
        if m.command == wire.CMD_SET_CLUTCH:
            self.robot.set_clutch(float(m.param2) if m.param1 >= 0.5 else None)
            return ok
        if m.command == wire.CMD_RESET_INTEGRATORS:
            if m.param1 not in self._reset_ids:
                self._reset_ids.add(m.param1)
                self._reset_now = True
            return ok
        return mavlink.MAV_RESULT_UNSUPPORTED

    def _refuse(self, why: str) -> int:
        self._event(why)
        return mavlink.MAV_RESULT_DENIED

    def _ack(self, command: int, result: int) -> None:
        self.server.send(mavlink.MAVLink_command_ack_message(command, result, 0, 0, self.robot_target, 0))

    @property
    def robot_target(self) -> int:
        return self.server.runner_system_id

    # ---------------------------------------------------------------- state machine
    def _event(self, text: str) -> None:
        self.events.append((round(time.monotonic() - self.t0, 3), text))
        self._last_hb = -math.inf  # the next tick's telemetry says the new state at once
        self.server.send(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_NOTICE, text[:50].encode()))

    def _disarm(self, why: str) -> None:
        if self.armed:
            self._event(why)
        self.armed = False
        self.flight = wire.FLIGHT_OFF
        self._hold = None

    def _start_land(self, why: str, now: float) -> None:
        self._event(f"landing: {why}")
        self.flight = wire.FLIGHT_LAND
        est = self.estimator
        self._land_from = (est.position.copy(), float(self.robot.state().rpy[2]), now)
        self._landed_for = 0.0

    def before_step(self, now: float) -> None:
        """Failsafes, then the setpoint the controller gets this tick (SimRobot.setpoint)."""
        dt = self.robot.dt
        v = self.robot.truth()["velocity"]
        accel = (v - self._last_v) / dt + self.accel_bias + self.rng.normal(0.0, ACCEL_NOISE, 3)
        self._last_v = v
        self.estimator.predict(accel, dt)
        age = now - self.wire.received
        s = self.safety
        if self.armed and self.flight in (wire.FLIGHT_POSE, wire.FLIGHT_HOLD):
            if age > s.link_land:
                self._start_land(f"no setpoint for {s.link_land:g} s", now)
            elif not s.geofence.contains(self.estimator.position):
                self._start_land("outside the geofence", now)
            elif age > s.link_hold and self.flight == wire.FLIGHT_POSE:
                self._event(f"holding position: no setpoint for {s.link_hold:g} s")
                self.flight = wire.FLIGHT_HOLD
                self._hold = FlightSetpoint(FlightMode.POSE, self.estimator.position.copy(),
                                            rpy=np.array([0.0, 0.0, float(self.robot.state().rpy[2])]))
            elif age <= s.link_hold and self.flight == wire.FLIGHT_HOLD:
                self._event("setpoints back: leaving the hold")
                self.flight = wire.FLIGHT_POSE
        elif self.armed and self.flight == wire.FLIGHT_OFF and age > s.link_land:
            self._disarm(f"no setpoint for {s.link_land:g} s: disarmed")
        self.robot.setpoint = self._setpoint(now)
        self._reset_now = False

    def _setpoint(self, now: float) -> FlightSetpoint:
        if not self.armed or self.flight == wire.FLIGHT_OFF:
            return FlightSetpoint()
        if self.flight == wire.FLIGHT_HOLD and self._hold is not None:
            return self._hold
        if self.flight == wire.FLIGHT_LAND:
            return self._landing(now)
        w = self.wire
        return FlightSetpoint(FlightMode.POSE, w.position.copy(), w.velocity.copy(), w.rpy.copy(),
                              accel_z_limits=w.limits, contact_force_target=w.contact_target,
                              reset_integrators=self._reset_now)

    def _landing(self, now: float) -> FlightSetpoint:
        start, yaw, t0 = self._land_from
        speed = self.safety.land_speed
        target = start.copy()
        target[2] = start[2] - speed * (now - t0)
        est = self.estimator
        if target[2] < est.position[2] - LANDED_GAP and abs(est.velocity[2]) < LANDED_SPEED:
            self._landed_for += self.robot.dt
        else:
            self._landed_for = 0.0
        if self._landed_for >= LANDED_TIME or now - t0 > start[2] / speed + 5.0:
            self._disarm("landed: disarmed")
            return FlightSetpoint()
        return FlightSetpoint(FlightMode.POSE, target, np.array([0.0, 0.0, -speed]), np.array([0.0, 0.0, yaw]))

    # ---------------------------------------------------------------- telemetry
    def after_step(self, now: float) -> None:
        """This tick's telemetry: ATTITUDE, LOCAL_POSITION_NED, ACTUATOR_OUTPUT_STATUS at 100 Hz,
        HEARTBEAT at 1 Hz, SYS_STATUS at 2 Hz."""
        r = self.robot
        s = r.state()
        self.battery -= BATTERY_DRAIN * float(np.sum(r.rotors.thrust)) * r.dt
        ms = int((now - self.t0) * 1000) & 0xFFFFFFFF
        roll, pitch, yaw = wire.rpy_to_frd(s.rpy)
        w = s.omega
        srv = self.server
        srv.send(mavlink.MAVLink_attitude_message(ms, roll, pitch, yaw, float(w[0]), -float(w[1]), -float(w[2])))
        e = self.estimator
        if e.last_mocap > -math.inf:  # no position estimate before the first mocap pose
            srv.send(mavlink.MAVLink_local_position_ned_message(ms, *wire.to_ned(e.position),
                                                                *wire.to_ned(e.velocity)))
        act = [*map(float, r.rotors.thrust), *map(float, s.alphas), float(s.clutch_angle)]
        srv.send(mavlink.MAVLink_actuator_output_status_message(int((now - self.t0) * 1e6), (1 << wire.ACTUATORS) - 1,
                                                                act + [0.0] * (32 - len(act))))
        if now - self._last_hb >= 1.0:
            self.heartbeat(now)
        if now - self._last_status >= 0.5:
            self._last_status = now
            pct = int(max(0.0, min(100.0, (self.battery - 19.8) / (25.2 - 19.8) * 100)))
            mv = min(max(round(self.battery * 1000), 0), round(VOLTAGE_MAX * 1000))  # the wire's uint16 mV
            srv.send(mavlink.MAVLink_sys_status_message(0, 0, 0, 0, mv, -1, pct,
                                                        0, 0, 0, 0, 0, 0))

    def heartbeat(self, now: float) -> None:
        self._last_hb = now
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        status = (mavlink.MAV_STATE_EMERGENCY if self.flight in (wire.FLIGHT_LAND, wire.FLIGHT_HOLD)
                  else mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY)
        self.server.send(mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_TRICOPTER, mavlink.MAV_AUTOPILOT_GENERIC, base,
            self.flight | wire.LOCOMOTION[self.loco] << 8, status, 3))
