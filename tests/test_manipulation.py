"""Manipulation parts on their own: the dual-arm IK against the model's forward kinematics, the grasp
constraint (only while both hands touch, gone at release), the wall's adhesive (only face-on), and
``pick`` in PyBullet judged on what the object physically did."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from aerohumanoid.behaviors.base import Context, Outcome
from aerohumanoid.behaviors.pick import Pick, WorldObject
from aerohumanoid.behaviors.place_on_wall import object_pitch
from aerohumanoid.control.arm_ik import DualArmIK, GripTarget
from aerohumanoid.control.model import build_model
from aerohumanoid.control.params import load_robot_params
from aerohumanoid.perception import load_calibration
from aerohumanoid.worlds.grasp import fix_in_place
from aerohumanoid.worlds.scenes import add_box
from aerohumanoid.worlds.world import create

PARAMS = load_robot_params()
MODEL = build_model(PARAMS)
TORSO = MODEL.postures["leg"]["torso"]


# ---------------------------------------------------------------- IK (pure numpy)

@pytest.mark.parametrize("grip", [(0.13, 0.0, -0.09), (0.15, 0.02, -0.07), (0.14, -0.03, -0.08), (0.11, 0.0, -0.12)])
def test_ik_places_both_grip_points_where_the_model_says(grip) -> None:
    ik = DualArmIK(MODEL)
    x, y, z = grip
    left = GripTarget(np.array([x, y + 0.076, z]), np.array([0.0, -1.0, 0.0]), np.array([1.0, 0.0, -1.0]))
    right = GripTarget(np.array([x, y - 0.076, z]), np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, -1.0]))
    sol = ik.solve(left, right, TORSO)
    assert sol.ok(0.005, math.radians(20)), (sol.position_error, math.degrees(sol.closing_error))
    # the model's own FK (all links) puts the finger pads there too
    q = {**MODEL.postures["leg"], **sol.joints}
    T = MODEL.link_transforms(q)
    for side, target, s in (("l", left, 1.0), ("r", right, -1.0)):
        F = T[MODEL.index[f"{side}_finger"]]
        pad = F[:3, :3] @ np.array([0.0, -s * 0.003, -0.01]) + F[:3, 3]
        assert np.linalg.norm(pad - target.position) < 0.005
        for name, value in sol.joints.items():
            lo, hi = MODEL.links[MODEL.index[name]].limits
            assert lo - 1e-9 <= value <= hi + 1e-9


def test_ik_reports_a_target_beyond_the_arm_as_unreachable() -> None:
    ik = DualArmIK(MODEL)
    far = ik.solve(GripTarget(np.array([0.35, 0.076, -0.05]), np.array([0.0, -1.0, 0.0])),
                   GripTarget(np.array([0.35, -0.076, -0.05]), np.array([0.0, 1.0, 0.0])), TORSO)
    assert not far.ok()
    assert far.position_error > 0.1


def test_a_start_pressed_against_a_joint_limit_stops_there() -> None:
    """The solve stops a start once its clipped step is below 1e-7 rad: here the shoulder ends at its
    limit (π) while the unclipped step still asks for more, which kept the start going to the 150th
    iteration."""
    arm = DualArmIK(MODEL).left
    passes = []
    batch = arm._residual_batch

    def counted(*args, **kwargs):  # one call per iteration (and one for the final costs)
        passes.append(len(args[0]))
        return batch(*args, **kwargs)

    arm._residual_batch = counted
    sol = arm.solve(GripTarget(np.array([0.007, 0.132, 0.076]), np.array([0.0, -1.0, 0.0]),
                               np.array([1.0, 0.0, -1.0])), 0.0)
    assert sol.joints["l_shoulder"] == pytest.approx(arm.limits[0, 1])  # pressed against its limit
    assert len(passes) < 50


def test_a_start_swinging_between_two_postures_stops() -> None:
    """Beyond reach with the forearm at its limit (the first grip height transport's pick tries, 25 mm
    short), every start ends swinging the shoulder ~1.08 rad to and fro between two postures, each step
    long, the error unchanged: the solve stops a start once it is back within 1e-7 rad of where it was
    two steps before (by its 35th pass here), where it used to run all 150."""
    arm = DualArmIK(MODEL).left
    passes = []
    batch = arm._residual_batch

    def counted(*args, **kwargs):
        passes.append(len(args[0]))
        return batch(*args, **kwargs)

    arm._residual_batch = counted
    target = GripTarget(np.array([0.1456, 0.0778, -0.1549]), np.array([-0.0015, -1.0, -0.0025]),
                        np.array([0.9979, 0.0028, -1.0043]))
    sol = arm.solve(target, TORSO, np.array([-0.3, 0.0, 0.0, -0.6, 0.0]))
    assert sol.position_error == pytest.approx(0.0248, abs=0.0005)  # as far as it gets, as before
    assert sol.joints["l_forearm"] == pytest.approx(arm.limits[3, 1])
    assert len(passes) < 50


def test_the_batched_chain_is_the_posture_by_posture_chain_to_the_bit() -> None:
    """The solve steps all its starts in one numpy pass (ArmChain._frames_batch): each posture's frames
    are those of ArmChain.frames, the same bits, so the solve's joints are those of one start at a time
    (python bench/bench_ik.py compares the whole solve)."""
    rng = np.random.default_rng(7)
    for arm in DualArmIK(MODEL).left, DualArmIK(MODEL).right:
        Q = rng.uniform(arm.limits[:, 0], arm.limits[:, 1], (6, 5))  # noqa: N806
        for t in (0.0, TORSO):
            frames, fingers = arm._frames_batch(Q, t)
            for q, joint_frames, finger in zip(Q, frames, fingers, strict=True):
                one, F = arm.frames(q, t)
                np.testing.assert_array_equal(joint_frames, np.array(one))
                np.testing.assert_array_equal(finger, F)


def test_no_posture_reaches_beyond_the_arms_reach() -> None:
    """ArmChain.reach bounds the grip point's distance from the shoulder joint: no posture (limits or not)
    goes past it, and a straight arm comes within a couple of mm of it."""
    ik = DualArmIK(MODEL)
    rng = np.random.default_rng(4)
    for arm in (ik.left, ik.right):
        over = [arm.beyond_reach(GripTarget(arm.grip(q, t)[0], np.array([1.0, 0.0, 0.0])), t)
                for q, t in zip(rng.uniform(-np.pi, np.pi, (3000, 5)), rng.uniform(-0.6, 0.6, 3000), strict=True)]
        assert max(over) <= 1e-12
        assert max(over) > -0.005  # the bound is tight, not a loose guess


def test_plan_grip_skips_only_the_heights_no_posture_can_reach(monkeypatch) -> None:
    """A grip height whose targets are beyond reach is not solved; the plan is the one solving every
    height gives, and an object far away fails without a single solve."""
    from aerohumanoid.behaviors.pick import plan_grip

    ik = DualArmIK(MODEL)
    calls: list[int] = []
    solve = DualArmIK.solve

    def counted(self, *a, **k):
        calls.append(1)
        return solve(self, *a, **k)

    monkeypatch.setattr(DualArmIK, "solve", counted)
    box = np.eye(4)
    box[:3, 3] = (0.17, 0.0, -0.2)  # low in front: the lower grip heights are beyond reach
    size = (0.1, 0.14, 0.2)
    skipping = plan_grip(ik, np.eye(4), box, size, TORSO, {}, 0.04)
    solved_skipping = len(calls)
    monkeypatch.setattr(DualArmIK, "beyond_reach", lambda self, *a: -np.inf)  # solve every height
    calls.clear()
    every = plan_grip(ik, np.eye(4), box, size, TORSO, {}, 0.04)
    assert skipping[0] is not None and every[0] is not None
    assert skipping[0].height == every[0].height and skipping[0].grasp.joints == every[0].grasp.joints
    assert solved_skipping < len(calls)
    monkeypatch.undo()
    monkeypatch.setattr(DualArmIK, "solve", counted)
    calls.clear()
    box[:3, 3] = (0.6, 0.0, -0.1)
    plan, why = plan_grip(ik, np.eye(4), box, size, TORSO, {}, 0.04)
    assert plan is None and "out of reach" in why and not calls


# ---------------------------------------------------------------- PyBullet: grasp and adhesive

def _step(robot, seconds: float) -> None:
    for _ in range(round(seconds / robot.dt)):
        robot.step()


def test_grippers_closing_on_nothing_hold_nothing() -> None:
    robot = create("wall", {}, PARAMS, seed=1, camera=load_calibration())
    try:
        _step(robot, 0.2)
        robot.set_grippers(True)  # arms hang by the legs, far from the plate
        _step(robot, 1.0)
        assert robot.state().holding is None
        assert p.getNumConstraints(physicsClientId=robot.client) == 0
    finally:
        robot.close()


def _press(robot, plate, pitch: float) -> None:
    """Hold the plate at ``pitch`` like a hand would (a force-limited fixed constraint to the world)
    and move it 4 cm into the wall over 1 s."""
    client = robot.client
    quat = p.getQuaternionFromEuler([0.0, pitch, 0.0])
    p.resetBasePositionAndOrientation(plate.body, [0.90, 0.0, 0.3], quat, physicsClientId=client)
    hand = p.createConstraint(plate.body, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], [0.90, 0.0, 0.3],
                              childFrameOrientation=quat, physicsClientId=client)
    p.changeConstraint(hand, maxForce=5.0, physicsClientId=client)
    for i in range(100):
        p.changeConstraint(hand, [0.90 + 0.0004 * i, 0.0, 0.3], quat, maxForce=5.0, physicsClientId=client)
        robot.step()
    p.removeConstraint(hand, physicsClientId=client)


def test_the_wall_adhesive_takes_face_on_only() -> None:
    robot = create("wall", {"marker": {"position": [1.0, 0.0, 0.3]}}, PARAMS, seed=1, camera=load_calibration())
    try:
        adhesive = robot.scene["adhesive"]
        plate = robot.world_objects["plate"]
        _press(robot, plate, math.radians(10.0))  # edge first: no bond, it falls once let go
        assert adhesive.bond is None
        _step(robot, 1.0)
        assert plate.true_pose()[2, 3] < 0.1
        _press(robot, plate, 0.0)  # face on: it sticks where it was pressed
        assert adhesive.bond is not None
        _step(robot, 1.0)
        centre, n = adhesive.face()
        assert abs(centre[0] - 1.001) < 0.003 and n[0] > math.cos(math.radians(3))
        assert plate.true_pose()[2, 3] == pytest.approx(0.3, abs=0.005)  # it hangs there
    finally:
        robot.close()


@pytest.mark.parametrize("hold", [0.0, 0.2])
def test_a_weak_adhesive_lets_the_plate_fall_however_it_is_pressed_on(hold: float) -> None:
    """The ``adhesive_weak`` fault: 0 N never bonds; 0.2 N, under the plate's weight, bonds and slides."""
    robot = create("wall", {"marker": {"position": [1.0, 0.0, 0.3]}}, PARAMS, seed=1, camera=load_calibration())
    try:
        robot.faults.install([{"kind": "adhesive_weak", "hold": hold}])
        adhesive, plate = robot.scene["adhesive"], robot.world_objects["plate"]
        _press(robot, plate, 0.0)  # face on: the adhesive takes it, if it can
        assert (adhesive.bond is not None) == (hold > 0)
        _step(robot, 1.0)
        assert plate.true_pose()[2, 3] < 0.1
        (fault,) = robot.faults.summary()
        assert fault["evidence"]["bonded"] == (hold > 0) and fault["evidence"]["plate_height"][1] < 0.1
    finally:
        robot.close()


