"""Slow work off the control tick (behaviors/background.py): taken at its allowance of robot time, in
simulation whatever the machine's speed, on the robot never holding a tick up; and pick's grip plan
made that way."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np
import pytest

import aerohumanoid.behaviors.pick as pick_module
from aerohumanoid.behaviors.background import Background
from aerohumanoid.behaviors.base import Context, Outcome
from aerohumanoid.behaviors.pick import PLAN_TIME, Pick
from aerohumanoid.control.params import load_robot_params
from aerohumanoid.worlds.world import create

DT = 0.01


def _gated(value: int = 7) -> tuple[threading.Event, Callable[[], int]]:
    gate = threading.Event()

    def work() -> int:
        assert gate.wait(10.0), "the test never opened the gate"
        return value

    return gate, work


def test_in_simulation_the_tick_at_the_allowance_waits_for_the_work_and_not_before() -> None:
    gate, work = _gated()
    b = Background(work, 0.05, wall_clock=False, name="test", now=0.0)
    assert not b.ready(0.04)  # before the allowance: no, and no wait (the gate is still shut)
    threading.Timer(0.2, gate.set).start()
    assert b.ready(0.05)  # waited for the gate
    assert b.result() == 7 and b.overrun == 0.0


def test_on_a_wall_clock_backend_a_tick_never_waits_and_the_overrun_is_counted() -> None:
    gate, work = _gated()
    b = Background(work, 0.05, wall_clock=True, name="test", now=0.0)
    assert not b.ready(0.05) and not b.ready(0.2)  # past the allowance, not done: no wait either
    with pytest.raises(RuntimeError, match="not done"):
        b.result()
    gate.set()
    b._thread.join(5.0)
    assert b.ready(0.25) and b.result() == 7
    assert b.overrun == pytest.approx(0.2)
    assert b.ready(0.5) and b.overrun == pytest.approx(0.2)  # counted at the tick that took it


def test_work_done_within_its_allowance_is_taken_at_the_allowance_with_no_overrun() -> None:
    b = Background(lambda: "plan", 0.1, wall_clock=True, name="test", now=0.0)
    b._thread.join(5.0)
    assert not b.ready(0.09)
    assert b.ready(0.1) and b.result() == "plan" and b.overrun == 0.0


def test_the_works_exception_reaches_the_behaviour_on_its_own_thread() -> None:
    def work() -> int:
        raise ValueError("singular arm")

    b = Background(work, 0.0, wall_clock=False, name="test", now=0.0)
    assert b.ready(0.0)
    with pytest.raises(ValueError, match="singular arm"):
        b.result()


def _arm_targets(robot) -> list[tuple[float, dict[str, float]]]:
    """Wraps ``robot.set_joint_targets``: the (robot time, targets) of every call with an arm joint."""
    arms = {lk.name for lk in robot.model.links if lk.group == "arm"}
    calls: list[tuple[float, dict[str, float]]] = []
    real = robot.set_joint_targets

    def spy(targets, speed=None):
        if arms & set(targets):
            calls.append((robot.time, dict(targets)))
        return real(targets, speed=speed)

    robot.set_joint_targets = spy
    return calls


def _pick(wall_clock: bool, monkeypatch, gate: threading.Event | None = None, ticks: int = 60):
    """Pick the wall world's plate for ``ticks`` ticks (as fast as they go), the grip plan held back
    until ``gate`` opens (None: a plan 0.2 s slower in wall time than it is); (robot, the arm targets
    commanded, the behaviour, its outcome)."""
    real = pick_module.plan_grip

    def slow_plan(*a, **k):
        if gate is None:
            threading.Event().wait(0.2)
        else:
            assert gate.wait(30.0)
        return real(*a, **k)

    monkeypatch.setattr(pick_module, "plan_grip", slow_plan)
    robot = create("wall", {}, load_robot_params(), seed=2)
    calls = _arm_targets(robot)
    ctx = Context(robot=robot, dt=robot.dt, world_objects=robot.world_objects, wall_clock=wall_clock)
    b = Pick(Pick.Args(object="plate"))
    b.setup(ctx)
    assert b.start(ctx) is None
    out = None
    for _ in range(ticks):
        out = b.step(ctx)
        robot.step()
        if out is not None:
            break
    return robot, calls, b, out


@pytest.mark.scenario
def test_in_simulation_pick_starts_its_reach_at_the_plan_time_however_slow_the_plan(monkeypatch) -> None:
    robot, calls, b, out = _pick(False, monkeypatch)
    try:
        assert out is None
        assert calls, "the arms never moved"
        t_first = calls[0][0]  # robot time when the first arm target was sent (the tick's start)
        assert t_first == pytest.approx(PLAN_TIME - DT, abs=1e-6)  # in the tick whose clock reads PLAN_TIME
    finally:
        robot.close()


@pytest.mark.scenario
def test_on_the_robot_pick_keeps_ticking_while_its_plan_is_not_done_and_then_reaches(monkeypatch) -> None:
    gate = threading.Event()
    robot, calls, b, out = _pick(True, monkeypatch, gate, ticks=60)
    try:
        assert out is None and not calls and b.phase == "reach"  # 0.6 s of ticks: nothing moved, none waited
        arms = [lk.name for lk in robot.model.links if lk.group == "arm" and lk.joint != "fixed"]
        q0 = np.array([robot.state().joints[k] for k in arms])
        gate.set()
        ctx = Context(robot=robot, dt=robot.dt, world_objects=robot.world_objects, wall_clock=True)
        for _ in range(2000):
            if b.step(ctx) is not None or calls:
                break
            robot.step()
            time.sleep(0.005)  # as the robot's loop waits for its next deadline, leaving the plan the CPU
        assert calls, f"the plan was never taken ({b.elapsed:.2f} s, {b.message!r}, {b._planning._done.is_set()})"
        assert b._planning is None and b.elapsed > 0.6  # taken late, the overrun said
        for _ in range(50):
            assert b.step(ctx) is None
            robot.step()
        q = np.array([robot.state().joints[k] for k in arms])
        assert np.abs(q - q0).max() > 0.05  # the arms reach
    finally:
        robot.close()


def test_a_pick_that_cannot_plan_fails_at_the_plan_time_before_anything_moves(monkeypatch) -> None:
    monkeypatch.setattr(pick_module, "plan_grip", lambda *a, **k: (None, "it is not upright"))
    robot = create("wall", {}, load_robot_params(), seed=2)
    try:
        calls = _arm_targets(robot)
        ctx = Context(robot=robot, dt=robot.dt, world_objects=robot.world_objects)
        b = Pick(Pick.Args(object="plate"))
        b.setup(ctx)
        assert b.start(ctx) is None
        out = None
        while out is None and b.elapsed < 1.0:
            out = b.step(ctx)
            robot.step()
        assert out is Outcome.FAILED and "not upright" in b.message
        assert b.elapsed == pytest.approx(PLAN_TIME) and not calls
    finally:
        robot.close()


@pytest.mark.scenario
def test_a_look_takes_its_pair_on_the_tick_and_hands_its_detection_over_on_the_loops_thread() -> None:
    from aerohumanoid.behaviors.perceive import PendingLook
    from aerohumanoid.perception import stereo
    from aerohumanoid.perception.calibration import load_calibration

    robot = create("wall", {}, load_robot_params(), seed=0, camera=load_calibration(), renderer="tiny")
    got: list[tuple[object, str]] = []

    def listener(result) -> None:
        got.append((result, threading.current_thread().name))

    stereo.add_listener(listener)
    try:
        detector = stereo.StereoMarkerDetector(robot.camera)
        gate, analysed = threading.Event(), []
        real = detector.analyse

        def analyse(left, right, ids=None):
            analysed.append(threading.current_thread().name)
            assert gate.wait(30.0)
            return real(left, right, ids)

        detector.analyse = analyse
        pairs: list[float] = []
        robot.image_hooks.append(lambda t, left, right, T: pairs.append(t))
        look = PendingLook(robot, detector, None, 0.1, wall_clock=True, now=1.0)
        assert pairs == [robot.time]  # the pair was taken on this tick
        assert not look.ready(1.05) and not look.ready(1.2) and not got  # no tick waits for the detection
        gate.set()
        look._work._thread.join(10.0)
        assert look.ready(1.21)
        markers = look.markers()
        assert analysed == ["stereo detection"] and isinstance(markers, list)
        assert [name for _, name in got] == [threading.main_thread().name]  # handed over on this thread
    finally:
        stereo.remove_listener(listener)
        robot.close()
