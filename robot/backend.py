"""The hardware backend: the runner's Backend on the robot, in wall-clock real time (docs/robot.md).

``time`` is wall-clock seconds since the start; ``step()`` sends this tick's commands (pose
setpoint, forwarded motion-capture pose, joint targets go out as the behaviours give them), then
waits for the next 100 Hz deadline, reading the links while it waits, and counts a deadline it
could not keep. ``report_sections()`` gives the report its ``link`` section: the tick period's
p50/p99/max, the misses and the packet counts (and a ``camera`` section with the frames' ages).

The head camera is read by a :class:`~aerohumanoid.robot.camera.FrameGrabber` on its own thread:
``stereo_images()`` hands out the newest pair at once and refuses a stale one by name. The servos are
held (torque on, where they stand) at arming, before anything moves, and stay held; at the end they
are freed only if the robot file asks (``servos.at_end: free``) and the unit is disarmed with its
rotors off (docs/robot.md, "Servo hold").
"""

from __future__ import annotations

import bisect
import math
import threading
import time
from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np

from aerohumanoid.control.model import RobotModel, build_model
from aerohumanoid.control.params import RobotParams
from aerohumanoid.control.trajectory import wrap_angle
from aerohumanoid.control.types import FlightMode, FlightSetpoint, Mode, RobotState
from aerohumanoid.robot import wire
from aerohumanoid.robot.camera import FrameGrabber
from aerohumanoid.robot.config import RobotFile
from aerohumanoid.robot.devices import MocapSource, RigidBodyPose, ServoBus, StereoSource
from aerohumanoid.robot.flight_link import FlightLink

FINGER_STALL = 0.002
"""m: both fingers stopped this far short of their closed travel are holding something."""
KEEPALIVE = 0.1
"""s: with the rotors off, a tick later than this (a step's start at work, a busy machine) is covered by a keepalive."""
HISTORY = 800
"""ticks of sensed states kept (8 s: more than camera.max_age plus camera.latency), to pose a camera pair
by the state it was taken in."""
DISARM_SEEN = 2.0
"""s ``end_servos`` waits for the unit's telemetry to show it disarmed before it frees the servos."""
NEAR_OBJECT = 0.6
"""m: the held object is the tracked one nearest the robot, if within this distance."""


