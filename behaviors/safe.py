"""``safe_stop``: the default fallback (``on_failure: safe``) — get the robot back on its feet, rotors off.

First the ordinary way, exactly as a mission's own ``transform: {to: leg}`` step would do it:
airborne, land on the feet; on wheels, stop and stand on the feet. Airborne over ground the robot has
not stood on this run (none of its ground track within :data:`KNOWN_GROUND`: below may be a barrier, a
table, a stand), it first flies back along its own flight path, which is known to be clear, to above
where it left the ground (**return**; behaviors/trail.py), and lands there. On the feet with the rotors still
on (a takeoff or a posture change that failed on the ground), hand the weight to the feet and stop
the rotors. On the feet with the rotors off: nothing to do.

If that fails with the rotors still on, the fallback escalates rather than give up with thrust
commanded (a mission never ends with thrust commanded unless it ends airborne on purpose):

1. **wait_contact** — on the wheels with the heel sensors reading nothing or flickering: hold, and
   wait up to :data:`CONTACT_WAIT` s for :data:`CONTACT_STEADY` s of steady contact; if it comes,
   stand on the feet the ordinary way once more.
2. **stand_up** — fly clear of whatever holds the robot (pose control at the sensed position, just
   above standing height, no ground clamp) and take the leg posture in the air.
3. **land → touchdown → settle** — land on the feet as ``transform: {to: leg}`` does from the air.
4. **stand_down** — if even that fails: the allowed upward acceleration ramps from what thrust gives
   now to 0, the rotors stop, and the stance must hold for STAND_HOLD s on end (the step ends
   ``failed`` if the robot does not stand, but it ends unpowered).

With the rotors already off after a failure (the robot is down, unpowered), nothing is spun up again.
"""

from __future__ import annotations

import math

import numpy as np

from aerohumanoid.behaviors.base import ENDS, Args, Behavior, Context, Outcome
from aerohumanoid.behaviors.contact import LIFTOFF_FORCE, standing_problem
from aerohumanoid.behaviors.posture import mode_clutch, servo_targets, standing_height, take_posture
from aerohumanoid.behaviors.setpoints import pose_setpoint, wheel_setpoint
from aerohumanoid.behaviors.transform import Transform
from aerohumanoid.behaviors.transform_common import STAND_CHECK, STAND_HOLD, UNLOAD_TIME, HeldJudge, TransformArgs
from aerohumanoid.behaviors.transform_land import APPROACH, Land
from aerohumanoid.control.params import GRAVITY
from aerohumanoid.control.types import FlightMode, FlightSetpoint, Mode

CONTACT_WAIT = 2.0
"""s, longest the fallback waits on the wheels for the heel sensors to read steadily."""
CONTACT_STEADY = 0.5
"""s of uninterrupted wheel contact (both heels' total above the liftoff force) that counts as steady."""
STAND_UP_TIME = 3.0
"""s, longest the leg posture may take in the air before the landing starts anyway."""
POSTURE_TOLERANCE = 0.05
"""rad, every leg joint this close to the leg posture: stood up."""
KNOWN_GROUND = 0.15
"""m, the robot lands where it is only if its ground track passed this close (horizontally)."""
RETURN_SPEED = 0.3
"""m/s along the way back."""
RETURN_REACHED = 0.05
"""m, the sensed position this close to the way back's end: back."""
RETURN_SLACK = 10.0
"""s the way back may take beyond its length at RETURN_SPEED before it fails."""


class SafeStopArgs(Args):
    """No arguments."""


