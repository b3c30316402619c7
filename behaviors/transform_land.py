"""``transform`` from ``air`` to ``leg`` or ``wheel``: land on the feet or on the wheels (paper III-A/C).

* **prepare** — the legs take the target mode's posture and the clutch its angle; fly down to
  :data:`APPROACH` above the standing height at :data:`DESCENT_SPEED`.
* **move** — the slow final descent at :data:`TOUCHDOWN_SPEED` until the heel sensors feel the floor
  (on the feet :data:`TOUCHDOWN_FRACTION` of the weight, on the wheels :data:`WHEEL_TOUCHDOWN` of the
  contact target); on the wheels the contact feedback holds the target force from there on.
* **settle** — on the feet: the allowed vertical acceleration ramps from g to 0 so the weight moves
  onto the feet, the rotors stop, and the robot must stand upright on both feet for STAND_HOLD s on
  end (transform_common.py, HeldJudge); on the wheels: the
  wheel contact state must hold (behaviors/contact.py).
"""

from __future__ import annotations

import numpy as np

from aerohumanoid.behaviors.base import Context, Outcome
from aerohumanoid.behaviors.contact import standing_problem, wheel_contact_problem
from aerohumanoid.behaviors.posture import standing_height, take_posture
from aerohumanoid.behaviors.setpoints import balanced_wheel_setpoint, current_reference, wheel_setpoint
from aerohumanoid.behaviors.transform_common import STAND_CHECK, STAND_HOLD, UNLOAD_TIME, WHEEL_CHECK, ModeChange
from aerohumanoid.control import gait, ground
from aerohumanoid.control.params import GRAVITY
from aerohumanoid.control.trajectory import Line
from aerohumanoid.control.types import Mode

DESCENT_SPEED = 0.3
"""m/s, down to APPROACH above the standing height."""
TOUCHDOWN_SPEED = 0.08
"""m/s, the last part of the descent."""
TOUCHDOWN_ACCEL = 0.3
"""m/s², of the final descent's reference."""
APPROACH = 0.06
"""m, height above standing where the descent slows down."""
BELOW_FLOOR = 0.05
"""m, the final descent's reference ends this far below the standing height (it must meet the floor)."""
TOUCHDOWN_WAIT = 3.0
"""s after the final descent's reference has ended: no touchdown by then, no floor."""
TOUCHDOWN_FRACTION = 0.2
"""of the weight on the heel sensors: touchdown (feet)."""
WHEEL_TOUCHDOWN = 0.5
"""of the wheel contact target on the heel sensors: touchdown (wheels)."""


class Land(ModeChange):
    """air → leg and air → wheel (see the module docstring)."""

    sources = frozenset({Mode.AIR})
    targets = frozenset({Mode.LEG, Mode.WHEEL})

    def on_enter(self, ctx: Context) -> Outcome | None:
        failed = super().on_enter(ctx)
        if failed:
            return failed
        self._wheel = self.args.to == "wheel"
        if self._wheel:
            design = take_posture(ctx, "wheel")
            self._stand_z = gait.ground_height(ctx.robot.model, design.posture, "wheel")
        else:
            take_posture(ctx, "leg")
            self._stand_z = standing_height(ctx)
        start, self._yaw = current_reference(ctx)
        above = np.array([start[0], start[1], self._stand_z + APPROACH])
        self._line = Line(start, above, DESCENT_SPEED)
        self._final = Line(above, above - np.array([0.0, 0.0, APPROACH + BELOW_FLOOR]), TOUCHDOWN_SPEED,
                           accel=TOUCHDOWN_ACCEL)
        return None

    def tick(self, ctx: Context) -> Outcome | None:
        robot = ctx.robot
        if self.phase == "prepare":  # fly down to just above the standing height
            pos, vel = self._line.at(self.phase_elapsed)
            robot.set_flight(self.pose(pos, vel))
            if self.phase_elapsed >= self._line.profile.duration:
                self.set_phase("move")
            return None
        if self.phase == "move":
            return self._descend(ctx)
        if self._wheel:
            robot.set_flight(balanced_wheel_setpoint(ctx, self._balance, self._touch, self._yaw))
            return self.judge(ctx, WHEEL_CHECK, wheel_contact_problem, "not on the wheels after landing")
        # settle: hand the weight to the feet, then stop the rotors; the stance must then hold
        if self.hand_over(ctx, self._touch, GRAVITY):
            return None
        return self.judge(ctx, 0.0, standing_problem, "not standing on both feet after landing",
                          start=UNLOAD_TIME + STAND_CHECK, hold=STAND_HOLD)

    def _descend(self, ctx: Context) -> Outcome | None:
        """The slow final descent until the heels feel the floor."""
        s = ctx.state
        robot = ctx.robot
        pos, vel = self._final.at(self.phase_elapsed)
        robot.set_flight(self.pose(pos, vel))
        weight = robot.params.weight
        touch = WHEEL_TOUCHDOWN * ground.contact_target(robot.params) if self._wheel else TOUCHDOWN_FRACTION * weight
        if sum(s.foot_forces) > touch:
            self._touch = np.array([s.position[0], s.position[1], pos[2]])
            self.set_phase("settle")
            if self._wheel:
                # on the wheels: the contact feedback holds the target force from here on
                self._balance = ground.RollBalance()
                robot.set_flight(wheel_setpoint(ctx, self._touch, self._yaw))
                robot.set_mode(Mode.WHEEL)
        elif self.phase_elapsed > self._final.profile.duration + TOUCHDOWN_WAIT:
            return self.fail("no touchdown: the heel sensors felt no floor below the landing spot")
        return None

    def pause(self, ctx: Context) -> None:
        """Descending: hold the position setpoint where the reference is now. Touched down: hold what
        is commanded (the wheel feedback, or the weight's hand-over as far as it went)."""
        if self.phase == "settle":
            super().pause(ctx)
        else:
            ctx.robot.set_flight(self.pose(np.array(ctx.robot.setpoint.position, float)))
