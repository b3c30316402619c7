"""``transform``: change locomotion mode between leg, wheel and air (paper II-B, III-B/C, IV-B).

leg → air: the legs take the air posture and the clutch its angle, the rotors spin up holding the
current pose, then the height reference rises to ``height``; the mode becomes air once both heel
sensors read (almost) nothing. air → leg: descend over the landing spot, slow down near the ground,
and at touchdown (heel sensors) ramp the allowed vertical acceleration down to zero so the weight
moves onto the feet; stop the rotors and check that the robot stands upright on both feet.

leg → wheel (paper IV-B): thrust support first — flight control holds the pose with the wheel clamp
β_stable g < r̈_z < g and the contact force feedback (eq. 17–19), which unloads the feet to the
target contact force — then the posture changes along an IK path (control/gait.py): the toes rise
about the heel-wheel axles while the clutch turns to the wheel angle, then the axles roll forward
under the CoG. wheel → leg runs the same path backward, then hands the weight to the feet and stops
the rotors. air → wheel: take the wheel posture in the air, descend onto the wheels and switch the
contact feedback on at touchdown. wheel → air: drop the contact feedback, climb, and once clear of
the floor take the air posture.

Every transform ends ``succeeded`` only when the new contact state is physically true, judged from
the heel force sensors and the pose (measured joints and attitude through the model): in wheel mode
the wheels carry the target force and the soles are clear of the floor, in leg mode both feet carry
weight with the soles flat, in the air both sensors read nothing; and the clutch is at the mode's
angle. Otherwise it ends ``failed`` with the reason.

Each mode's clutch angle and posture come from the clutch-angle design (paper II-E, eq. 13):
:func:`aerohumanoid.control.clutch.cached_clutch_choice` of the robot's model, computed once per model
and process (what ``mission design`` reports). The wheel posture there is this behaviour's own
(control/gait.py IK, reachable by the leg → wheel path from the leg angle).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Literal

import numpy as np
from pydantic import Field

from aerohumanoid.behaviors.base import Args, Behavior, Context, Outcome
from aerohumanoid.behaviors.fly import current_reference
from aerohumanoid.control import gait, ground
from aerohumanoid.control.clutch import WHEEL_SOLE_CLEARANCE, ClutchChoice, cached_clutch_choice
from aerohumanoid.control.params import GRAVITY
from aerohumanoid.control.trajectory import Line
from aerohumanoid.control.types import FlightMode, FlightSetpoint, Mode

SPIN_UP = 1.0
"""s, rotors hold the pose on the ground before the climb (or the posture change) starts."""
CLIMB_SPEED = 0.3
"""m/s."""
DESCENT_SPEED = 0.3
"""m/s, down to APPROACH above the standing height."""
TOUCHDOWN_SPEED = 0.08
"""m/s, the last part of the descent."""
APPROACH = 0.06
"""m, height above standing where the descent slows down."""
LIFTOFF_FORCE = 1.0
"""N, both heel sensors below this: the feet are off the ground."""
TOUCHDOWN_FRACTION = 0.2
"""of the weight on the heel sensors: touchdown (feet)."""
WHEEL_TOUCHDOWN = 0.5
"""of the wheel contact target on the heel sensors: touchdown (wheels)."""
UNLOAD_TIME = 1.5
"""s, the vertical acceleration limit ramps from g to 0 over this."""
STAND_CHECK = 1.0
"""s, with the rotors stopped, before the stance is judged."""
WHEEL_CHECK = 1.0
"""s, on the wheels before the contact state is judged."""
CHECK_WINDOW = 2.0
"""s, how long after the check starts the new contact state may take to become true."""
MAX_TILT = 0.2
"""rad, roll or pitch beyond which the robot is not standing upright."""
POSTURE_SPEED = 1.0
"""rad/s, joint speed when changing posture in the air."""
CLUTCH_TOLERANCE = 0.05
"""rad, measured clutch angle vs the mode's angle."""
SOLE_CLEARANCE = WHEEL_SOLE_CLEARANCE
"""m, soles at least this far above the wheels' contact: only the wheels touch (wheel mode); the
clutch design requires the same of the wheel posture."""
FLAT_SOLE = 0.1
"""rad, soles within this of level: feet flat (leg mode)."""
CONTACT_BAND = 0.5
"""relative: the wheels' contact force within ±50 % of its target counts as held."""
POSTURE_CLEARANCE_HEIGHT = 0.1
"""m above the wheel stance at which a climbing robot takes the air posture (feet clear of the floor)."""