class WaitContact(Behavior[SafeStopArgs]):
    """Hold on the wheels at the sensed position until the contact is steady (``succeeded``) or
    :data:`CONTACT_WAIT` s have passed (``failed``)."""

    name = "safe_stop"
    Args = SafeStopArgs
    phases = ("wait_contact",)
    outcomes = ENDS

    def on_enter(self, ctx: Context) -> Outcome | None:
        s = ctx.state
        self._hold, self._yaw = np.array(s.position, float), float(s.rpy[2])
        self._steady = 0.0
        return None

    def tick(self, ctx: Context) -> Outcome | None:
        ctx.robot.set_flight(wheel_setpoint(ctx, self._hold, self._yaw))
        self._steady = self._steady + ctx.dt if sum(ctx.state.foot_forces) >= LIFTOFF_FORCE else 0.0
        if self._steady >= CONTACT_STEADY:
            return Outcome.SUCCEEDED
        if self.elapsed >= CONTACT_WAIT:
            return self.fail(f"no steady wheel contact within {CONTACT_WAIT:.0f} s")
        return None


class StandUp(Behavior[SafeStopArgs]):
    """Fly clear just above standing height at the sensed x-y and take the leg posture there
    (``succeeded`` once the legs are in it, or after :data:`STAND_UP_TIME` s anyway)."""

    name = "safe_stop"
    Args = SafeStopArgs
    phases = ("stand_up",)
    outcomes = frozenset({Outcome.SUCCEEDED})

    def setup(self, ctx: Context) -> None:
        mode_clutch(ctx, "leg")

    def on_enter(self, ctx: Context) -> Outcome | None:
        s = ctx.state
        z = max(float(s.position[2]), standing_height(ctx)) + APPROACH
        self._hold, self._yaw = np.array([s.position[0], s.position[1], z]), float(s.rpy[2])
        # no ground clamp from here: what the integrators gathered against the floor goes too
        ctx.robot.set_flight(pose_setpoint(self._hold, self._yaw, reset=True))
        ctx.robot.set_mode(Mode.AIR)
        self._posture = servo_targets(ctx, take_posture(ctx, "leg").posture)
        return None

    def tick(self, ctx: Context) -> Outcome | None:
        ctx.robot.set_flight(pose_setpoint(self._hold, self._yaw))
        joints = ctx.state.joints
        off = max((abs(joints[k] - v) for k, v in self._posture.items() if k in joints), default=0.0)
        if off < POSTURE_TOLERANCE or self.elapsed >= STAND_UP_TIME:
            return Outcome.SUCCEEDED
        return None


class Return(Behavior[SafeStopArgs]):
    """Fly back along ``path`` ((x, y, z) m points, the robot's own flight reversed: :meth:`Trail.way_back`)
    at :data:`RETURN_SPEED`, heading held; ``succeeded`` at its end, ``failed`` if that takes
    :data:`RETURN_SLACK` s longer than it should."""

    name = "safe_stop"
    Args = SafeStopArgs
    phases = ("return",)
    outcomes = ENDS

    def __init__(self, args: SafeStopArgs) -> None:
        super().__init__(args)
        self.path: list[tuple[float, float, float]] = []
        """The way back, set before each start."""

    def on_enter(self, ctx: Context) -> Outcome | None:
        s = ctx.state
        self._points = [np.array(s.position, float), *(np.array(q, float) for q in self.path)]
        self._length = float(np.linalg.norm(np.diff(np.array(self._points), axis=0), axis=1).sum())
        self._yaw = float(s.rpy[2])
        self._ref, self._next = self._points[0].copy(), 1
        ctx.robot.set_flight(pose_setpoint(self._ref, self._yaw))
        return None

    def tick(self, ctx: Context) -> Outcome | None:
        step, vel = RETURN_SPEED * ctx.dt, np.zeros(3)
        while self._next < len(self._points) and step > 0.0:
            gap = self._points[self._next] - self._ref
            d = float(np.linalg.norm(gap))
            if d <= step:
                self._ref, self._next, step = self._points[self._next].copy(), self._next + 1, step - d
                continue
            vel = gap / d * RETURN_SPEED
            self._ref, step = self._ref + gap / d * step, 0.0
        ctx.robot.set_flight(pose_setpoint(self._ref, self._yaw, vel))
        off = float(np.linalg.norm(np.asarray(ctx.state.position) - self._points[-1]))
        if self._next == len(self._points) and off < RETURN_REACHED:
            return Outcome.SUCCEEDED
        if self.elapsed > self._length / RETURN_SPEED + RETURN_SLACK:
            return self.fail(f"not back along its path after {self.elapsed:.0f} s ({off:.2f} m from its end)")
        return None

    def pause(self, ctx: Context) -> None:
        ctx.robot.set_flight(pose_setpoint(self._ref, self._yaw))


