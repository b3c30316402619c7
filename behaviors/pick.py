"""``pick``: pick an object with both arms and grippers (paper IV-C, object transportation).

The object's pose comes from the world (``ctx.world_objects``, motion capture, as the paper gave
it). Both hands' grip points — the open finger pads, a little outside the object's two side faces,
near its face towards the robot — are solved by the model's dual-arm IK (control/arm_ik.py), on a
thread of its own while the robot stands still (PLAN_TIME; behaviors/background.py). If either is out
of reach the step fails then, before anything moves. Otherwise: reach (a pre-grasp
behind the grip, then the grip), close the grippers until both hands touch the object (the robot's
``holding``), lift it by ``lift`` along the world z, and verify physically that it is held: both hands
still in contact and the object risen with the hands.

Frames: world (x forward from the start, z up); base = the CoG frame, posed by the sensed state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import Field

from aerohumanoid.behaviors.background import Background
from aerohumanoid.behaviors.base import ENDS, Args, Behavior, Context, Outcome
from aerohumanoid.behaviors.objects import WorldObject, base_pose, world_object
from aerohumanoid.behaviors.posture import hold_joints
from aerohumanoid.control.arm_ik import DualArmIK, DualArmSolution, GripTarget
from aerohumanoid.control.types import Mode

PLAN_TIME = 0.3
"""s of robot time the grip plan is given while the robot stands: its 7-9 IK solves take 80-100 ms on
the 2-core development machine, 0.27-0.86 s with the SITL beside it (docs/robot.md); the arms move
once it is done, on the robot as soon as it is done past this (behaviors/background.py)."""
ARM_SPEED = 1.0
"""rad/s, arm joints while reaching."""
LIFT_SPEED = 0.4
"""rad/s, arm joints while lifting."""
CLEARANCE = 0.006
"""m, open finger pad to the object's side face at the grip (the finger travels 0.02 m)."""
GRIP_INSET = 0.015
"""m, grip point from the object's face towards the robot (the pad is 0.02 m long)."""
PREGRASP_BACK = 0.04
"""m, the pre-grasp is this far behind the grip, towards the robot."""
APPROACH_STEPS = 5
"""IK waypoints of the straight approach from the pre-grasp to the grasp (joint paths between
far-apart solutions may sweep the hands into the object)."""
GRIP_HEIGHTS = 8
"""candidate grip heights from the object's centre up to just below its top."""
POSITION_TOL = 0.005
"""m, IK grip-point error that still counts as reachable."""
CLOSING_TOL = np.radians(20.0)
"""rad, IK closing-direction error that still counts as reachable: off-centre objects need the upper
arm's roll, which tilts the pads (a 5-DoF arm cannot keep them square); a tilted pad still grips."""
JOINT_TOL = 0.05
"""rad, measured arm joints within this of their targets: the arm is there."""
MOVE_MIN = 0.1
"""s, an arm motion counts as arrived only after this long (its joints start near the previous target)."""
HAND_SETTLE = 0.3
"""s, the object settles in the hands after the lift before it is judged."""
MOVE_TIME = 5.0
"""s, longest an arm motion may take."""
CLOSE_TIME = 2.0
"""s, longest the grippers may take to make both hands touch."""
SQUEEZE_TIME = 0.3
"""s, grippers keep closing after both touch, before lifting."""
FOLLOW = 0.5
"""the hands (measured) must rise at least this fraction of ``lift`` (the arms sag under a load)."""
WITH_HANDS = 0.01
"""m, the object's rise may differ from the hands' by this much."""
IN_HANDS = 0.02
"""m, how far the object may shift in the hands while lifted (a tall one, gripped high, swings a little
about the grip line)."""
UPRIGHT = np.cos(np.radians(20.0))
"""an object tilted more than 20° from upright is not picked."""