class TransformArgs(Args):
    to: Literal["air", "leg", "wheel"] = Field(description="mode to change to")
    height: float = Field(1.0, gt=0.2, le=5.0, description="takeoff height of the CoG frame (for 'air')",
                          json_schema_extra={"unit": "m"})


def mode_clutch(ctx: Context, mode: str) -> ClutchChoice:
    """The clutch design of locomotion mode ``mode`` ('leg', 'wheel', 'air') for the robot's model:
    ``.chosen`` rad the clutch angle, ``.posture`` rad the joint targets (cached per model)."""
    return cached_clutch_choice(ctx.robot.model, mode)  # type: ignore[arg-type]


def clutch_angle(ctx: Context, mode: str) -> float:
    """rad, the clutch angle of locomotion mode ``mode`` (see :func:`mode_clutch`)."""
    return mode_clutch(ctx, mode).chosen


def standing_height(ctx: Context) -> float:
    """m, height of the CoG frame above the floor when standing level on the feet (leg posture)."""
    model = ctx.robot.model
    return float(-model.sole_corners(mode_clutch(ctx, "leg").posture)[:, 2].min())


def wheel_setpoint(ctx: Context, pos: np.ndarray, yaw: float, vel: np.ndarray | None = None,
                   reset: bool = False, roll: float = 0.0) -> FlightSetpoint:
    """Wheel-mode flight setpoint: pose control with the eq. 19 clamp and the eq. 18 contact feedback;
    ``roll`` rad from a :class:`~aerohumanoid.control.ground.RollBalance`."""
    params = ctx.robot.params
    return FlightSetpoint(FlightMode.POSE, np.array(pos, float), np.zeros(3) if vel is None else np.array(vel, float),
                          np.array([roll, 0.0, yaw]), accel_z_limits=ground.wheel_accel_limits(params),
                          contact_force_target=ground.contact_target(params), reset_integrators=reset)


def balanced_wheel_setpoint(ctx: Context, balance: ground.RollBalance, pos: np.ndarray, yaw: float,
                            vel: np.ndarray | None = None) -> FlightSetpoint:
    """:func:`wheel_setpoint` with the roll target balancing the two heels' forces (one tick of it)."""
    left, right = ctx.state.foot_forces
    return wheel_setpoint(ctx, pos, yaw, vel, roll=balance.update(left, right, ctx.dt))


def wheel_contact_problem(ctx: Context) -> str | None:
    """Why the robot is not on its wheels now (sensors and pose), or None if it is."""
    s = ctx.state
    robot = ctx.robot
    target = ground.contact_target(robot.params)
    total = sum(s.foot_forces)
    if abs(total - target) > CONTACT_BAND * target:
        return f"the wheels carry {total:.1f} N, not the target {target:.1f} N"
    if min(s.foot_forces) < 0.1 * target:
        return f"one heel carries nothing (heel forces {s.foot_forces[0]:.1f} N, {s.foot_forces[1]:.1f} N)"
    clear = ground.sole_clearance(robot.model, s.joints, s.rpy)
    if clear < SOLE_CLEARANCE:
        return f"the soles are down ({clear * 1000:.1f} mm above the wheels' contact)"
    tilt = max(abs(s.rpy[0]), abs(s.rpy[1]))
    if tilt > MAX_TILT:
        return f"tilted {math.degrees(tilt):.0f}°"
    return _clutch_problem(ctx, "wheel")


