"""Faults injected into the simulated robot: the robot breaks, the mission does not change.

Each fault is a spec (plain data in control/fault_specs.py: what a scenario file writes, see
docs/testing.md) and a model here that acts on the simulation itself — a rotor's thrust, a joint's
motor, the motion-capture and IMU readings, a marker body, an external force, a body's mass, the
camera images — never on a behaviour. :class:`FaultInjector` (``SimRobot.faults``) holds the
installed faults; the simulation calls it at a few marked places each tick, and the runner tells it
which state the mission entered (it is a runner observer, see mission/runner.py), which starts
``on_enter`` faults.

Triggers: ``at: <robot time s>`` or ``on_enter: <state path>`` (the first time the machine enters
that state or one inside it), plus ``after`` s; a fault lasts ``duration`` s (None: to the end).
Each fault measures what it did (``evidence``): e.g. the thrust the rotor made against what the
controller asked of it, or how far the motion-capture reading was from the truth.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pybullet as p

if TYPE_CHECKING:
    from aerohumanoid.control.fault_specs import FAULT_ADAPTER, FAULT_KINDS, FaultSpec
    from aerohumanoid.worlds.sim import SimRobot

_SPEC_NAMES = frozenset({"FAULT_ADAPTER", "FAULT_KINDS", "FaultSpec"})


def __getattr__(name: str) -> Any:
    """The fault specs' names, re-exported: their models are built (about 20 ms of pydantic schema)
    only when a fault is installed or named, not by every simulated run (docs/architecture.md,
    "Start-up")."""
    if name in _SPEC_NAMES:
        from aerohumanoid.control import fault_specs

        return getattr(fault_specs, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

_EPS = 1e-6  # s, slack on robot-time comparisons (the clock is a sum of dt)
STALL_TORQUE = 50.0
"""N·m, what holds a stalled (jammed) joint: far more than any of the robot's servos exert."""
WHEEL_FRICTION = 0.002
"""N·m, a passive wheel's bearing friction (as worlds/sim.py sets it)."""
COVER_GAP = 0.005
"""m, an occluding cover hangs this far in front of a marker's face."""
COVER_MARGIN = 1.3
"""the cover's side over the marker plate's."""
class FaultError(Exception):
    """A fault that cannot act on this world (no such joint, no marker, no camera)."""