class PickArgs(Args):
    object: str = Field(description="name of a world object to pick with both arms")
    lift: float = Field(0.04, gt=0.0, le=0.1, description="how high to lift it once gripped",
                        json_schema_extra={"unit": "m"})


@dataclass(frozen=True)
class GripPlan:
    """Where the hands go, as arm joint targets (rad): the pre-grasp behind the grip, the straight
    approach from there to the grasp (waypoints, the grasp last), and the lift."""

    pregrasp: DualArmSolution
    approach: tuple[DualArmSolution, ...]
    grasp: DualArmSolution
    lift: DualArmSolution
    height: float
    """m, grip height above the object's centre."""


def plan_grip(ik: DualArmIK, T_wb: np.ndarray, T_wo: np.ndarray, size: tuple[float, ...],  # noqa: N803
              torso: float, q0: dict[str, float], lift: float) -> tuple[GripPlan | None, str]:
    """The grip plan for an upright box of full ``size`` (3,) m posed ``T_wo`` (4, 4) seen from a robot
    posed ``T_wb``, or (None, why not)."""
    R_wb, R_wo = T_wb[:3, :3], T_wo[:3, :3]
    if R_wo[:, 2] @ np.array([0.0, 0.0, 1.0]) < UPRIGHT:
        return None, "it is not upright"
    lateral, forward = R_wb[:, 1], R_wb[:, 0]
    # grip across whichever horizontal axis of the object lies closest to the robot's left-right
    across = 1 if abs(R_wo[:, 1] @ lateral) >= abs(R_wo[:, 0] @ lateral) else 0
    g = R_wo[:, across] * np.sign(R_wo[:, across] @ lateral)  # towards the robot's left
    a = R_wo[:, 1 - across] * np.sign(R_wo[:, 1 - across] @ forward)  # away from the robot
    width, depth, height = size[across], size[1 - across], size[2]
    up = np.array([0.0, 0.0, 1.0])
    c = T_wo[:3, 3]
    inv = np.linalg.inv(T_wb)

    def to_base(pw: np.ndarray) -> np.ndarray:
        return inv[:3, :3] @ pw + inv[:3, 3]

    def targets(z: float, back: float) -> tuple[GripTarget, GripTarget]:
        near = c + a * (-depth / 2 + GRIP_INSET - back) + up * z
        point = inv[:3, :3] @ (a - up)
        out = []
        for s in (1.0, -1.0):
            pw = near + s * g * (width / 2 + CLEARANCE)
            out.append(GripTarget(to_base(pw), inv[:3, :3] @ (-s * g), point))
        return out[0], out[1]

    top = height / 2 - 0.012
    best: GripPlan | None = None
    worst_err = np.inf
    for z in np.linspace(0.0, max(top, 0.0), GRIP_HEIGHTS):
        lt, rt = targets(z, 0.0)
        short = ik.beyond_reach(lt, rt, torso)
        if short > POSITION_TOL:  # no posture is within tolerance: the solve (~0.1 s) could only fail
            worst_err = min(worst_err, short)
            continue
        grasp = ik.solve(lt, rt, torso, q0)
        if not grasp.ok(POSITION_TOL, CLOSING_TOL):
            worst_err = min(worst_err, grasp.position_error)
            continue
        path = [grasp]
        for back in np.linspace(0.0, PREGRASP_BACK, APPROACH_STEPS + 1)[1:]:
            path.append(ik.solve(*targets(z, float(back)), torso, path[-1].joints))
        pre = path[-1]
        approach = tuple(reversed(path[:-1]))
        lifted = ik.solve(GripTarget(lt.position + inv[:3, :3] @ up * lift, lt.closing, lt.pointing),
                          GripTarget(rt.position + inv[:3, :3] @ up * lift, rt.closing, rt.pointing),
                          torso, grasp.joints)
        if all(w.ok(POSITION_TOL * 2, CLOSING_TOL) for w in path) and lifted.ok(POSITION_TOL * 2, CLOSING_TOL):
            best = GripPlan(pre, approach, grasp, lifted, float(z))
            break
        worst_err = min(worst_err, max(pre.position_error, lifted.position_error))
    if best is None:
        return None, f"it is out of reach of both hands (grip {worst_err:.3f} m from the nearest reachable)"
    return best, ""