def test_fix_in_place_does_not_move_either_body() -> None:
    client = p.connect(p.DIRECT)
    try:
        a = add_box(client, (0.1, 0.1, 0.1), 0.0, (0.0, 0.0, 0.5), (1, 1, 1, 1))
        b = add_box(client, (0.05, 0.05, 0.05), 0.1, (0.2, 0.05, 0.6), (1, 1, 1, 1),
                    orientation=p.getQuaternionFromEuler([0.3, -0.2, 1.0]))
        before = p.getBasePositionAndOrientation(b, physicsClientId=client)
        fix_in_place(client, a, -1, b, 100.0)
        p.setGravity(0, 0, -9.8, physicsClientId=client)
        for _ in range(100):
            p.stepSimulation(physicsClientId=client)
        after = p.getBasePositionAndOrientation(b, physicsClientId=client)
        np.testing.assert_allclose(after[0], before[0], atol=2e-3)
        assert abs(abs(np.dot(after[1], before[1])) - 1.0) < 1e-4
    finally:
        p.disconnect(client)


# ---------------------------------------------------------------- pick in PyBullet

def _run(robot, behavior, seconds: float) -> tuple[Outcome | None, Context]:
    ctx = Context(robot=robot, dt=robot.dt, world_objects=robot.world_objects)
    behavior.setup(ctx)
    outcome = behavior.start(ctx)
    for _ in range(round(seconds / robot.dt)):
        if outcome is not None:
            break
        outcome = behavior.step(ctx)
        if outcome is not None:
            break
        robot.step()
    behavior.finish(ctx, outcome or Outcome.TIMEOUT)
    return outcome, ctx


