"""What the parts of ``transform`` share: the arguments, the phase names, the contact-state judgement
and the hand-over of the weight to the feet.

Each mode change is one :class:`ModeChange` (behaviors/transform_takeoff.py, transform_land.py,
transform_wheel.py); :class:`~aerohumanoid.behaviors.transform.Transform` picks the one for the mode
the robot is in. Every part runs the phases ``prepare → move → settle`` (what each means is in its
docstring) and ends ``succeeded`` only when the new contact state is physically true.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, ClassVar, Literal

import numpy as np
from pydantic import Field

from aerohumanoid.behaviors.base import ENDS, Args, Behavior, Context, Outcome
from aerohumanoid.behaviors.posture import design_problem, mode_clutch
from aerohumanoid.behaviors.setpoints import pose_setpoint
from aerohumanoid.control.types import FlightMode, FlightSetpoint, Mode

SPIN_UP = 1.0
"""s, rotors hold the pose on the ground before the climb (or the posture change) starts."""
UNLOAD_TIME = 1.5
"""s, the vertical acceleration limit ramps to 0 over this while the weight moves onto the feet."""
STAND_CHECK = 1.0
"""s, with the rotors stopped, before the stance is judged."""
WHEEL_CHECK = 1.0
"""s, on the wheels before the contact state is judged."""
CHECK_WINDOW = 2.0
"""s, how long after the check starts the new contact state may take to become true."""
STAND_HOLD = 1.0
"""s the stance must hold, tick after tick, before a change onto the feet is done: a robot still
rocking from heel to toe passes a single tick's check (tests/test_safe_fallback.py). As long as a
scenario's ``standing`` check looks back (docs/testing.md)."""


class TransformArgs(Args):
    to: Literal["air", "leg", "wheel"] = Field(description="mode to change to")
    height: float = Field(1.0, gt=0.2, le=5.0, description="takeoff height of the CoG frame (for 'air')",
                          json_schema_extra={"unit": "m"})


class HeldJudge:
    """The judgement of a new contact state that ``transform``'s parts, ``walk``'s settle and
    ``safe_stop``'s stand-down share (:meth:`judge`): a state that must hold tick after tick, not be
    true on one tick. Mixed into a :class:`~aerohumanoid.behaviors.base.Behavior` (its phase clock and
    ``fail``), whose ``on_enter`` sets ``_good_since`` to None."""

    _good_since: float | None = None
    """The phase clock since which :meth:`judge`'s contact state has held (None: it does not now)."""
    if TYPE_CHECKING:  # the Behavior's (not defined here, which would hide them)
        phase_elapsed: float

        def fail(self, message: str) -> Outcome: ...

    def judge(self, ctx: Context, wait: float, problem: Callable[[Context], str | None], what: str,
              start: float = 0.0, hold: float = 0.0) -> Outcome | None:
        """Succeed once ``problem(ctx)`` has been None for ``hold`` s on end (0: one tick) after ``start +
        wait`` s of the phase; fail with its last reason if that has not happened :data:`CHECK_WINDOW` s
        later."""
        t = self.phase_elapsed
        if t < start + wait:
            self._good_since = None
            return None
        why = problem(ctx)
        if why is None:
            if self._good_since is None:
                self._good_since = t
            if t - self._good_since >= hold - 1e-9:
                return Outcome.SUCCEEDED
        else:
            self._good_since = None
        if t > start + wait + CHECK_WINDOW:
            return self.fail(f"{what}: {why}" if why else f"{what}: it did not hold for {hold:g} s")
        return None


class ModeChange(HeldJudge, Behavior[TransformArgs]):
    """One mode change of ``transform`` (from one of ``sources`` to ``args.to``). Not registered:
    :class:`~aerohumanoid.behaviors.transform.Transform` runs it."""

    name = "transform"
    Args = TransformArgs
    phases = ("prepare", "move", "settle")
    outcomes = ENDS
    sources: ClassVar[frozenset[Mode]] = frozenset()
    """Modes this part starts from."""
    targets: ClassVar[frozenset[Mode]] = frozenset()
    """Modes it goes to (``args.to``)."""

    _yaw: float
    """rad, the heading held throughout."""

    def setup(self, ctx: Context) -> None:
        for mode in (*self.sources, Mode(self.args.to)):  # the design each mode needs (wheel: ~1 s)
            mode_clutch(ctx, mode.value)

    def on_enter(self, ctx: Context) -> Outcome | None:
        self._good_since = None
        why = design_problem(ctx, (ctx.state.mode.value, self.args.to))
        return self.fail(why) if why else None

    def pose(self, pos: np.ndarray, vel: np.ndarray | None = None, reset: bool = False,
             accel_hi: float | None = None) -> FlightSetpoint:
        """:func:`~aerohumanoid.behaviors.setpoints.pose_setpoint` at the held heading."""
        return pose_setpoint(pos, self._yaw, vel, reset=reset, accel_hi=accel_hi)

    def hand_over(self, ctx: Context, hold: np.ndarray, accel0: float) -> bool:
        """Hand the weight to the feet at ``hold`` (3,) m: the allowed upward acceleration ramps from
        ``accel0`` m/s² to 0 over :data:`UNLOAD_TIME` s of the phase, then the rotors stop (mode leg).
        True until :data:`STAND_CHECK` s after that, when the stance may be judged."""
        t = self.phase_elapsed
        robot = ctx.robot
        if t <= UNLOAD_TIME:
            robot.set_flight(self.pose(hold, accel_hi=accel0 * max(0.0, 1.0 - t / UNLOAD_TIME)))
            return True
        if robot.setpoint.mode != FlightMode.OFF:
            robot.set_flight(FlightSetpoint(FlightMode.OFF))
            robot.set_mode(Mode.LEG)
        return t < UNLOAD_TIME + STAND_CHECK