def pose_matrix(pose: RigidBodyPose) -> np.ndarray:
    T = np.eye(4)
    x, y, z, w = (float(v) for v in pose.quaternion)
    T[:3, :3] = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                          [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                          [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    T[:3, 3] = pose.position
    return T


class TrackedObject:
    """An object of the robot file as behaviours see it (``name``, ``size``, ``mass``, ``pose()``)."""

    def __init__(self, name: str, body: str, size: tuple[float, ...], mass: float, backend: RobotBackend) -> None:
        self.name, self.body, self.size, self.mass = name, body, tuple(size), float(mass)
        self._backend = backend

    def pose(self) -> np.ndarray:
        p = self._backend.mocap_poses.get(self.body)
        if p is None:
            raise RuntimeError(f"motion capture does not track '{self.body}' ({self.name})")
        return pose_matrix(p)


class RobotBackend:
    """The robot behind ``cfg``'s links (see the module docstring); built by :func:`connect`."""

    wall_clock = True
    """Robot time is the wall clock: a behaviour's slow work never holds a tick up (ctx.wall_clock)."""

    def __init__(self, cfg: RobotFile, params: RobotParams, link: FlightLink, servos: ServoBus,
                 mocap: MocapSource, stereo: StereoSource | None = None, calibration: Any = None,
                 grabber: FrameGrabber | None = None) -> None:
        self.cfg = cfg
        self.params = params
        self.model: RobotModel = build_model(params)
        self.dt = params.control.dt
        self.link, self.servos, self.mocap, self.stereo = link, servos, mocap, stereo
        self.camera = calibration
        self.grabber = grabber
        if stereo is not None and grabber is None:
            self.grabber = FrameGrabber(stereo, _camera_name(cfg), cfg.camera.max_age if cfg.camera else 0.5).start()
        self._frame_t: float | None = None
        """time.monotonic() when the pair last handed out was taken (its arrival less camera.latency)."""
        self._history: deque[tuple[float, RobotState]] = deque(maxlen=HISTORY)
        """(time.monotonic(), state) of the last ticks: the state a late pair was taken in."""
        self.servos_held: float | None = None
        """time.monotonic() when the servos were held (at arming), None while they are not."""
        self.setpoint = FlightSetpoint()
        self.mode = Mode.LEG
        self.mocap_poses: dict[str, RigidBodyPose] = {}
        self.world_objects: dict[str, Any] = {
            name: TrackedObject(name, o.body, o.size, o.mass, self) for name, o in cfg.mocap.objects.items()}
        self._actuated = {lk.name: lk for lk in self.model.links[1:] if lk.group in ("neck", "arm", "leg", "gripper")}
        self._grippers_closed = False
        self._flight_sent: tuple[int, Mode] | None = None
        self.t0 = time.monotonic()
        self._k = 0
        self._last_release = self.t0
        self.periods: list[float] = []
        self.period_ends: list[float] = []
        """robot time at the end of each period (the report names the longest)."""
        self.misses = 0
        self._mocap_last = -math.inf
        self._mocap_prev: tuple[np.ndarray, float] | None = None
        self._velocity = np.zeros(3)
        self.landing_by_itself = False
        self._lock = threading.Lock()
        """Held while the link or mocap is used: by the tick and by the keepalive thread."""
        self._last_send = time.monotonic()
        self._closing = threading.Event()
        self._keepalive_thread: threading.Thread | None = None
        self.keepalives = 0
        self.mocap_poses = mocap.poses()
        self._state = self._sense()

    # ---------------------------------------------------------------- Backend
    @property
    def time(self) -> float:
        return time.monotonic() - self.t0

    def begin(self) -> str:
        """Arm, and start the clock: the runner calls this once every behaviour's ``setup`` is done,
        before the first tick (``connect`` leaves the robot checked but unarmed). Raises
        ``PreflightFailed`` if the unit refuses."""
        from aerohumanoid.robot.preflight import arm

        arm(self)
        return "armed (the behaviours were set up before it)"

    def start_clock(self) -> None:
        """Time 0 is now (after the pre-flight checks and arming)."""
        self.t0 = self._last_release = time.monotonic()
        self._k = 0
        self.periods, self.period_ends = [], []
        self.link.poll()
        self._forward_mocap()
        self._state = self._sense()
        if self._keepalive_thread is None:
            self._keepalive_thread = threading.Thread(target=self._keepalive, name="robot-keepalive", daemon=True)
            self._keepalive_thread.start()

    def _keepalive(self) -> None:
        """While the rotors are off, keep the link alive through a long tick (a step's start): the
        unit would otherwise disarm after ``link_land`` s. Never in flight: a runner stuck there must
        let the unit's link-loss failsafe act (docs/robot.md, "Failsafes")."""
        while not self._closing.wait(KEEPALIVE / 2):
            with self._lock:
                now = time.monotonic()
                if now - self._last_send > KEEPALIVE and self.setpoint.mode is FlightMode.OFF:
                    self.link.send_setpoint(self.setpoint, None)
                    self.link.heartbeat(now)
                    self._forward_mocap()
                    self._last_send = now
                    self.keepalives += 1

    def state(self) -> RobotState:
        return self._state

    def set_flight(self, setpoint: FlightSetpoint) -> None:
        if setpoint.mode is FlightMode.POSE:
            g = self.cfg.safety.geofence
            p = setpoint.position
            if not g.contains(p):
                raise ValueError(f"setpoint {np.round(p, 2).tolist()} m is outside the geofence "
                                 f"{list(g.min)}–{list(g.max)} (robot file, safety.geofence)")
        self.setpoint = setpoint
        if setpoint.reset_integrators:
            with self._lock:
                self.link.reset_integrators()

    def _sync_mode(self) -> None:
        want = (wire.flight_of(self.setpoint.mode), self.mode)
        if want != self._flight_sent:
            self._flight_sent = want
            self.link.set_mode(*want)

    def set_joint_targets(self, targets: Mapping[str, float], speed: float | None = None) -> None:
        unknown = set(targets) - set(self._actuated)
        if unknown:
            raise KeyError(f"no such actuated joint(s): {', '.join(sorted(unknown))}")
        clipped = {}
        for name, v in targets.items():
            lo, hi = self._actuated[name].limits
            clipped[name] = min(max(float(v), lo), hi)
        with self._lock:
            self.servos.send_joints(clipped, speed)

    def set_grippers(self, closed: bool) -> None:
        self._grippers_closed = closed
        with self._lock:
            self.servos.set_grippers(closed)

    def set_clutch(self, angle: float | None) -> None:
        with self._lock:
            self.link.command(wire.CMD_SET_CLUTCH, 0.0 if angle is None else 1.0, 0.0 if angle is None else angle)

    def set_mode(self, mode: Mode) -> None:
        self.mode = mode

    def stereo_images(self) -> tuple[np.ndarray, np.ndarray]:
        """The newest pair from the grabber, at once (CameraError if it is stale: it names the age)."""
        if self.grabber is None:
            raise RuntimeError("the robot file has no camera")
        frame = self.grabber.latest()
        self._frame_t = frame.t - (self.cfg.camera.latency if self.cfg.camera else 0.0)
        return frame.left, frame.right

    def frame_state(self) -> RobotState | None:
        """The sensed state of the tick nearest the moment the last pair handed out was taken: a pair
        arrives ``camera.latency`` s after it was taken and is used up to a frame period later, and the
        robot moves meanwhile; posing the camera by the state now would move the marker by as much.
        None before any pair (perception then uses the state now)."""
        if self._frame_t is None or not self._history:
            return None
        times = [t for t, _ in self._history]
        i = bisect.bisect_left(times, self._frame_t)
        if i == len(times):
            return self._history[-1][1]
        if i > 0 and self._frame_t - times[i - 1] < times[i] - self._frame_t:
            i -= 1
        return self._history[i][1]

    # ---------------------------------------------------------------- servo hold
    def hold_servos(self) -> None:
        """Torque on, every servo where it stands (pre-flight, just before arming)."""
        with self._lock:
            self.servos.set_hold(True)
        self.servos_held = time.monotonic()

    def end_servos(self) -> str:
        """After the shutdown: free the servos if ``servos.at_end`` says so and the unit is disarmed with
        its rotors off; otherwise they stay held. Returns what was done, for the terminal."""
        if self.servos_held is None:
            return "servos: never held"
        if self.cfg.servos.at_end == "hold":
            return "servos: held (servos.at_end: hold)"
        end = time.monotonic() + DISARM_SEEN
        while True:  # the disarm's acknowledgement comes before the HEARTBEAT that shows it
            self.link.poll()
            tm = self.link.tm
            if not (tm.armed or float(tm.thrusts.sum()) > 0.5) or time.monotonic() > end:
                break
            time.sleep(0.01)
        if tm.armed or float(tm.thrusts.sum()) > 0.5:
            return "servos: kept held, the flight unit is still armed"
        with self._lock:
            self.servos.set_hold(False)
        self.servos_held = None
        return "servos: freed (servos.at_end: free)"

    # ---------------------------------------------------------------- the tick
    def step(self) -> None:
        """Send this tick's setpoint, then wait for the next deadline (see the module docstring)."""
        if self.landing_by_itself:
            raise RuntimeError("the flight unit is landing by itself (emergency stop or failsafe)")
        with self._lock:
            forces = self.servos.read_foot_forces()
            self.link.send_setpoint(self.setpoint, float(sum(forces)))
            self._sync_mode()  # after the setpoint: the unit enters pose mode on a fresh one
            self._forward_mocap()
            self._last_send = time.monotonic()
        self._k += 1
        deadline = self.t0 + self._k * self.dt
        now = time.monotonic()
        if now > deadline:
            self.misses += 1
            if now > deadline + self.dt:  # more than a period late: start counting from now
                self._k = math.ceil((now - self.t0) / self.dt)
                deadline = self.t0 + self._k * self.dt
        while True:
            with self._lock:
                self.link.poll()
                self._forward_mocap()
                self._last_send = now = time.monotonic()
            left = deadline - now
            if left <= 0:
                break
            time.sleep(min(left, 0.002))
        with self._lock:
            self.link.service(now)
            self._state = self._sense()
        self._history.append((now, self._state))
        self.periods.append(now - self._last_release)
        self.period_ends.append(self.time)
        self._last_release = now
        tm = self.link.tm
        if tm.flight == wire.FLIGHT_LAND and self.setpoint.mode is FlightMode.POSE:
            self.landing_by_itself = True
            raise RuntimeError("the flight unit is landing by itself: " + (tm.texts[-1] if tm.texts else ""))

    def _forward_mocap(self) -> None:
        poses = self.mocap.poses()
        self.mocap_poses = poses
        me = poses.get(self.cfg.mocap.robot_body)
        if me is None or me.t <= self._mocap_last:
            return
        self._mocap_last = me.t
        self.link.send_mocap(me.position, wire.xyzw_to_rpy(me.quaternion), me.t)

    def _sense(self) -> RobotState:
        tm = self.link.tm
        me = self.mocap_poses.get(self.cfg.mocap.robot_body)
        fresh = me is not None and time.monotonic() - me.t < self.cfg.mocap.max_age
        position = me.position.copy() if fresh and me is not None else tm.position.copy()
        joints = dict(self.servos.read_joints())
        joints.update({f"rotor_{i + 1}": float(a) for i, a in enumerate(tm.alphas)})
        joints["torso"] = tm.clutch
        rpy = tm.rpy.copy()
        rpy[2] = wrap_angle(float(rpy[2]))
        return RobotState(t=self.time, position=position, velocity=tm.velocity.copy(), rpy=rpy, omega=tm.omega.copy(),
                          joints=joints, foot_forces=self.servos.read_foot_forces(), mode=self.mode,
                          clutch_angle=tm.clutch, thrusts=tm.thrusts.copy(), alphas=tm.alphas.copy(),
                          holding=self._holding(joints, position))

    def _holding(self, joints: dict[str, float], position: np.ndarray) -> str | None:
        """The grippers' own evidence (both fingers stopped short of closed) names the nearest tracked object."""
        if not self._grippers_closed:
            return None
        fingers = [n for n in self.cfg.servos.grippers if n in self._actuated]
        if not fingers or not all(n in joints and joints[n] < self._actuated[n].limits[1] - FINGER_STALL
                                  for n in fingers):
            return None
        best, dist = None, NEAR_OBJECT
        for name, obj in self.world_objects.items():
            p = self.mocap_poses.get(obj.body)
            if p is not None and float(np.linalg.norm(p.position - position)) < dist:
                best, dist = name, float(np.linalg.norm(p.position - position))
        return best

    def telemetry(self) -> dict[str, float | str]:
        s, sp, tm = self._state, self.setpoint, self.link.tm
        flying = sp.mode is not FlightMode.OFF
        row: dict[str, float | str] = {"mode": self.mode.value}
        row.update(zip(("x", "y", "z"), map(float, s.position), strict=True))
        row.update(zip(("roll", "pitch", "yaw"), map(float, s.rpy), strict=True))
        row.update(zip(("x_des", "y_des", "z_des"), (float(v) if flying else math.nan for v in sp.position),
                       strict=True))
        row.update(zip(("roll_des", "pitch_des", "yaw_des"), (float(v) if flying else math.nan for v in sp.rpy),
                       strict=True))
        row.update(zip(("thrust_1", "thrust_2", "thrust_3"), map(float, s.thrusts), strict=True))
        row.update(zip(("alpha_1", "alpha_2", "alpha_3"), map(float, s.alphas), strict=True))
        row.update(contact_left=float(s.foot_forces[0]), contact_right=float(s.foot_forces[1]),
                   contact_target=float(sp.contact_force_target or 0.0))
        row["clutch"] = float(s.clutch_angle)
        row["flight_mode"] = sp.mode.value
        row["holding"] = s.holding or ""
        row["armed"] = float(tm.armed)
        row["unit_mode"] = wire.FLIGHT_NAMES.get(tm.flight, str(tm.flight))
        row["battery"] = float(tm.battery) if tm.battery is not None else math.nan
        return row

    def report_sections(self) -> dict[str, Any]:
        per = np.array(self.periods) if self.periods else np.zeros(1)
        link = self.link
        out: dict[str, Any] = {}
        if self.grabber is not None:
            g = self.grabber
            ages = np.array(g.used_ages) if g.used_ages else np.full(1, math.nan)
            out["camera"] = {"frames": g.grabbed, "used": len(g.used_ages), "stale": g.stale, "failures": g.failures,
                             "age_p50": round(float(np.percentile(ages, 50)), 4),
                             "age_max": round(float(ages.max()), 4), "error": g.error,
                             "longest_gaps": [[round(t - self.t0, 2), round(d, 3)]
                                              for t, d in sorted(sorted(g.gaps, key=lambda x: x[1])[-5:])]}
        return {**out, "link": {
            "clock_start": round(self.t0, 6), "ticks": len(self.periods), "misses": self.misses,
            "period_p50": round(float(np.percentile(per, 50)), 6),
            "period_p99": round(float(np.percentile(per, 99)), 6),
            "period_max": round(float(per.max()), 6), "sent": link.sent, "received": link.received,
            "resent_commands": link.resent, "keepalives": self.keepalives, "unit_messages": link.tm.texts[-20:],
            "servos_held": self.servos_held is not None,
            "longest_periods": [[round(self.period_ends[i], 2), round(self.periods[i], 3)]
                                for i in sorted(np.argsort(self.periods)[-5:].tolist())] if self.periods else [],
        }}

    def close(self) -> None:
        """Leave the robot safe: land it now if it flies (the unit's own landing), then disarm."""
        from aerohumanoid.robot.preflight import shutdown

        self._closing.set()
        if self._keepalive_thread is not None:
            self._keepalive_thread.join(1.0)
        try:
            shutdown(self)
            print(self.end_servos(), flush=True)
        finally:
            devices: list[Any] = [self.servos, self.mocap]
            if self.grabber is not None:
                self.grabber.stop(getattr(self.stereo, "read_timeout", 1.0) + 1.0)
                if not self.grabber.running:  # never release a capture another thread still reads
                    devices.append(self.stereo)
            for dev in devices:
                if dev is not None:
                    try:
                        dev.close()
                    except Exception:  # noqa: BLE001 - closing every device matters more than one's error
                        pass
            self.link.close()


def _camera_name(cfg: RobotFile) -> str:
    c = cfg.camera
    return "camera" if c is None else f"camera {c.source!r}" + (f" + {c.right!r}" if c.right is not None else "")