@pytest.mark.parametrize("world,name,params", [
    ("wall", "plate", {}),
    ("wall", "plate", {"plate": {"position": [0.22, 0.03, 0.2]}}),
    ("transport", "box", {}),
    ("transport", "box", {"box": {"position": [0.18, -0.02]}}),
])
def test_pick_lifts_the_object_with_both_hands(world, name, params) -> None:
    robot = create(world, params, PARAMS, seed=2, camera=load_calibration())
    try:
        obj = robot.world_objects[name]
        assert isinstance(obj, WorldObject)
        z0 = obj.true_pose()[2, 3]
        pick = Pick(Pick.Args(object=name, lift=0.04))
        outcome, ctx = _run(robot, pick, 15.0)
        assert outcome == Outcome.SUCCEEDED, pick.message
        assert robot.state().holding == name
        assert p.getNumConstraints(physicsClientId=robot.client) == 2  # one per hand
        assert obj.true_pose()[2, 3] - z0 > 0.02
        assert abs(math.degrees(object_pitch(obj.true_pose()))) < 10
        # the robot still stands on both feet, upright
        left, right = robot.state().foot_forces
        assert min(left, right) > 0.15 * PARAMS.weight
        assert max(abs(robot.truth()["rpy"][:2])) < 0.1
        # it is held, not resting: a second later it is still up with the hands
        _step(robot, 1.0)
        assert obj.true_pose()[2, 3] - z0 > 0.02
        # release: the constraints go; the arms lowered, the object is back on its support
        robot.set_grippers(False)
        assert p.getNumConstraints(physicsClientId=robot.client) == 0
        _step(robot, 0.5)
        robot.set_joint_targets(MODEL.joint_targets("leg"), speed=1.0)
        _step(robot, 2.0)
        assert robot.state().holding is None
        assert obj.true_pose()[2, 3] - z0 < 0.01
    finally:
        robot.close()