class Pick(Behavior[PickArgs]):
    name = "pick"
    Args = PickArgs
    summary = "Pick an object with both arms and grippers (paper IV-C): IK reach, grip, lift, verify."
    needs_modes = frozenset({Mode.LEG})
    needs_holding = False
    phases = ("reach", "grasp", "lift", "verify")
    outcomes = ENDS

    @classmethod
    def leaves_holding(cls, args: PickArgs, holding: str | None) -> str | None:
        return args.object

    def setup(self, ctx: Context) -> None:
        self._ik = DualArmIK(ctx.robot.model)

    def on_enter(self, ctx: Context) -> Outcome | None:
        a = self.args
        self._closed = False
        self._held_at: float | None = None
        self._goal: dict[str, float] = {}
        self._speed = ARM_SPEED
        self._planning: Background[tuple[GripPlan | None, str]] | None = None
        obj = world_object(ctx, a.object)
        if obj is None:
            return self.fail(f"no trackable object named '{a.object}' in this world")
        self._obj = obj
        s = ctx.state
        if s.holding is not None:
            return self.fail(f"the hands already hold '{s.holding}'")
        T_wo = obj.pose()
        self._z0 = float(T_wo[2, 3])
        ik, T_wb, torso, q0 = self._ik, base_pose(ctx), s.joints.get("torso", 0.0), dict(s.joints)
        self._planning = Background(
            lambda: plan_grip(ik, T_wb, T_wo, obj.size, torso, q0, a.lift), PLAN_TIME,
            wall_clock=ctx.wall_clock, name=f"pick {a.object}: grip plan", now=self.elapsed)
        return None

    def _planned(self, ctx: Context) -> Outcome | None:
        """Wait for the grip plan, the robot standing as it is; then start the reach."""
        assert self._planning is not None
        if not self._planning.ready(self.elapsed):
            return None
        plan, why = self._planning.result()
        if self._planning.overrun > 0.0:
            ctx.say(f"the grip plan took {self._planning.overrun:.2f} s more than its {PLAN_TIME:g} s")
        self._planning = None
        if plan is None:
            return self.fail(f"cannot pick '{self.args.object}': {why}")
        self._plan = plan
        self._waypoints = [plan.pregrasp, *plan.approach]
        self._move(ctx, self._waypoints.pop(0).joints, ARM_SPEED)
        return None

    def _move(self, ctx: Context, q: dict[str, float], speed: float) -> None:
        """Start an arm motion to ``q``; each motion restarts the phase's clock (its time limit)."""
        ctx.robot.set_joint_targets(q, speed=speed)
        self._goal, self._speed = q, speed
        assert self.phase is not None
        self.set_phase(self.phase)

    def _arrived(self, ctx: Context) -> bool:
        joints = ctx.state.joints
        return max(abs(joints[k] - v) for k, v in self._goal.items()) < JOINT_TOL

    def _hands(self, ctx: Context) -> np.ndarray:
        """(3,) m, world: the middle of the two grip points, from the measured joints (FK)."""
        s = ctx.state
        T_wb = base_pose(ctx)
        left, right = self._ik.grips(s.joints, s.joints.get("torso", 0.0))
        return T_wb[:3, :3] @ ((left + right) / 2) + T_wb[:3, 3]

    def _offset(self, ctx: Context) -> np.ndarray:
        """(3,) m, the object's centre from the middle of the two grip points, world frame (measured)."""
        return self._obj.pose()[:3, 3] - self._hands(ctx)

    def tick(self, ctx: Context) -> Outcome | None:
        if self.phase == "reach":
            return self._reach(ctx)
        if self.phase == "grasp":
            return self._grasp(ctx)
        if self.phase == "lift":
            return self._lift(ctx)
        return self._verify(ctx)

    def _reach(self, ctx: Context) -> Outcome | None:
        """Through the pre-grasp and the straight approach to the grasp; then close the grippers."""
        if self._planning is not None:
            return self._planned(ctx)
        if self._arrived(ctx) and self.phase_elapsed > MOVE_MIN:
            if self._waypoints:
                self._move(ctx, self._waypoints.pop(0).joints, ARM_SPEED / 2)
            else:
                ctx.robot.set_grippers(True)
                self._closed = True
                self.set_phase("grasp")
        elif self.phase_elapsed > MOVE_TIME:
            return self.fail("the arms did not reach the grip (joints off their targets)")
        return None

    def _grasp(self, ctx: Context) -> Outcome | None:
        """Until both hands touch the object, then squeeze a little longer and lift."""
        a = self.args
        if ctx.state.holding == a.object:
            if self._held_at is None:
                self._held_at = self.phase_elapsed
            if self.phase_elapsed - self._held_at >= SQUEEZE_TIME:
                self._grip_offset = self._offset(ctx)
                self._hands0 = self._hands(ctx)
                self.set_phase("lift")
                self._move(ctx, self._plan.lift.joints, LIFT_SPEED)
        elif self.phase_elapsed > CLOSE_TIME:
            return self.fail(f"the grippers closed but both hands did not touch '{a.object}'")
        return None

    def _lift(self, ctx: Context) -> Outcome | None:
        if ctx.state.holding != self.args.object:
            return self.fail(f"'{self.args.object}' slipped out of the hands while lifting")
        if self._arrived(ctx) and self.phase_elapsed > MOVE_MIN:
            self.set_phase("verify")
        elif self.phase_elapsed > MOVE_TIME:
            return self.fail("the arms did not reach the lift (joints off their targets)")
        return None

    def _verify(self, ctx: Context) -> Outcome | None:
        """Held: both hands still touch it and it rose with the hands."""
        a = self.args
        if self.phase_elapsed < HAND_SETTLE:
            return None
        if ctx.state.holding != a.object:
            return self.fail(f"'{a.object}' slipped out of the hands")
        rise = float(self._obj.pose()[2, 3]) - self._z0
        hands = float(self._hands(ctx)[2] - self._hands0[2])
        moved = float(np.linalg.norm(self._offset(ctx) - self._grip_offset))
        if hands < FOLLOW * a.lift:
            return self.fail(f"the arms did not lift (hands rose {hands * 1000:.0f} mm of {a.lift * 1000:.0f})")
        if abs(rise - hands) > WITH_HANDS or moved > IN_HANDS:
            return self.fail(f"'{a.object}' did not move with the hands (it rose {rise * 1000:.0f} mm, the "
                             f"hands {hands * 1000:.0f} mm; it shifted {moved * 1000:.0f} mm in them)")
        ctx.say(f"picked '{a.object}' (rose {rise * 1000:.0f} mm with the hands)")
        return Outcome.SUCCEEDED

    def pause(self, ctx: Context) -> None:
        """Hold the posture: the arms stop where they are (the grippers keep their state)."""
        hold_joints(ctx, self._goal, speed=self._speed)

    def resume(self, ctx: Context) -> None:
        """The arms go on to the motion's goal (while planning: none yet, the plan goes on)."""
        if self._goal:
            ctx.robot.set_joint_targets(self._goal, speed=self._speed)

    def on_exit(self, ctx: Context, outcome: Outcome) -> None:
        if outcome != Outcome.SUCCEEDED and self._closed and ctx.state.holding is None:
            ctx.robot.set_grippers(False)  # nothing in the hands: open them again


__all__ = ["GripPlan", "Pick", "PickArgs", "WorldObject", "base_pose", "plan_grip", "world_object"]
