"""Each locomotion mode's clutch angle and posture, as behaviours command them.

The angles and postures come from the clutch-angle design (paper II-E, eq. 13):
:func:`aerohumanoid.control.clutch.cached_clutch_choice` of the robot's model, computed once per model
and process (what ``mission design`` reports; the wheel design costs ~1 s, so behaviours ask for it
in ``setup``, before the robot moves).
"""

from __future__ import annotations

from collections.abc import Iterable

from aerohumanoid.behaviors.base import Context
from aerohumanoid.control import clutch
from aerohumanoid.control.clutch import ClutchChoice, cached_clutch_choice

POSTURE_SPEED = 1.0
"""rad/s, joint speed when a mode's posture is taken (in the air or with thrust support)."""


def mode_clutch(ctx: Context, mode: str) -> ClutchChoice:
    """The clutch design of locomotion mode ``mode`` ('leg', 'wheel', 'air') for the robot's model:
    ``.chosen`` rad the clutch angle, ``.posture`` rad the joint targets (cached per model)."""
    return cached_clutch_choice(ctx.robot.model, mode)  # type: ignore[arg-type]


def clutch_angle(ctx: Context, mode: str) -> float:
    """rad, the clutch angle of locomotion mode ``mode`` (see :func:`mode_clutch`)."""
    return mode_clutch(ctx, mode).chosen


def design_problem(ctx: Context, modes: Iterable[str]) -> str | None:
    """Why the clutch design cannot serve ``modes`` (no valid angle for some), or None."""
    bad = [m for m in modes if not mode_clutch(ctx, m).feasible]
    if not bad:
        return None
    return f"the clutch design has no valid angle for {' and '.join(bad)} mode (paper eq. 13; see `mission design`)"


def standing_height(ctx: Context) -> float:
    """m, height of the CoG frame above the floor when standing level on the feet (leg posture)."""
    return clutch.standing_height(ctx.robot.model)


def servo_targets(ctx: Context, q: dict[str, float]) -> dict[str, float]:
    """The humanoid servo joints of posture ``q`` (without the clutch); while the hands hold an object
    the arms and grippers keep it where they hold it (a posture change must not drop or swing it)."""
    model = ctx.robot.model
    servos = {"neck", "leg"} if ctx.state.holding else {"neck", "arm", "leg", "gripper"}
    return {k: v for k, v in q.items() if model.links[model.index[k]].group in servos}


def take_posture(ctx: Context, mode: str) -> ClutchChoice:
    """Command mode ``mode``'s clutch angle and posture (joints at :data:`POSTURE_SPEED`); returns the design."""
    design = mode_clutch(ctx, mode)
    ctx.robot.set_clutch(design.chosen)
    ctx.robot.set_joint_targets(servo_targets(ctx, design.posture), speed=POSTURE_SPEED)
    return design


def hold_joints(ctx: Context, names: Iterable[str], speed: float = POSTURE_SPEED) -> None:
    """Stop the named joints where they are now (measured), e.g. to hold a posture mid-motion."""
    joints = ctx.state.joints
    ctx.robot.set_joint_targets({k: joints[k] for k in names if k in joints}, speed=speed)
