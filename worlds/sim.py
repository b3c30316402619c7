"""The simulated robot: PyBullet physics behind the robot interface that behaviours use.

One control tick (100 Hz) = the onboard flight controller's update on the *sensed* state, servo and
joint targets advanced at their speed limits, then ``substeps`` physics steps, each re-applying the
lagged rotor thrusts and reaction torques (PyBullet clears external forces after every step).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import pybullet as p

from aerohumanoid.control.flight import FlightController
from aerohumanoid.control.model import RobotModel, build_model
from aerohumanoid.control.params import RobotParams
from aerohumanoid.control.trajectory import clamp
from aerohumanoid.control.types import FlightCommand, FlightMode, FlightSetpoint, Mode, RobotState
from aerohumanoid.worlds.body import Body, build_body
from aerohumanoid.worlds.camera import StereoCameraModel, disconnecting, render_stereo, renderer_of
from aerohumanoid.worlds.devices import ForceSensors, Imu, Mocap, Rotors, SensedState, floats3, slew
from aerohumanoid.worlds.faults import FaultInjector
from aerohumanoid.worlds.grasp import GraspMonitor
from aerohumanoid.worlds.rates import (
    _BREAKING_THRESHOLD,
    AIR_SOLVER_ITERATIONS,
    AIR_SUBSTEPS,
    CLEAR_RANGE,
    CONTACT_BREAKING_THRESHOLD,
    CONTACT_MARGIN,
    LOOSE_SPEED,
    LOOSE_SUBSTEPS_MAX,
    LOOSE_TRAVEL,
    OTHERS_SPEED,
    PHYSICS_SUBSTEPS,
    ROBOT_RADIUS,
    SOLVER_ITERATIONS,
    SOLVER_RESIDUAL,
    WHEEL_SOLVER_ITERATIONS,
    WHEEL_SUBSTEPS,
)

JOINT_POSITION_GAIN = 0.3
"""PyBullet position-motor gain of the humanoid's servos (fraction of the error corrected per step)."""
FINGER_CLOSED = 0.02
"""m, finger travel when closed on nothing."""
FINGER_STALL = 0.002
"""m, a finger stopped this much short of closed is holding something."""


class FollowCamera:
    """The PyBullet window's camera: follows the robot (keeping the distance, yaw and pitch the mouse
    sets), or stays where the mouse leaves it; :data:`TOGGLE_KEY` switches between the two."""

    TOGGLE_KEY = ord("f")

    def __init__(self, client: int, distance: float = 1.8, yaw: float = -60.0, pitch: float = -20.0) -> None:
        self.client = client
        self.following = True
        self._view = (distance, yaw, pitch)
        self._set(np.zeros(3))

    def _set(self, target: np.ndarray) -> None:
        distance, yaw, pitch = self._view
        p.resetDebugVisualizerCamera(distance, yaw, pitch, [float(v) for v in target], physicsClientId=self.client)

    def update(self, target: np.ndarray) -> None:
        """Once per control tick with the robot's position (3,) m: read the keyboard, move the view."""
        keys = p.getKeyboardEvents(physicsClientId=self.client)
        if keys.get(self.TOGGLE_KEY, 0) & p.KEY_WAS_TRIGGERED:
            self.following = not self.following
        if not self.following:
            return
        cam = p.getDebugVisualizerCamera(physicsClientId=self.client)
        if cam and len(cam) >= 11 and cam[10] > 0:  # the user's orbit and zoom (yaw, pitch, distance)
            self._view = (cam[10], cam[8], cam[9])
        self._set(target)