# ---------------------------------------------------------------------------------------- models
class Fault:
    """One installed fault: ``start``/``stop`` change the simulation, ``tick`` runs every control
    tick while active (and re-commands what it must), ``evidence`` says what it measured."""

    def __init__(self, spec: Any, robot: SimRobot) -> None:
        self.spec = spec
        self.robot = robot
        self.start_time: float | None = None
        """s of robot time it starts (None: its state has not been entered yet)."""
        if spec.on_enter is None:
            self.start_time = (spec.at or 0.0) + spec.after
        self.started: float | None = None
        self.ended: float | None = None
        self.triggered_by: str | None = None

    @property
    def active(self) -> bool:
        return self.started is not None and self.ended is None

    def check(self) -> None:
        """Raise :class:`FaultError` if this fault cannot act on this world (called at install)."""

    def start(self) -> None: ...
    def stop(self) -> None: ...
    def tick(self) -> None: ...
    def before_physics(self, dt: float) -> None: ...

    def evidence(self) -> dict[str, Any]:
        return {}

    def images(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return left, right


class _ThrustLoss(Fault):
    def start(self) -> None:
        self.k = self.spec.rotor - 1
        self.robot.rotors.efficiency[self.k] = 1.0 - self.spec.fraction
        self._made = self._asked = 0.0

    def stop(self) -> None:
        self.robot.rotors.efficiency[self.k] = 1.0

    def tick(self) -> None:  # the thrust made (last tick) against the controller's command to it
        cmd = getattr(self.robot, "_command", None)
        asked = float(cmd.thrusts[self.k]) if cmd is not None else 0.0
        if asked > 0.5:
            self._made += float(self.robot.rotors.thrust[self.k])
            self._asked += min(asked, self.robot.params.flight_unit.thrust_max)

    def evidence(self) -> dict[str, Any]:
        return {"thrust_made_over_commanded": round(self._made / self._asked, 4) if self._asked else None}


class _Joint(Fault):
    def check(self) -> None:
        if self.spec.joint not in self.robot._jidx:
            raise FaultError(f"no joint '{self.spec.joint}' (joints: {', '.join(self.robot._jidx)})")

    def start(self) -> None:
        self.j = self.robot._jidx[self.spec.joint]
        self.held = self._angle()
        self._dev = 0.0

    def _angle(self) -> float:
        return float(p.getJointState(self.robot.body.id, self.j, physicsClientId=self.robot.client)[0])

    def stop(self) -> None:  # the simulation's next joint command takes a servo back; a wheel rolls again
        r = self.robot
        if self.j in r._wheel_idx:
            p.setJointMotorControl2(r.body.id, self.j, p.VELOCITY_CONTROL, targetVelocity=0.0, force=WHEEL_FRICTION,
                                    physicsClientId=r.client)

    def tick(self) -> None:
        r, cl = self.robot, self.robot.client
        if self.spec.kind == "joint_limp":
            p.setJointMotorControl2(r.body.id, self.j, p.VELOCITY_CONTROL, targetVelocity=0.0, force=0.0,
                                    physicsClientId=cl)
        else:
            p.setJointMotorControl2(r.body.id, self.j, p.POSITION_CONTROL, targetPosition=self.held,
                                    force=STALL_TORQUE, positionGain=0.5, velocityGain=1.0, physicsClientId=cl)
        self._dev = max(self._dev, abs(self._angle() - self._commanded()))

    def _commanded(self) -> float:
        r = self.robot
        name = self.spec.joint
        for i, lk in enumerate(r._actuated):
            if lk.name == name:
                return float(r._act_cmd[i])
        if name.startswith("rotor_"):
            return float(r._servo_cmd[int(name[-1]) - 1])
        if name == "torso":
            return float(r._clutch_cmd)
        return self.held

    def evidence(self) -> dict[str, Any]:
        return {"held_angle": round(self.held, 4), "final_angle": round(self._angle(), 4),
                "max_off_command": round(self._dev, 4)}


class _MocapDropout(Fault):
    def start(self) -> None:
        self.robot.mocap.frozen = True
        self._err = 0.0
        self._stale = 0

    def stop(self) -> None:
        self.robot.mocap.frozen = False

    def tick(self) -> None:
        sensed, true = self.robot.state().position, self.robot.truth()["position"]
        self._err = max(self._err, float(np.linalg.norm(sensed - true)))
        self._stale += 1

    def evidence(self) -> dict[str, Any]:
        return {"stale_ticks": self._stale, "max_reading_error": round(self._err, 4)}


class _MocapJump(Fault):
    def start(self) -> None:
        m = self.robot.mocap
        self._bias = m.bias
        m.bias = m.bias + np.asarray(self.spec.offset, float)  # a new array: tracked objects keep theirs
        self._off: list[np.ndarray] = []

    def stop(self) -> None:
        self.robot.mocap.bias = self._bias

    def tick(self) -> None:
        self._off.append(self.robot.state().position - self.robot.truth()["position"])

    def evidence(self) -> dict[str, Any]:
        mean = np.mean(self._off[-50:], axis=0) if self._off else None  # after the latency's old frames
        return {"reading_minus_truth": None if mean is None else [round(float(v), 4) for v in mean]}


class _ImuBias(Fault):
    def start(self) -> None:
        imu = self.robot.imu
        self._bias = (imu.att_bias, imu.gyro_bias)
        imu.att_bias = imu.att_bias + np.asarray(self.spec.attitude, float)
        imu.gyro_bias = imu.gyro_bias + np.asarray(self.spec.gyro, float)
        self._off: list[np.ndarray] = []

    def stop(self) -> None:
        self.robot.imu.att_bias, self.robot.imu.gyro_bias = self._bias

    def tick(self) -> None:
        d = self.robot.state().rpy - self.robot.truth()["rpy"]
        self._off.append((d + np.pi) % (2 * np.pi) - np.pi)

    def evidence(self) -> dict[str, Any]:
        mean = np.mean(self._off, axis=0) if self._off else None
        return {"attitude_reading_minus_truth": None if mean is None else [round(float(v), 4) for v in mean]}


def world_markers(client: int) -> dict[int, tuple[int, str, float]]:
    """body id → (ArUco id, dictionary, size m) of every marker body in the client (see worlds/markers.py)."""
    from aerohumanoid.worlds.markers import marker_info

    out = {}
    for i in range(p.getNumBodies(physicsClientId=client)):
        body = p.getBodyUniqueId(i, physicsClientId=client)
        info = marker_info(client, body)
        if info is not None:
            out[body] = info
    return out


class _Marker(Fault):
    def check(self) -> None:
        self._targets()

    def _targets(self) -> dict[int, tuple[int, str, float]]:
        found = {b: m for b, m in world_markers(self.robot.client).items()
                 if self.spec.marker is None or m[0] == self.spec.marker}
        if not found:
            which = "" if self.spec.marker is None else f" with id {self.spec.marker}"
            raise FaultError(f"no ArUco marker{which} in this world")
        return found


class _MarkerOccluded(_Marker):
    def start(self) -> None:
        from aerohumanoid.worlds.markers import plate_side

        cl = self.robot.client
        self.covers = []
        for body, (_, dictionary, size) in self._targets().items():
            pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=cl)
            normal = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)[:, 2]
            half = COVER_MARGIN * plate_side(dictionary, size) / 2
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[half, half, 0.001], rgbaColor=[0.5, 0.5, 0.5, 1],
                                      physicsClientId=cl)
            self.covers.append(p.createMultiBody(0.0, -1, vis, basePosition=list(np.asarray(pos) + COVER_GAP * normal),
                                                 baseOrientation=orn, physicsClientId=cl))
        self._frames = 0

    def stop(self) -> None:
        for c in self.covers:
            p.removeBody(c, physicsClientId=self.robot.client)

    def images(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self._frames += 1
        return left, right

    def evidence(self) -> dict[str, Any]:
        return {"covers": len(self.covers), "frames_while_covered": self._frames}


class _MarkerMoved(_Marker):
    def start(self) -> None:
        from aerohumanoid.worlds.markers import marker_corners_world

        r, cl = self.robot, self.robot.client
        self.moved = {}
        for body, (_, dictionary, size) in self._targets().items():
            before = marker_corners_world(cl, body, dictionary, size)
            pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=cl)
            new = np.asarray(pos) + np.asarray(self.spec.offset, float)
            p.resetBasePositionAndOrientation(body, new.tolist(), orn, physicsClientId=cl)
            after = marker_corners_world(cl, body, dictionary, size)
            for i, region in enumerate(r.render_regions):  # the rendering's supersampled box follows it
                if region.shape == before.shape and np.allclose(region, before):
                    r.render_regions[i] = after
            self.moved[body] = (list(map(float, pos)), new.tolist())
        r._clear_ticks = 0  # a body jumped: the proximity check looks again before this tick's physics

    def evidence(self) -> dict[str, Any]:
        return {"marker_positions": [{"from": a, "to": b} for a, b in self.moved.values()]}