@pytest.mark.parametrize("where", [[0.45, 0.0, 0.189], [0.21, 0.15, 0.189], [0.21, 0.0, 0.06]])
def test_pick_out_of_reach_fails_before_anything_moves(where) -> None:
    robot = create("wall", {"plate": {"position": where}}, PARAMS, seed=2, camera=load_calibration())
    try:
        plate = robot.world_objects["plate"]
        _step(robot, 0.5)  # the plate settles on its stand
        before = plate.true_pose()
        joints = dict(robot.state().joints)
        outcome, ctx = _run(robot, Pick(Pick.Args(object="plate")), 3.0)
        assert outcome == Outcome.FAILED
        _step(robot, 1.0)
        after = plate.true_pose()
        np.testing.assert_allclose(after[:3, 3], before[:3, 3], atol=1e-3)
        assert np.arccos(np.clip((np.trace(after[:3, :3].T @ before[:3, :3]) - 1) / 2, -1, 1)) < 0.01
        after = robot.state().joints
        assert max(abs(after[k] - joints[k]) for k in joints if "shoulder" in k or "forearm" in k) < 0.02
        assert robot.state().holding is None
    finally:
        robot.close()


def test_pick_of_a_missing_object_fails_with_its_name() -> None:
    robot = create("wall", {}, PARAMS, seed=2, camera=load_calibration())
    try:
        pick = Pick(Pick.Args(object="mug"))
        outcome, _ = _run(robot, pick, 1.0)
        assert outcome == Outcome.FAILED and "mug" in pick.message
    finally:
        robot.close()