class StandDown(HeldJudge, Behavior[SafeStopArgs]):
    """Let the robot down where it is: the allowed upward acceleration ramps from what thrust gives
    now to 0 over :data:`~.transform_common.UNLOAD_TIME`, the rotors stop, then the stance must hold
    for :data:`~.transform_common.STAND_HOLD`."""

    name = "safe_stop"
    Args = SafeStopArgs
    phases = ("stand_down",)
    outcomes = ENDS

    def on_enter(self, ctx: Context) -> Outcome | None:
        s = ctx.state
        self._hold, self._yaw = np.array(s.position, float), float(s.rpy[2])
        self._accel0 = min(GRAVITY, float(np.sum(s.thrusts)) / ctx.robot.params.mass)
        self._good_since = None
        return None

    def tick(self, ctx: Context) -> Outcome | None:
        robot = ctx.robot
        t = self.elapsed
        if t <= UNLOAD_TIME:
            hi = self._accel0 * max(0.0, 1.0 - t / UNLOAD_TIME)
            robot.set_flight(pose_setpoint(self._hold, self._yaw, accel_hi=hi))
            return None
        if robot.setpoint.mode != FlightMode.OFF:
            robot.set_flight(FlightSetpoint(FlightMode.OFF))
            robot.set_mode(Mode.LEG)
        return self.judge(ctx, 0.0, standing_problem, "rotors stopped, but not standing on both feet",
                          start=UNLOAD_TIME + STAND_CHECK, hold=STAND_HOLD)