class _Gust(Fault):
    def start(self) -> None:
        self._impulse = np.zeros(3)

    def before_physics(self, dt: float) -> None:
        r = self.robot
        com, _ = p.getBasePositionAndOrientation(r.body.id, physicsClientId=r.client)
        p.applyExternalForce(r.body.id, -1, list(self.spec.force), com, p.WORLD_FRAME, physicsClientId=r.client)
        self._impulse += np.asarray(self.spec.force) * dt

    def evidence(self) -> dict[str, Any]:
        return {"impulse": [round(float(v), 4) for v in self._impulse]}


class _PayloadMass(Fault):
    def check(self) -> None:
        r = self.robot
        if float(p.getDynamicsInfo(r.body.id, -1, physicsClientId=r.client)[0]) + self.spec.error <= 0:
            raise FaultError(f"a payload error of {self.spec.error} kg leaves the flight unit no mass")

    def start(self) -> None:
        r = self.robot
        self.before = float(p.getDynamicsInfo(r.body.id, -1, physicsClientId=r.client)[0])
        p.changeDynamics(r.body.id, -1, mass=self.before + self.spec.error, physicsClientId=r.client)

    def stop(self) -> None:
        p.changeDynamics(self.robot.body.id, -1, mass=self.before, physicsClientId=self.robot.client)

    def evidence(self) -> dict[str, Any]:
        r = self.robot
        now = float(p.getDynamicsInfo(r.body.id, -1, physicsClientId=r.client)[0])
        return {"flight_unit_mass": [round(self.before, 4), round(now if self.active else self.before
                                                                  + self.spec.error, 4)]}