class SimRobot:
    """The robot in a PyBullet world. Implements the behaviours' ``Robot`` protocol and the runner's
    backend (``step``, ``telemetry``, ``time``, ``world_objects``, ``close``)."""

    def __init__(self, client: int, params: RobotParams, *, seed: int = 0, floor_id: int,
                 world_objects: dict[str, Any] | None = None, model: RobotModel | None = None,
                 substeps: int = PHYSICS_SUBSTEPS, visual: bool = False,
                 camera: StereoCameraModel | None = None) -> None:
        """Build the body in its leg posture with its actuators, sensors and flight controller (one long
        list of a few lines each: the state every tick reads, set up once)."""
        self.client = client
        self.params = params
        self.model = model or build_model(params)
        self.dt = params.control.dt
        self.substeps = substeps
        self.air_substeps = AIR_SUBSTEPS
        """Substeps while nothing is near (set it to ``substeps`` to step at the contact rate always)."""
        self.wheel_substeps = WHEEL_SUBSTEPS
        """Substeps on the wheels holding nothing (set it to ``substeps`` for the contact rate there too)."""
        self._active_substeps = substeps
        self.air_solver_iterations = AIR_SOLVER_ITERATIONS
        """Solver iterations while nothing is near (the joints carry no contact load)."""
        self._active_iterations = SOLVER_ITERATIONS
        self.time = 0.0
        self.floor_id = floor_id
        self.world_objects: dict[str, Any] = dict(world_objects or {})
        self.camera = camera
        """The head stereo camera's calibration (None: no camera in this simulation)."""
        self.render_regions: list[np.ndarray] = []
        """World point sets (N, 3) worth supersampling when rendering (e.g. marker corners)."""
        self.render_roi_only = True
        """With render_regions, render only around them (the rest of the frame a flat fill, see
        worlds/camera.py): the same pixels where the markers are, ~4× cheaper (bench/bench_perception.py)."""
        rng = np.random.default_rng(seed)
        self.rng = rng
        p.setPhysicsEngineParameter(fixedTimeStep=self.dt / substeps, numSolverIterations=SOLVER_ITERATIONS,
                                    solverResidualThreshold=SOLVER_RESIDUAL, physicsClientId=client)
        if CONTACT_BREAKING_THRESHOLD is not None:
            p.setPhysicsEngineParameter(contactBreakingThreshold=CONTACT_BREAKING_THRESHOLD, physicsClientId=client)

        posture = self.model.postures["leg"]
        sole_z = self.model.sole_corners(posture)[:, 2].min()
        self.body: Body = build_body(client, self.model, np.array([0.0, 0.0, -sole_z + 0.0005]), visual=visual)
        bid = self.body.id
        self._joint_links = [lk for lk in self.model.links[1:] if lk.joint != "fixed"]
        self._jidx = {lk.name: self.body.link_index[lk.name] for lk in self._joint_links}
        self._jnames, self._jidx_list = list(self._jidx), list(self._jidx.values())
        self._com_offset = tuple(float(v) for v in self.body.base_com_offset)
        self._clear_ticks = 0
        self._contacts: tuple[Any, ...] = ()
        """The robot's contact points as the last sensing read them (getContactPoints)."""
        self._apart = False
        """Whether the proximity check proved the robot farther than CONTACT_MARGIN from every other body
        after this tick's physics, more than PyBullet keeps contact points at (its contactBreakingThreshold,
        CONTACT_BREAKING_THRESHOLD): then sensing knows there are none without asking."""
        self.collide_apart = False
        """Keep the robot in PyBullet's collision detection while it is apart (True: to compare)."""
        self._colliding = True
        self._colliders = [i for i in range(-1, p.getNumJoints(bid, physicsClientId=client))
                           if p.getCollisionShapeData(bid, i, physicsClientId=client)]
        self._sent: dict[str, Any] = {}
        """The joint motor commands last sent to PyBullet (which keeps them until changed)."""
        for lk in self._joint_links:  # the initial posture, set before the mission starts
            p.resetJointState(bid, self._jidx[lk.name], posture.get(lk.name, 0.0), physicsClientId=client)

        self._actuated = [lk for lk in self._joint_links if lk.group in ("neck", "arm", "leg", "gripper")]
        self._act_idx = [self._jidx[lk.name] for lk in self._actuated]
        self._act_names = frozenset(lk.name for lk in self._actuated)
        self._act_force = [lk.max_torque for lk in self._actuated]
        self._act_speed = np.array([lk.max_speed for lk in self._actuated])
        self._act_cmd = np.array([posture.get(lk.name, 0.0) for lk in self._actuated])
        self._act_goal = self._act_cmd.copy()
        self._act_goal_speed = self._act_speed.copy()
        self._act_settled = False
        """Whether every servo command is at its goal (then nothing is slewed or sent until a new goal)."""
        self._servo_idx = [self._jidx[f"rotor_{i}"] for i in (1, 2, 3)]
        self._servo_cmd = [0.0, 0.0, 0.0]
        """rad, the vectoring servos' commands (slewed at their speed limit)."""
        self._rotor_origin = [tuple(-float(c) for c in self.model.links[self.model.index[f"rotor_{i}"]].com)
                              for i in (1, 2, 3)]
        """Each rotor link's origin in its inertial (centre-of-mass) frame, where PyBullet's LINK_FRAME
        forces act (build_body gives the inertial frames the links' orientation)."""
        self._clutch_idx = self._jidx["torso"]
        self._clutch_goal: float | None = posture["torso"]
        self._clutch_cmd = posture["torso"]
        self._wheel_idx = [self._jidx[lk.name] for lk in self._joint_links if lk.group == "wheel"]
        self._foot_links = {
            side: {self._jidx[n] for n in (f"{side}_foot", f"{side}_wheel_in", f"{side}_wheel_out")}
            for side in ("l", "r")
        }
        # passive wheels: only bearing friction
        p.setJointMotorControlArray(bid, self._wheel_idx, p.VELOCITY_CONTROL, targetVelocities=[0.0] * 4,
                                    forces=[0.002] * 4, physicsClientId=client)
        self._apply_joint_commands()

        fu = params.flight_unit
        self.rotors = Rotors(fu, rng)
        self._servo_step = fu.servo_speed * self.dt
        self._servo_force = [fu.servo_torque] * 3
        self._servo_gains = ([0.5] * 3, [1.0] * 3)
        self.mocap = Mocap(params.sensing, rng, self.dt)
        self.imu = Imu(params.sensing, rng)
        self.force_sensors = ForceSensors(params.sensing, rng)
        self._noise_draws = Mocap.NOISE + Imu.NOISE + ForceSensors.NOISE
        self._z_sense: list[float] | None = None
        """The sensors' standard-normal draws for the next sensing, if the tick drew them already."""
        self.controller = FlightController(params, self.model.inertia_about_cog(posture))
        self.setpoint = FlightSetpoint()
        self.mode = Mode.LEG
        self.holding: str | None = None
        hands = {side: {self._jidx[f"{side}_hand"], self._jidx[f"{side}_finger"]} for side in ("l", "r")}
        self.grasp = GraspMonitor(client, bid, hands, {side: self._jidx[f"{side}_finger"] for side in ("l", "r")})
        """Fixes a held object to the hands while both touch it (docs/architecture.md); worlds add graspable objects."""
        self._grippers_closed = False
        self.tick_hooks: list[Callable[[], None]] = []
        """Called after each control tick's physics (world logic: object tracking, the wall's adhesive)."""
        self.image_hooks: list[Callable[[float, np.ndarray, np.ndarray, np.ndarray], None]] = []
        """Called with (t, left, right, T_world_left) each time the head camera takes a stereo pair
        (recording, docs/recording.md); the camera renders only when a behaviour asks for a pair."""
        self.scene: dict[str, Any] = {}
        """The world's own bodies and devices (evaluation and tests only)."""
        gui = p.getConnectionInfo(physicsClientId=client).get("connectionMethod") == p.GUI
        self.follow: FollowCamera | None = FollowCamera(client) if gui else None
        """The GUI window's camera (``--gui`` only): follows the robot, 'f' frees it."""
        self._alphas = [0.0, 0.0, 0.0]
        """rad, the vectoring servos' angles as the last sensing read them."""
        self._cmd: tuple[list[float], list[float], list[float], list[float], bool] | None = None
        """The flight controller's last command, plain floats (FlightController.update_floats)."""
        self.faults = FaultInjector(self)  # faults: worlds/faults.py, docs/testing.md
        self._sense()

    # ----------------------------------------------------------------- truth and sensing
    def _truth_pose(self) -> tuple[list[float], list[float], list[float], list[float]]:
        """(frame position, rpy, world linear velocity of the frame, body angular rate), plain
        floats: for 3-vectors numpy's per-call overhead exceeds the maths."""
        cl = self.client
        com, quat = p.getBasePositionAndOrientation(self.body.id, physicsClientId=cl)
        v, w = p.getBaseVelocity(self.body.id, physicsClientId=cl)
        m = p.getMatrixFromQuaternion(quat)
        ox, oy, oz = self._com_offset
        rx = m[0] * ox + m[1] * oy + m[2] * oz
        ry = m[3] * ox + m[4] * oy + m[5] * oz
        rz = m[6] * ox + m[7] * oy + m[8] * oz
        wx, wy, wz = w
        pos = [com[0] - rx, com[1] - ry, com[2] - rz]
        vel = [v[0] - (wy * rz - wz * ry), v[1] - (wz * rx - wx * rz), v[2] - (wx * ry - wy * rx)]
        omega_b = [m[0] * wx + m[3] * wy + m[6] * wz, m[1] * wx + m[4] * wy + m[7] * wz,
                   m[2] * wx + m[5] * wy + m[8] * wz]
        return pos, list(p.getEulerFromQuaternion(quat)), vel, omega_b

    def _near_contact(self) -> bool:
        """Whether the robot touches, or is within CONTACT_MARGIN of, any other body (the touching is
        what the last sensing read; nothing has stepped since)."""
        bid, cl = self.body.id, self.client
        self._apart = False
        if self._contacts:
            self._clear_ticks = 0
            return True
        if self._clear_ticks > 0:  # nothing can have come within CONTACT_MARGIN yet (see below)
            self._clear_ticks -= 1
            self._apart = _BREAKING_THRESHOLD < CONTACT_MARGIN
            return False
        near = False
        clear = True
        for i in range(p.getNumBodies(physicsClientId=cl)):
            other = p.getBodyUniqueId(i, physicsClientId=cl)
            if other != bid and (pts := p.getClosestPoints(bid, other, CLEAR_RANGE, physicsClientId=cl)):
                clear = False
                if min(c[8] for c in pts) < CONTACT_MARGIN:
                    near = True
                    break
        if clear:  # nothing within CLEAR_RANGE: the gap closes at most this fast
            _, _, vel, omega = self._truth
            speed = (float(np.linalg.norm(np.array(vel))) + ROBOT_RADIUS * float(np.linalg.norm(np.array(omega)))
                     + OTHERS_SPEED)
            self._clear_ticks = int((CLEAR_RANGE - CONTACT_MARGIN) / (speed * self.dt)) - 1
            # this tick's physics closes the gap by less than CLEAR_RANGE − CONTACT_MARGIN
            self._apart = self._clear_ticks >= 0 and _BREAKING_THRESHOLD < CONTACT_MARGIN
        return near

    def _loose_substeps(self) -> int:
        """Physics steps this tick's loose objects need: 0 if none moves faster than LOOSE_SPEED (its speed
        plus its turn rate times half its largest size), else the contact rate or more, so that none
        goes further than LOOSE_TRAVEL of its thinnest size in one. One faster than OTHERS_SPEED has
        the proximity check run this tick."""
        need = 0
        for obj in self.world_objects.values():
            if getattr(obj, "mass", 0.0) > 0.0:
                (vx, vy, vz), (wx, wy, wz) = p.getBaseVelocity(obj.body, physicsClientId=self.client)
                speed = (math.sqrt(vx * vx + vy * vy + vz * vz)
                         + 0.5 * max(obj.size) * math.sqrt(wx * wx + wy * wy + wz * wz))
                if speed > OTHERS_SPEED:
                    self._clear_ticks = 0
                if speed > LOOSE_SPEED:
                    travel = math.ceil(speed * self.dt / (LOOSE_TRAVEL * min(obj.size)))
                    need = max(need, self.substeps, min(travel, LOOSE_SUBSTEPS_MAX))
        return need

    def _set_colliding(self, on: bool) -> None:
        """Put the robot's links into PyBullet's collision detection, or take them out: out only for
        the ticks the proximity check has proved it apart (no contact point can arise in their
        physics), where the links' broadphase and narrowphase, which find nothing, are a third of a
        step (docs/architecture.md)."""
        group, mask = (1, -1) if on else (0, 0)  # PyBullet's own for a dynamic link, or none
        for link in self._colliders:
            p.setCollisionFilterGroupMask(self.body.id, link, group, mask, physicsClientId=self.client)
        self._colliding = on

    def _contact_forces(self) -> tuple[float, float]:
        """N, the true load on each foot (sole and wheels): the upward part of each contact force on it,
        from whatever it stands on (the floor, a barrier's top, a stand's). The heel sensors are load
        cells: they feel what holds the foot up, not what it is, and not a toe pushed sideways."""
        left, right = self._foot_links["l"], self._foot_links["r"]
        fl = fr = 0.0
        me = self.body.id
        for c in self._contacts:
            if c[2] != me and (up := c[9] * c[7][2]) > 0.0:  # normal force × its normal's z (on B, towards A: us)
                if c[3] in left:
                    fl += up
                elif c[3] in right:
                    fr += up
        return fl, fr

    def _sense(self) -> None:
        """Read the truth once per tick (kept for :meth:`truth`, the proximity check and the
        telemetry) and what the sensors make of it."""
        pos, rpy, vel, omega_b = self._truth = self._truth_pose()
        self._contacts = () if self._apart else p.getContactPoints(bodyA=self.body.id, physicsClientId=self.client)
        self._true_contact = self._contact_forces()
        z = self._z_sense  # drawn with the tick's (step), or now, in the order the sensors draw them
        if z is None:
            z = self.rng.standard_normal(self._noise_draws).tolist()
        self._z_sense = None
        m_pos, m_vel = self.mocap.measure_floats(pos, z[:3])
        m_rpy, m_omega = self.imu.measure_floats(rpy, omega_b, z[3:9])
        self._sensed = (m_pos, m_vel, m_rpy, m_omega)
        """The sensed position, velocity, rpy and body rate as plain floats (what the controller reads)."""
        js = p.getJointStates(self.body.id, self._jidx_list, physicsClientId=self.client)
        joints = dict(zip(self._jnames, [s[0] for s in js], strict=True))
        self._alphas = alphas = [joints["rotor_1"], joints["rotor_2"], joints["rotor_3"]]
        # what the grippers report: both fingers closed on something, i.e. stopped short of closing
        # (their servo positions); the name is that of the object the hands are fixed to
        short = FINGER_CLOSED - FINGER_STALL
        stalled = joints["l_finger"] < short and joints["r_finger"] < short
        self.holding = self.holding if (self._grippers_closed and stalled) else None
        self._state = SensedState.of({
            "t": self.time, "_position": m_pos, "_velocity": m_vel, "_rpy": m_rpy, "_omega": m_omega,
            "joints": joints, "foot_forces": self.force_sensors.measure(self._true_contact, z[9:]),
            "mode": self.mode, "clutch_angle": joints["torso"], "_thrusts": self.rotors.thrust_now, "_alphas": alphas,
            "holding": self.holding,
        })

    def truth(self) -> dict[str, np.ndarray]:
        """Ground truth for evaluation only (behaviours must not use it): frame position, rpy, velocity."""
        pos, rpy, vel, omega_b = self._truth
        return {"position": np.array(pos), "rpy": np.array(rpy), "velocity": np.array(vel), "omega": np.array(omega_b)}

    def contacts(self) -> list[tuple[str, float]]:
        """(link name, normal force N) of every contact of the robot with the floor, for evaluation."""
        names = {i: n for n, i in self.body.link_index.items()}
        names[-1] = self.model.base.name
        return [(names[c[3]], c[9]) for c in p.getContactPoints(bodyA=self.body.id, bodyB=self.floor_id,
                                                                 physicsClientId=self.client)]

    # ----------------------------------------------------------------- Robot protocol
    def state(self) -> RobotState:
        return self._state

    def set_flight(self, setpoint: FlightSetpoint) -> None:
        self.setpoint = setpoint

    def set_joint_targets(self, targets: Mapping[str, float], speed: float | None = None) -> None:
        for i, lk in enumerate(self._actuated):
            if lk.name in targets:
                lo, hi = lk.limits
                self._act_goal[i] = min(max(float(targets[lk.name]), lo), hi)
                self._act_goal_speed[i] = lk.max_speed if speed is None else min(speed, lk.max_speed)
        self._act_settled = False
        unknown = targets.keys() - self._act_names
        if unknown:
            raise KeyError(f"no such actuated joint(s): {', '.join(sorted(unknown))}")

    def set_grippers(self, closed: bool) -> None:
        travel = FINGER_CLOSED if closed else 0.0
        self.set_joint_targets({"l_finger": travel, "r_finger": travel})
        self._grippers_closed = closed
        if not closed:  # the grasp constraint goes at release (docs/architecture.md)
            self.grasp.release()
            self.holding = None

    def set_clutch(self, angle: float | None) -> None:
        self._clutch_goal = angle

    def set_mode(self, mode: Mode) -> None:
        self.mode = mode

    def stereo_images(self) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) RGB images rendered from the head link's true pose now."""
        if self.camera is None:
            raise RuntimeError("this simulation has no head camera calibration")
        st = p.getLinkState(self.body.id, self.body.link_index["head"], computeForwardKinematics=True,
                            physicsClientId=self.client)
        T_world_head = np.eye(4)
        T_world_head[:3, :3] = np.array(p.getMatrixFromQuaternion(st[5])).reshape(3, 3)
        T_world_head[:3, 3] = st[4]
        T_world_left = T_world_head @ self.model.camera_in_head()
        left, right = self.faults.images(*render_stereo(
            self.client, T_world_left, self.camera, regions=self.render_regions or None,
            roi_only=self.render_roi_only, rng=self.rng, noise_std=1.0))  # faults: a blacked-out camera
        for hook in self.image_hooks:
            hook(self.time, left, right, T_world_left)
        return left, right

    # ----------------------------------------------------------------- stepping
    def _apply_joint_commands(self) -> None:
        """Slew the servo and clutch targets and send those that changed (PyBullet keeps a joint
        motor's command until it is changed, so an unchanged target is not sent again)."""
        sent = self._sent
        if not self._act_settled:  # the servos' commands have not all reached their goals yet
            cmd, goal = self._act_cmd, self._act_goal
            if not np.array_equal(cmd, goal):  # slew, landing exactly on the goal (cmd + (goal − cmd) may miss it)
                step = self._act_goal_speed * self.dt
                self._act_cmd = np.where(np.abs(goal - cmd) <= step, goal, slew(cmd, goal, step))
            self._act_settled = bool(np.array_equal(self._act_cmd, goal))
            targets = self._act_cmd.tolist()
            if sent.get("act") != targets:
                p.setJointMotorControlArray(self.body.id, self._act_idx, p.POSITION_CONTROL,
                                            targetPositions=targets, forces=self._act_force,
                                            positionGains=[JOINT_POSITION_GAIN] * len(self._act_idx),
                                            velocityGains=[1.0] * len(self._act_idx), physicsClientId=self.client)
                sent["act"] = targets
        if self._clutch_goal is None:
            if sent.get("clutch", "unsent") is not None:
                p.setJointMotorControl2(self.body.id, self._clutch_idx, p.VELOCITY_CONTROL, targetVelocity=0.0,
                                        force=0.0, physicsClientId=self.client)
                sent["clutch"] = None
        else:
            step = 0.5 * self.dt
            gap = self._clutch_goal - self._clutch_cmd
            self._clutch_cmd = self._clutch_goal if abs(gap) <= step else self._clutch_cmd + min(max(gap, -step), step)
            if sent.get("clutch", math.nan) != self._clutch_cmd:
                p.setJointMotorControl2(self.body.id, self._clutch_idx, p.POSITION_CONTROL,
                                        targetPosition=self._clutch_cmd, force=self.params.clutch.torque,
                                        positionGain=0.5, velocityGain=1.0, physicsClientId=self.client)
                sent["clutch"] = self._clutch_cmd

    @property
    def _command(self) -> FlightCommand | None:
        """The flight controller's last command (None before the first tick), for faults (worlds/faults.py)."""
        return None if self._cmd is None else FlightCommand.of_floats(self._cmd)

    def step(self) -> None:
        """Advance one control tick."""
        position, velocity, rpy, omega = self._sensed
        cmd = self._cmd = self.controller.update_floats(self.time, position, velocity, rpy, omega, self.setpoint,
                                                        contact_force=sum(self._state.foot_forces), dt=self.dt)
        fu = self.params.flight_unit
        lo, hi, step = fu.alpha_min, fu.alpha_max, self._servo_step
        # the servos slew towards the saturated command (plain floats: devices.slew on 3 elements)
        (c0, c1, c2), (a0, a1, a2) = self._servo_cmd, cmd[1]
        self._servo_cmd = servo = [c0 + clamp(clamp(a0, lo, hi) - c0, -step, step),
                                   c1 + clamp(clamp(a1, lo, hi) - c1, -step, step),
                                   c2 + clamp(clamp(a2, lo, hi) - c2, -step, step)]
        bid, cl = self.body.id, self.client
        if self._sent.get("servo") != servo:
            p.setJointMotorControlArray(bid, self._servo_idx, p.POSITION_CONTROL, targetPositions=servo,
                                        forces=self._servo_force, positionGains=self._servo_gains[0],
                                        velocityGains=self._servo_gains[1], physicsClientId=cl)
            self._sent["servo"] = servo
        self._apply_joint_commands()
        faults = self.faults if self.faults.faults else None  # faults (worlds/faults.py), if installed
        if faults is not None:
            faults.tick()
        thrust_cmd = cmd[0] if self.setpoint.mode != FlightMode.OFF else [0.0, 0.0, 0.0]
        loose = self._loose_substeps()
        near = self._near_contact()
        if (collide := not self._apart or self.collide_apart) != self._colliding:  # apart: nothing touches it
            self._set_colliding(collide)
        substeps = max(self.substeps if near else min(self.substeps, self.air_substeps), loose)
        on_wheels = near and not loose and self.mode is Mode.WHEEL and self.grasp.held is None
        if on_wheels:
            substeps = min(substeps, self.wheel_substeps)
        # a held object hangs from the hands on constraints: it loads the joints, so the full count
        if self.grasp.held is not None or loose:
            iterations = SOLVER_ITERATIONS
        elif near:
            iterations = WHEEL_SOLVER_ITERATIONS if on_wheels else SOLVER_ITERATIONS
        else:
            iterations = self.air_solver_iterations
        if (substeps, iterations) != (self._active_substeps, self._active_iterations):
            p.setPhysicsEngineParameter(fixedTimeStep=self.dt / substeps, numSolverIterations=iterations,
                                        physicsClientId=cl)
            self._active_substeps, self._active_iterations = substeps, iterations
        sub_dt = self.dt / substeps
        rotors, servo_idx, at = self.rotors, self._servo_idx, self._rotor_origin
        force, torque, link_frame = p.applyExternalForce, p.applyExternalTorque, p.LINK_FRAME
        # the tick's noise in one draw: the rotors' fluctuation, then (unless a tick hook, which may
        # draw too, runs between) the sensors', the same numbers in the same order as drawn one by one
        n = Rotors.NOISE * substeps if rotors.noisy else 0
        if not self.tick_hooks:
            z = self.rng.standard_normal(n + self._noise_draws).tolist()
            self._z_sense = z[n:]
        elif n:
            z = self.rng.standard_normal(n).tolist()
        for k in range(substeps):
            thrust = rotors.command(thrust_cmd, sub_dt, z[3 * k:3 * k + 3] if n else None)
            if thrust[0] <= 1e-6 and thrust[1] <= 1e-6 and thrust[2] <= 1e-6:  # rotors off: nothing of theirs
                if faults is not None:  # a gust pushes a standing or driving robot too
                    faults.before_physics(sub_dt)
                p.stepSimulation(physicsClientId=cl)
                continue
            reaction = rotors.reaction_torques()
            # along each rotor link's z axis (its thrust axis), at its origin; in the link's frame,
            # so PyBullet turns them by the link's pose itself (docs/architecture.md)
            for i in range(3):
                if thrust[i] > 1e-6:
                    force(bid, servo_idx[i], (0.0, 0.0, thrust[i]), at[i], link_frame, physicsClientId=cl)
                    torque(bid, servo_idx[i], (0.0, 0.0, reaction[i]), link_frame, physicsClientId=cl)
            if faults is not None:
                faults.before_physics(sub_dt)
            p.stepSimulation(physicsClientId=cl)
        self.time += self.dt
        self.holding = self.grasp.update(self._grippers_closed, self.dt)
        for hook in self.tick_hooks:
            hook()
        self._sense()
        if self.follow is not None:
            self.follow.update(np.array(self._truth[0]))

    def telemetry(self) -> dict[str, float | str]:
        (x, y, z), (roll, pitch, yaw), _, _ = self._truth
        sp = self.setpoint
        if sp.mode != FlightMode.OFF:
            xd, yd, zd = floats3(sp.position)
            rd, pd, yawd = floats3(sp.rpy)
        else:  # no pose is desired while the rotors are off: nan, not 0
            xd = yd = zd = rd = pd = yawd = math.nan
        t1, t2, t3 = self.rotors.thrust_now
        a1, a2, a3 = self._alphas
        fl, fr = self._state.foot_forces
        tl, tr = self._true_contact
        row: dict[str, float | str] = {
            "mode": self.mode.value, "x": x, "y": y, "z": z, "roll": roll, "pitch": pitch, "yaw": yaw,
            "x_des": xd, "y_des": yd, "z_des": zd, "roll_des": rd, "pitch_des": pd, "yaw_des": yawd,
            "thrust_1": t1, "thrust_2": t2, "thrust_3": t3, "alpha_1": a1, "alpha_2": a2, "alpha_3": a3,
            "contact_left": fl, "contact_right": fr, "contact_target": float(sp.contact_force_target or 0.0),
            "clutch": float(self._state.clutch_angle), "true_contact_left": float(tl),
            "true_contact_right": float(tr), "flight_mode": sp.mode.value, "holding": self.holding or "",
        }
        for obj in self.world_objects.values():  # objects' true poses, for evaluation (as true_contact_*)
            if hasattr(obj, "telemetry"):
                row.update(obj.telemetry())
        row.update(self.faults.telemetry())  # faults
        return row

    def close(self) -> None:
        if p.isConnected(self.client):
            with disconnecting(self.client):  # the EGL plugin prints a line when its client goes away
                p.disconnect(self.client)

    def report_sections(self) -> dict[str, Any]:
        """The run report's ``camera`` section, with a camera: which renderer drew it (the runner merges
        a backend's ``report_sections()``, mission/runner.py)."""
        if self.camera is None:
            return {}
        info = renderer_of(self.client)
        return {"camera": {"renderer": info.name, "renderer_detail": info.detail}}