class SafeStop(Behavior[SafeStopArgs]):
    name = "safe_stop"
    Args = SafeStopArgs
    summary = ("Fallback: if airborne land on the feet, if on wheels stand on the feet, rotors off; "
               "escalates (wait for contact, stand up, land, let down) until the rotors are off.")
    phases = (*Transform.phases, "return", "wait_contact", "stand_up", "land", "touchdown", "stand_down")
    outcomes = ENDS

    @classmethod
    def leaves_mode(cls, args: SafeStopArgs, mode: Mode) -> Mode:
        return Mode.LEG

    def __init__(self, args: SafeStopArgs) -> None:
        super().__init__(args)
        self._transform: Behavior = Transform(TransformArgs(to="leg"))
        self._wait = WaitContact(args)
        self._stand_up = StandUp(args)
        self._land = Land(TransformArgs(to="leg"))
        self._stand_down = StandDown(args)
        self._return = Return(args)
        self._stage: Behavior | None = None

    def setup(self, ctx: Context) -> None:
        for stage in (self._transform, self._return, self._wait, self._stand_up, self._land, self._stand_down):
            stage.setup(ctx)

    def on_enter(self, ctx: Context) -> Outcome | None:
        self._stage = None
        self._retried = False
        self._history: list[str] = []
        mode = ctx.state.mode
        x, y = (float(v) for v in ctx.state.position[:2])
        way_back = ctx.trail.way_back() if mode == Mode.AIR else []
        if way_back and ctx.trail.ground and not ctx.trail.stood_near(x, y, KNOWN_GROUND):
            hx, hy, _ = way_back[-1]
            ctx.say(f"safe stop: in air mode over ground it has not stood on; flying back along its path to "
                    f"where it left the ground ({math.hypot(hx - x, hy - y):.2f} m away), then landing on the feet")
            self._return.path = way_back
            return self._begin(ctx, self._return)
        if mode in (Mode.AIR, Mode.WHEEL):
            what = "landing on the feet" if mode == Mode.AIR else "stopping and standing on the feet"
            ctx.say(f"safe stop: in {mode.value} mode, {what}")
            return self._begin(ctx, self._transform)
        if ctx.robot.setpoint.mode != FlightMode.OFF:
            ctx.say("safe stop: on the feet with the rotors on, handing the weight to the feet")
            return self._begin(ctx, self._stand_down)
        return Outcome.SUCCEEDED

    def tick(self, ctx: Context) -> Outcome | None:
        assert self._stage is not None
        outcome = self._stage.step(ctx)
        self._follow()
        return None if outcome is None else self._after(ctx, outcome)

    def on_exit(self, ctx: Context, outcome: Outcome) -> None:
        if self._stage is not None:
            self._stage.finish(ctx, outcome)

    def pause(self, ctx: Context) -> None:
        if self._stage is not None:
            self._stage.pause(ctx)

    def resume(self, ctx: Context) -> None:
        if self._stage is not None:
            self._stage.resume(ctx)

    # ------------------------------------------------------------------ the escalation
    def _begin(self, ctx: Context, stage: Behavior) -> Outcome | None:
        if self._stage is not None and self._stage is not stage:
            self._stage.finish(ctx, Outcome.ABORTED)
        self._stage = stage
        outcome = stage.start(ctx)
        self._follow()
        return None if outcome is None else self._after(ctx, outcome)

    def _after(self, ctx: Context, outcome: Outcome) -> Outcome | None:
        """The next stage once the current one ended with ``outcome`` (None: it runs), or the end."""
        stage = self._stage
        assert stage is not None
        if stage is self._stand_up:
            return self._begin(ctx, self._land)
        if stage is self._return:  # back above where it stood, or not: land on the feet the ordinary way
            if outcome is Outcome.SUCCEEDED:
                return self._begin(ctx, self._transform)
            return self._escalate(ctx, stage.message or outcome.value, self._transform)
        if outcome is Outcome.SUCCEEDED:
            if stage is self._wait:
                return self._escalate(ctx, "the wheels touch steadily again", self._transform)
            if self._history:
                self.message = "; ".join([*self._history, "standing on the feet, rotors off"])
            return Outcome.SUCCEEDED
        why = stage.message or outcome.value
        if ctx.robot.setpoint.mode == FlightMode.OFF:  # down and unpowered: spin nothing up again
            self.message = "; ".join([*self._history, why])
            return Outcome.FAILED
        if stage is self._transform and ctx.state.mode == Mode.WHEEL and not self._retried:
            return self._escalate(ctx, why, self._wait)
        if stage in (self._transform, self._wait):
            return self._escalate(ctx, why, self._stand_up)
        if stage is self._land:
            return self._escalate(ctx, why, self._stand_down)
        self.message = "; ".join([*self._history, why])
        return Outcome.FAILED

    def _escalate(self, ctx: Context, why: str, stage: Behavior) -> Outcome | None:
        what = {self._wait: "waiting for steady wheel contact",
                self._transform: "landing where it is" if self._stage is self._return else "standing on the feet again",
                self._stand_up: "standing up in the air to land on the feet",
                self._stand_down: "letting the robot down and stopping the rotors"}[stage]
        ctx.say(f"safe stop: {why}; {what}")
        self._history.append(f"{why} → {what}")
        if stage is self._transform:
            self._retried = True
        return self._begin(ctx, stage)

    def _follow(self) -> None:
        """Mirror the stage's phase (the landing's as land → touchdown → settle)."""
        stage = self._stage
        assert stage is not None
        self.message = stage.message
        phase = stage.phase
        if stage is self._land:
            phase = {"prepare": "land", "move": "touchdown"}.get(phase or "", phase)
        if phase is not None and phase in self.phases and phase != self.phase:
            self.set_phase(phase)