class _CameraBlackout(Fault):
    def check(self) -> None:
        if self.robot.camera is None:
            raise FaultError("this simulation has no head camera to black out")

    def start(self) -> None:
        self._frames = 0

    def images(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self._frames += 1
        return np.zeros_like(left), np.zeros_like(right)

    def evidence(self) -> dict[str, Any]:
        return {"black_frames": self._frames}


class _AdhesiveWeak(Fault):
    def check(self) -> None:
        if self.robot.scene.get("adhesive") is None:
            raise FaultError("this world has no wall adhesive")

    def _set(self, hold: float) -> None:
        adhesive = self.robot.scene["adhesive"]
        adhesive.hold = hold
        if adhesive.bond is not None:  # a bond made before the fault weakens with it
            p.changeConstraint(adhesive.bond, maxForce=hold, physicsClientId=self.robot.client)

    def start(self) -> None:
        adhesive = self.robot.scene["adhesive"]
        self._hold = adhesive.hold
        self._set(self.spec.hold)
        self._bonded = False
        self._heights = [float(adhesive.plate.true_pose()[2, 3])] * 2  # the plate's centre: at the start, now

    def stop(self) -> None:
        self._set(self._hold)

    def tick(self) -> None:
        adhesive = self.robot.scene["adhesive"]
        self._bonded = self._bonded or adhesive.bond is not None
        self._heights[1] = float(adhesive.plate.true_pose()[2, 3])

    def evidence(self) -> dict[str, Any]:
        return {"bonded": self._bonded, "plate_height": [round(h, 4) for h in self._heights]}


_MODELS: dict[str, type[Fault]] = {
    "thrust_loss": _ThrustLoss, "joint_limp": _Joint, "joint_stall": _Joint, "mocap_dropout": _MocapDropout,
    "mocap_jump": _MocapJump, "imu_bias": _ImuBias, "marker_occluded": _MarkerOccluded,
    "marker_moved": _MarkerMoved, "gust": _Gust, "payload_mass": _PayloadMass, "camera_blackout": _CameraBlackout,
    "adhesive_weak": _AdhesiveWeak,
}


# -------------------------------------------------------------------------------------- injector
class FaultInjector:
    """The faults installed in one :class:`~aerohumanoid.worlds.sim.SimRobot` (empty by default).

    The simulation calls :meth:`tick` once per control tick (after its joint commands, before
    physics), :meth:`before_physics` before each physics step, :meth:`images` on each stereo pair
    and :meth:`telemetry` for each log row. As a runner observer it hears :meth:`on_state`.
    """

    def __init__(self, robot: SimRobot) -> None:
        self.robot = robot
        self.faults: list[Fault] = []
        self.events: list[dict[str, Any]] = []
        """{t, fault (index), kind, event: 'start' | 'end'} in robot time."""

    def install(self, specs: Sequence[Any]) -> None:
        """Add faults (specs, or plain dicts as a scenario file gives them)."""
        from aerohumanoid.control.fault_specs import FAULT_ADAPTER

        for i, s in enumerate(specs):
            spec = FAULT_ADAPTER.validate_python(s) if isinstance(s, Mapping) else s
            fault = _MODELS[spec.kind](spec, self.robot)
            try:
                fault.check()
            except FaultError as e:
                raise FaultError(f"fault {i + 1} ({spec.kind}): {e}") from None
            self.faults.append(fault)

    # ---- runner observer ----------------------------------------------------------------------
    def on_start(self, runner: Any) -> None: ...

    def on_state(self, t: float, state: str) -> None:
        for f in self.faults:
            on = f.spec.on_enter
            if on and f.start_time is None and (state == on or state.startswith(on + "/")):
                f.start_time = t + f.spec.after
                f.triggered_by = state

    def on_tick(self, t: float, row: Mapping[str, Any]) -> None: ...
    def on_message(self, t: float, text: str) -> None: ...
    def on_end(self, report: dict[str, Any]) -> None:
        if self.faults:
            report["faults"] = self.summary()

    # ---- simulation hooks ---------------------------------------------------------------------
    def tick(self) -> None:
        t = self.robot.time
        for i, f in enumerate(self.faults):
            if f.started is None and f.start_time is not None and t >= f.start_time - _EPS:
                f.start()
                f.started = t
                self._event(i, f, "start")
            elif f.active and f.spec.duration is not None and t >= f.started + f.spec.duration - _EPS:
                f.stop()
                f.ended = t
                self._event(i, f, "end")
            if f.active:
                f.tick()

    def before_physics(self, dt: float) -> None:
        for f in self.faults:
            if f.active:
                f.before_physics(dt)

    def images(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        for f in self.faults:
            if f.active:
                left, right = f.images(left, right)
        return left, right

    def telemetry(self) -> dict[str, str]:
        """The log column ``faults``: the kinds of the faults active now, joined by '+'."""
        return {"faults": "+".join(f.spec.kind for f in self.faults if f.active)} if self.faults else {}

    # ---- results ------------------------------------------------------------------------------
    def _event(self, i: int, f: Fault, event: str) -> None:
        self.events.append({"t": round(self.robot.time, 6), "fault": i, "kind": f.spec.kind, "event": event})

    def summary(self) -> list[dict[str, Any]]:
        """Each fault: its spec, when it started and ended (None: never / not), what triggered it
        and what it measured."""
        out = []
        for f in self.faults:
            started, ended = (None if v is None else round(v, 6) for v in (f.started, f.ended))
            out.append({"spec": f.spec.model_dump(exclude_none=True), "started": started, "ended": ended,
                        "triggered_by": f.triggered_by, "evidence": f.evidence() if f.started is not None else {}})
        return out


__all__ = ["FAULT_ADAPTER", "FAULT_KINDS", "Fault", "FaultError", "FaultInjector", "FaultSpec", "world_markers"]
