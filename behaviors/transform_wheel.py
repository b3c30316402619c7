"""``transform`` between ``leg`` and ``wheel`` on the ground, with thrust support (paper IV-B).

leg → wheel:

* **prepare** — flight control holds the pose with the wheel clamp β_stable g < r̈_z < g and the
  contact force feedback (eq. 17–19), which unloads the feet to the target contact force.
* **move** — the posture follows an IK path (control/gait.py): the toes rise about the heel-wheel
  axles while the clutch turns to the wheel angle, then the axles roll forward under the CoG.
* **settle** — the wheel contact state must hold (behaviors/contact.py).

wheel → leg runs the same path backward:

* **prepare** — come to rest on the wheels (:data:`WHEEL_REST` s); the heel sensors must read.
* **move** — the path backward; the soles must be down at its end.
* **settle** — the weight moves onto the feet (the allowed vertical acceleration ramps to 0), the
  rotors stop, and leg mode's contact state must hold for :data:`STAND_HOLD` s, tick after tick.
"""

from __future__ import annotations

import numpy as np

from aerohumanoid.behaviors.base import Context, Outcome
from aerohumanoid.behaviors.contact import (
    CONTACT_BAND,
    LIFTOFF_FORCE,
    SOLE_CLEARANCE,
    leg_contact_problem,
    wheel_contact_problem,
)
from aerohumanoid.behaviors.posture import mode_clutch, servo_targets
from aerohumanoid.behaviors.setpoints import balanced_wheel_setpoint, current_reference, wheel_setpoint
from aerohumanoid.behaviors.transform_common import (
    CHECK_WINDOW,
    SPIN_UP,
    STAND_CHECK,
    STAND_HOLD,
    UNLOAD_TIME,
    WHEEL_CHECK,
    ModeChange,
)
from aerohumanoid.control import gait, ground
from aerohumanoid.control.types import Mode

WHEEL_REST = 0.5
"""s on the wheels, holding, before the way back to the feet starts."""
SOLES_DOWN_WAIT = 0.3
"""s after the path back has ended, by which the soles must be down."""
SOLES_DOWN = 0.5
"""of :data:`~.contact.SOLE_CLEARANCE`: soles nearer the floor than this count as down."""


class _GroundChange(ModeChange):
    """Shared by both directions: the IK path and the balanced wheel hold. Paused (the default
    pause), the wheel hold stays without velocity (a brake) and the path is not followed, so the
    joints keep their last targets: the posture holds."""

    _path: gait.JointTrajectory
    _hold: np.ndarray
    _balance: ground.RollBalance

    _planned: gait.JointTrajectory | None = None

    def setup(self, ctx: Context) -> None:
        """The design (as every part), and the IK path it gives, before anything moves."""
        super().setup(ctx)
        try:
            self._planned = self._plan_path(ctx)
        except Exception:  # no path: entering the step finds out again and fails it, as it always did
            self._planned = None

    def _plan_path(self, ctx: Context) -> gait.JointTrajectory:
        return gait.leg_to_wheel(ctx.robot.model, mode_clutch(ctx, "leg").chosen, mode_clutch(ctx, "wheel").chosen)

    def _path_between(self, ctx: Context) -> gait.JointTrajectory:
        """leg → wheel posture path of the clutch design's angles (planned in ``setup``)."""
        return self._planned if self._planned is not None else self._plan_path(ctx)

    def _follow_path(self, ctx: Context, t: float) -> None:
        q = self._path.at(t)
        ctx.robot.set_clutch(q["torso"])
        ctx.robot.set_joint_targets(servo_targets(ctx, q))

    def _hold_on_wheels(self, ctx: Context) -> None:
        ctx.robot.set_flight(balanced_wheel_setpoint(ctx, self._balance, self._hold, self._yaw))


class LegToWheel(_GroundChange):
    """leg → wheel (see the module docstring)."""

    sources = frozenset({Mode.LEG})
    targets = frozenset({Mode.WHEEL})

    def on_enter(self, ctx: Context) -> Outcome | None:
        failed = super().on_enter(ctx)
        if failed:
            return failed
        s = ctx.state
        self._hold, self._yaw = np.array(s.position, float), float(s.rpy[2])
        self._path = self._path_between(ctx)
        self._balance = ground.RollBalance()
        ctx.robot.set_flight(wheel_setpoint(ctx, self._hold, self._yaw, reset=True))
        return None

    def tick(self, ctx: Context) -> Outcome | None:
        s = ctx.state
        target = ground.contact_target(ctx.robot.params)
        self._hold_on_wheels(ctx)
        t = self.phase_elapsed
        if self.phase == "prepare":  # thrust support on, feet still flat: wait until they are unloaded
            if t >= SPIN_UP and abs(sum(s.foot_forces) - target) < CONTACT_BAND * target:
                self.set_phase("move")
            elif t > SPIN_UP + CHECK_WINDOW:
                return self.fail(f"thrust support did not unload the feet to {target:.1f} N "
                                 f"(heel forces {sum(s.foot_forces):.1f} N)")
            return None
        if self.phase == "move":
            self._follow_path(ctx, t)
            if t >= self._path.duration:
                ctx.robot.set_mode(Mode.WHEEL)
                self.set_phase("settle")
            return None
        return self.judge(ctx, WHEEL_CHECK, wheel_contact_problem, "not on the wheels after the posture change")


class WheelToLeg(_GroundChange):
    """wheel → leg (see the module docstring)."""

    sources = frozenset({Mode.WHEEL})
    targets = frozenset({Mode.LEG})

    def on_enter(self, ctx: Context) -> Outcome | None:
        failed = super().on_enter(ctx)
        if failed:
            return failed
        self._hold, self._yaw = current_reference(ctx)
        self._path = self._path_between(ctx).reversed()
        self._balance = ground.RollBalance(float(ctx.robot.setpoint.rpy[0]))
        ctx.robot.set_flight(wheel_setpoint(ctx, self._hold, self._yaw, roll=self._balance.roll))
        return None

    def tick(self, ctx: Context) -> Outcome | None:
        s = ctx.state
        robot = ctx.robot
        t = self.phase_elapsed
        if self.phase in ("prepare", "move"):
            self._hold_on_wheels(ctx)
        if self.phase == "prepare":  # come to rest on the wheels
            if t >= WHEEL_REST:
                if sum(s.foot_forces) < LIFTOFF_FORCE:
                    return self.fail("not on the ground: the heel sensors read nothing")
                self.set_phase("move")
            return None
        if self.phase == "move":
            self._follow_path(ctx, t)
            if t >= self._path.duration + SOLES_DOWN_WAIT:
                if ground.sole_clearance(robot.model, s.joints, s.rpy) > SOLES_DOWN * SOLE_CLEARANCE:
                    return self.fail("the soles did not come down after the posture change")
                robot.set_mode(Mode.LEG)  # the soles are down: on the feet, still with thrust support
                self.set_phase("settle")
                self._unload_from = robot.params.weight - ground.contact_target(robot.params)
            return None
        # settle: the feet are flat; hand the weight to them, then stop the rotors and judge the stance
        if self.hand_over(ctx, self._hold, self._unload_from / robot.params.mass):
            return None
        return self.judge(ctx, 0.0, leg_contact_problem, "not standing on the feet", start=UNLOAD_TIME + STAND_CHECK,
                          hold=STAND_HOLD)