def _clutch_problem(ctx: Context, mode: str) -> str | None:
    """Why the measured clutch angle is not ``mode``'s design angle, or None."""
    measured, clutch = ctx.state.clutch_angle, clutch_angle(ctx, mode)
    if abs(measured - clutch) > CLUTCH_TOLERANCE:
        return f"clutch at {math.degrees(measured):.0f}°, not {math.degrees(clutch):.0f}°"
    return None


def _leg_contact_problem(ctx: Context) -> str | None:
    s = ctx.state
    robot = ctx.robot
    weight = robot.params.weight
    left, right = s.foot_forces
    tilt = max(abs(s.rpy[0]), abs(s.rpy[1]))
    if min(left, right) < 0.15 * weight or tilt > MAX_TILT:
        return (f"not standing on both feet (heel forces {left:.1f} N, {right:.1f} N; "
                f"tilt {math.degrees(tilt):.0f}°)")
    sole = ground.sole_tilt(robot.model, s.joints, s.rpy)
    if sole > FLAT_SOLE:
        return f"the soles are not flat (tilted {math.degrees(sole):.0f}°)"
    return _clutch_problem(ctx, "leg")


class Transform(Behavior):
    name = "transform"
    Args = TransformArgs
    summary = ("Change locomotion mode: leg → air takes off to a height, air → leg lands on the feet, "
               "leg ↔ wheel changes posture on the ground with thrust support, air → wheel lands on the "
               "wheels, wheel → air takes off from them.")
    phases = ("prepare", "move", "settle")

    @classmethod
    def leaves_mode(cls, args: Args, mode: Mode) -> Mode:
        assert isinstance(args, TransformArgs)
        return Mode(args.to)

    def on_enter(self, ctx: Context) -> None:
        self._from = ctx.state.mode
        self._to = Mode(self.args.to)
        self._t = 0.0
        self._phase_t = 0.0
        self._check_t: float | None = None
        self.set_phase(ctx, "prepare")
        robot = ctx.robot
        model = robot.model
        s = ctx.state
        key = (self._from, self._to)
        self._design_problem: str | None = None
        if self._from == self._to:
            return
        # each mode's design is computed when first needed (wheel costs ~1 s, once per process)
        bad = [m.value for m in (self._from, self._to) if not mode_clutch(ctx, m.value).feasible]
        if bad:
            self._design_problem = (f"the clutch design has no valid angle for {' and '.join(bad)} mode "
                                    "(paper eq. 13; see `mission design`)")
            return
        if key in ((Mode.LEG, Mode.AIR), (Mode.WHEEL, Mode.AIR)):
            start, self._yaw = current_reference(ctx)
            if self._from == Mode.LEG:
                air = mode_clutch(ctx, "air")
                robot.set_clutch(air.chosen)
                robot.set_joint_targets(_servo_targets(ctx, air.posture), speed=POSTURE_SPEED)
                start = np.array(s.position, float)
                self._yaw = float(s.rpy[2])
            self._hold = start
            self._air_posture = self._from == Mode.LEG
            robot.set_flight(self._setpoint(self._hold, reset=self._from == Mode.LEG))
        elif key in ((Mode.AIR, Mode.LEG), (Mode.AIR, Mode.WHEEL)):
            to_wheel = self._to == Mode.WHEEL
            if to_wheel:
                wheel = mode_clutch(ctx, "wheel")
                self._q_wheel = wheel.posture
                robot.set_clutch(wheel.chosen)
                robot.set_joint_targets(_servo_targets(ctx, self._q_wheel), speed=POSTURE_SPEED)
                self._stand_z = gait.ground_height(model, self._q_wheel, "wheel")
            else:
                leg = mode_clutch(ctx, "leg")
                robot.set_clutch(leg.chosen)
                robot.set_joint_targets(_servo_targets(ctx, leg.posture), speed=POSTURE_SPEED)
                self._stand_z = standing_height(ctx)
            start, self._yaw = current_reference(ctx)
            above = np.array([start[0], start[1], self._stand_z + APPROACH])
            self._line = Line(start, above, DESCENT_SPEED)
            self._final = Line(above, above - np.array([0.0, 0.0, APPROACH + 0.05]), TOUCHDOWN_SPEED, accel=0.3)
        elif key == (Mode.LEG, Mode.WHEEL):
            self._hold = np.array(s.position, float)
            self._yaw = float(s.rpy[2])
            self._path = gait.leg_to_wheel(model, mode_clutch(ctx, "leg").chosen, mode_clutch(ctx, "wheel").chosen)
            self._balance = ground.RollBalance()
            robot.set_flight(wheel_setpoint(ctx, self._hold, self._yaw, reset=True))
        elif key == (Mode.WHEEL, Mode.LEG):
            self._hold, self._yaw = current_reference(ctx)
            self._path = gait.leg_to_wheel(model, mode_clutch(ctx, "leg").chosen,
                                           mode_clutch(ctx, "wheel").chosen).reversed()
            self._balance = ground.RollBalance(float(robot.setpoint.rpy[0]))
            robot.set_flight(wheel_setpoint(ctx, self._hold, self._yaw, roll=self._balance.roll))

    def _setpoint(self, pos: np.ndarray, vel: np.ndarray | None = None, reset: bool = False,
                  accel_hi: float | None = None) -> FlightSetpoint:
        limits = None if accel_hi is None else (0.0, accel_hi)
        return FlightSetpoint(FlightMode.POSE, np.array(pos, float), np.zeros(3) if vel is None else vel,
                              np.array([0.0, 0.0, self._yaw]), accel_z_limits=limits, reset_integrators=reset)

    def _next_phase(self, ctx: Context, phase: str) -> None:
        self.set_phase(ctx, phase)
        self._phase_t = 0.0

    def tick(self, ctx: Context) -> Outcome | None:
        self._t += ctx.dt
        self._phase_t += ctx.dt
        if self._from == self._to:
            return Outcome.SUCCEEDED
        if self._design_problem:
            return self.fail(self._design_problem)
        key = (self._from, self._to)
        if key in ((Mode.LEG, Mode.AIR), (Mode.WHEEL, Mode.AIR)):
            return self._takeoff(ctx)
        if key in ((Mode.AIR, Mode.LEG), (Mode.AIR, Mode.WHEEL)):
            return self._land(ctx)
        if key == (Mode.LEG, Mode.WHEEL):
            return self._leg_to_wheel(ctx)
        return self._wheel_to_leg(ctx)

    # ------------------------------------------------------------------ leg/wheel → air
    def _takeoff(self, ctx: Context) -> Outcome | None:
        s = ctx.state
        robot = ctx.robot
        if self.phase == "prepare":
            robot.set_flight(self._setpoint(self._hold))
            if self._phase_t >= (SPIN_UP if self._from == Mode.LEG else 0.3):
                top = np.array([self._hold[0], self._hold[1], self.args.height])
                self._line = Line(self._hold, top, CLIMB_SPEED)
                self._next_phase(ctx, "move")
            return None
        pos, vel = self._line.at(self._phase_t if self.phase == "move" else math.inf)
        lifted = s.mode != Mode.AIR and max(s.foot_forces) < LIFTOFF_FORCE and s.position[2] > self._hold[2] + 0.02
        # at liftoff, drop what the integrators gathered while the floor held the robot
        robot.set_flight(self._setpoint(pos, vel, reset=lifted))
        if lifted:
            robot.set_mode(Mode.AIR)
        if (not self._air_posture and s.mode == Mode.AIR
                and s.position[2] > self._hold[2] + POSTURE_CLEARANCE_HEIGHT):
            # clear of the floor: the wheel posture gives way to the air posture
            air = mode_clutch(ctx, "air")
            robot.set_clutch(air.chosen)
            robot.set_joint_targets(_servo_targets(ctx, air.posture), speed=POSTURE_SPEED)
            self._air_posture = True
        if self.phase == "move" and self._phase_t >= self._line.profile.duration:
            self._next_phase(ctx, "settle")
        if self.phase == "settle":
            if s.mode != Mode.AIR:
                if self._phase_t > 3.0:
                    return self.fail("did not lift off: the heel sensors still read weight at the takeoff height")
                return None
            clutch_ok = abs(s.clutch_angle - clutch_angle(ctx, "air")) < CLUTCH_TOLERANCE
            if (self._air_posture and clutch_ok and abs(s.position[2] - self.args.height) < 0.03
                    and np.linalg.norm(s.velocity) < 0.1):
                return Outcome.SUCCEEDED
            if self._phase_t > 5.0:
                return self.fail(f"not settled at {self.args.height:.2f} m in the air posture "
                                 f"(z {s.position[2]:.2f} m, clutch {math.degrees(s.clutch_angle):.0f}°)")
        return None

    # ------------------------------------------------------------------ air → leg/wheel
    def _land(self, ctx: Context) -> Outcome | None:
        s = ctx.state
        robot = ctx.robot
        weight = robot.params.weight
        wheel = self._to == Mode.WHEEL
        if self.phase == "prepare":  # fly down to just above the standing height
            pos, vel = self._line.at(self._phase_t)
            robot.set_flight(self._setpoint(pos, vel))
            if self._phase_t >= self._line.profile.duration:
                self._next_phase(ctx, "move")
            return None
        if self.phase == "move":  # slow final descent until the heels feel the floor
            pos, vel = self._final.at(self._phase_t)
            robot.set_flight(self._setpoint(pos, vel))
            touch = (WHEEL_TOUCHDOWN * ground.contact_target(robot.params)) if wheel else TOUCHDOWN_FRACTION * weight
            if sum(s.foot_forces) > touch:
                self._touch = np.array([s.position[0], s.position[1], pos[2]])
                self._next_phase(ctx, "settle")
                if wheel:
                    # on the wheels: the contact feedback holds the target force from here on
                    self._balance = ground.RollBalance()
                    robot.set_flight(wheel_setpoint(ctx, self._touch, self._yaw))
                    robot.set_mode(Mode.WHEEL)
            elif self._phase_t > self._final.profile.duration + 3.0:
                return self.fail("no touchdown: the heel sensors felt no floor below the landing spot")
            return None
        if wheel:
            robot.set_flight(balanced_wheel_setpoint(ctx, self._balance, self._touch, self._yaw))
            return self._judge(ctx, WHEEL_CHECK, wheel_contact_problem, "not on the wheels after landing")
        # settle: hand the weight to the feet, then stop the rotors and check the stance
        if self._phase_t <= UNLOAD_TIME:
            hi = GRAVITY * max(0.0, 1.0 - self._phase_t / UNLOAD_TIME)
            robot.set_flight(self._setpoint(self._touch, accel_hi=hi))
            return None
        if robot.setpoint.mode != FlightMode.OFF:
            robot.set_flight(FlightSetpoint(FlightMode.OFF))
            robot.set_mode(Mode.LEG)
        if self._phase_t < UNLOAD_TIME + STAND_CHECK:
            return None
        left, right = s.foot_forces
        tilt = max(abs(s.rpy[0]), abs(s.rpy[1]))
        if min(left, right) < 0.15 * weight or tilt > MAX_TILT:
            return self.fail(f"not standing on both feet after landing (heel forces {left:.1f} N, "
                             f"{right:.1f} N; tilt {math.degrees(tilt):.0f}°)")
        return Outcome.SUCCEEDED

    # ------------------------------------------------------------------ leg ↔ wheel
    def _follow_path(self, ctx: Context, t: float) -> None:
        q = self._path.at(t)
        ctx.robot.set_clutch(q["torso"])
        ctx.robot.set_joint_targets(_servo_targets(ctx, q))

    def _leg_to_wheel(self, ctx: Context) -> Outcome | None:
        s = ctx.state
        robot = ctx.robot
        target = ground.contact_target(robot.params)
        robot.set_flight(balanced_wheel_setpoint(ctx, self._balance, self._hold, self._yaw))
        if self.phase == "prepare":  # thrust support on, feet still flat: wait until they are unloaded
            if self._phase_t >= SPIN_UP and abs(sum(s.foot_forces) - target) < CONTACT_BAND * target:
                self._next_phase(ctx, "move")
            elif self._phase_t > SPIN_UP + CHECK_WINDOW:
                return self.fail(f"thrust support did not unload the feet to {target:.1f} N "
                                 f"(heel forces {sum(s.foot_forces):.1f} N)")
            return None
        if self.phase == "move":
            self._follow_path(ctx, self._phase_t)
            if self._phase_t >= self._path.duration:
                robot.set_mode(Mode.WHEEL)
                self._next_phase(ctx, "settle")
            return None
        return self._judge(ctx, WHEEL_CHECK, wheel_contact_problem, "not on the wheels after the posture change")

    def _wheel_to_leg(self, ctx: Context) -> Outcome | None:
        s = ctx.state
        robot = ctx.robot
        if self.phase in ("prepare", "move"):
            robot.set_flight(balanced_wheel_setpoint(ctx, self._balance, self._hold, self._yaw))
        if self.phase == "prepare":  # come to rest on the wheels
            if self._phase_t >= 0.5:
                if sum(s.foot_forces) < LIFTOFF_FORCE:
                    return self.fail("not on the ground: the heel sensors read nothing")
                self._next_phase(ctx, "move")
            return None
        if self.phase == "move":
            self._follow_path(ctx, self._phase_t)
            if self._phase_t >= self._path.duration + 0.3:
                if ground.sole_clearance(robot.model, s.joints, s.rpy) > 0.5 * SOLE_CLEARANCE:
                    return self.fail("the soles did not come down after the posture change")
                robot.set_mode(Mode.LEG)  # the soles are down: on the feet, still with thrust support
                self._next_phase(ctx, "settle")
                self._unload_from = robot.params.weight - ground.contact_target(robot.params)
            return None
        # settle: the feet are flat; hand the weight to them, then stop the rotors and judge the stance
        if self._phase_t <= UNLOAD_TIME:
            hi = self._unload_from / robot.params.mass * max(0.0, 1.0 - self._phase_t / UNLOAD_TIME)
            robot.set_flight(self._setpoint(self._hold, accel_hi=hi))
            return None
        if robot.setpoint.mode != FlightMode.OFF:
            robot.set_flight(FlightSetpoint(FlightMode.OFF))
        if self._phase_t < UNLOAD_TIME + STAND_CHECK:
            return None
        return self._judge(ctx, 0.0, _leg_contact_problem, "not standing on the feet",
                           start=UNLOAD_TIME + STAND_CHECK)

    # ------------------------------------------------------------------ judging the contact state
    def _judge(self, ctx: Context, wait: float, problem: Callable[[Context], str | None], what: str,
               start: float = 0.0) -> Outcome | None:
        """Succeed once ``problem(ctx)`` is None after ``wait`` s of the settle phase; fail with its
        last reason if that has not happened ``CHECK_WINDOW`` s later."""
        if self._phase_t < start + wait:
            return None
        why = problem(ctx)
        if why is None:
            return Outcome.SUCCEEDED
        if self._phase_t > start + wait + CHECK_WINDOW:
            return self.fail(f"{what}: {why}")
        return None


def _servo_targets(ctx: Context, q: dict[str, float]) -> dict[str, float]:
    """The humanoid servo joints of posture ``q`` (without the clutch); while the hands hold an object
    the arms and grippers keep it where they hold it (a posture change must not drop or swing it)."""
    model = ctx.robot.model
    servos = {"neck", "leg"} if ctx.state.holding else {"neck", "arm", "leg", "gripper"}
    return {k: v for k, v in q.items() if model.links[model.index[k]].group in servos}
