"""Where a simulated control tick's time goes, and the overhead factor against physics alone.

    python bench/bench_sim.py [--repeats 7] [--ticks 100] [--mission missions/hover.yaml ...]

Headless, one process. CPU time of this process (``time.process_time``), so other processes on the
machine inflate it less than wall time. The overhead factor compares, in the same run and
interleaved, blocks of control ticks (``SimRobot.step`` + ``telemetry``, what the runner calls) with
blocks of the bare physics of the same body from the same state (``stepSimulation`` as many times
as the tick steps it; the state is saved before and restored after each physics-only block; when
hovering without gravity, for nothing else holds the body aloft there):

    overhead = (tick − physics) / physics,   and the same without the flight controller's update

Printed for the robot standing on its feet (200 Hz physics) and hovering (100 Hz), median over the
repeats, then µs per call of each piece of the tick.

Then, for each ``--mission`` (default hover and walk), the runner's whole tick in a real run (the
behaviour, the sim tick, the telemetry, the log row, the metrics), CPU µs per tick of each piece,
timed by wrapping each function (~1 µs per wrapped call is the timing's own cost), with the
mission-level overhead factor against the ``stepSimulation`` time of the same run.
"""

from __future__ import annotations

import argparse
import io
import os
import statistics
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as p

from aerohumanoid.control import ground
from aerohumanoid.control.model import FEET_AND_WHEELS, RobotModel
from aerohumanoid.control.params import load_robot_params
from aerohumanoid.control.types import FlightMode, FlightSetpoint, Mode
from aerohumanoid.worlds import sim
from aerohumanoid.worlds.sim import SimRobot
from aerohumanoid.worlds.world import create


def per_call_us(fn: Callable[[], object], n: int) -> float:
    t0 = time.process_time()
    for _ in range(n):
        fn()
    return (time.process_time() - t0) / n * 1e6


def overhead(robot: SimRobot, repeats: int, ticks: int, airborne: bool = False) -> dict[str, float]:
    """Median µs per tick of the tick, of its physics alone and of its controller, interleaved.
    ``airborne``: the physics alone runs without gravity, for no rotor holds the body up there (with
    gravity it fell to the floor within 0.45 s of the block and lay there, in contact: not the
    physics of a hovering tick)."""
    cl = robot.client
    g = p.getPhysicsEngineParameters(physicsClientId=cl)["gravityAccelerationZ"]
    tick_us, phys_us, ctrl_us = [], [], []
    s = robot.state()

    def tick() -> None:
        robot.step()
        robot.telemetry()

    for _ in range(repeats):
        saved = p.saveState(physicsClientId=cl)
        n_sub = robot._active_substeps
        if airborne:
            p.setGravity(0.0, 0.0, 0.0, physicsClientId=cl)
        t0 = time.process_time()
        for _ in range(ticks * n_sub):
            p.stepSimulation(physicsClientId=cl)
        phys_us.append((time.process_time() - t0) / ticks * 1e6)
        p.setGravity(0.0, 0.0, g, physicsClientId=cl)
        p.restoreState(saved, physicsClientId=cl)
        p.removeState(saved, physicsClientId=cl)
        tick_us.append(per_call_us(tick, ticks))
        s, sensed = robot.state(), robot._sensed  # the controller's call as the tick makes it
        ctrl_us.append(per_call_us(lambda: robot.controller.update_floats(  # noqa: B023
            robot.time, *sensed, robot.setpoint, contact_force=sum(s.foot_forces), dt=robot.dt), ticks))  # noqa: B023
    tk, ph, ct = (statistics.median(v) for v in (tick_us, phys_us, ctrl_us))
    return {"tick": tk, "physics": ph, "controller": ct, "overhead": (tk - ph) / ph,
            "overhead_without_controller": (tk - ph - ct) / ph}


def collisions_apart(robot: SimRobot, repeats: int, ticks: int) -> tuple[float, float]:
    """Median µs per hovering tick with the robot out of the collision detection while apart (the
    default) and kept in it (``collide_apart``), blocks interleaved; each from the same saved state."""
    cl = robot.client
    out: dict[bool, list[float]] = {False: [], True: []}

    def tick() -> None:
        robot.step()
        robot.telemetry()

    for _ in range(repeats):
        for keep in (False, True):
            saved = p.saveState(physicsClientId=cl)
            robot.collide_apart = keep
            out[keep].append(per_call_us(tick, ticks))
            p.restoreState(saved, physicsClientId=cl)
            p.removeState(saved, physicsClientId=cl)
    robot.collide_apart = False
    return statistics.median(out[False]), statistics.median(out[True])


def motor_rows(robot: SimRobot, repeats: int, steps: int = 20) -> dict[str, tuple[float, float]]:
    """What the humanoid's 26 position motors cost a standing physics step: median µs per step, with
    the motors as PyBullet's constraints (as simulated), and with them off and the torques they
    applied in that run sent back before each step instead (no constraint rows, the same motion to
    within the second figure: the largest joint difference, rad, after ``steps`` steps). All from the
    same saved state; a probe of the solver's cost, not an actuator model (docs/architecture.md)."""
    cl, bid, idx = robot.client, robot.body.id, robot._act_idx
    limit = list(robot._act_force)
    targets = robot._act_cmd.tolist()
    saved = p.saveState(physicsClientId=cl)

    def start(iterations: int, motors: bool) -> None:
        p.restoreState(saved, physicsClientId=cl)
        p.setPhysicsEngineParameter(numSolverIterations=iterations, fixedTimeStep=robot.dt / robot.substeps,
                                    physicsClientId=cl)
        if motors:  # as SimRobot sends them
            p.setJointMotorControlArray(bid, idx, p.POSITION_CONTROL, targetPositions=targets, forces=limit,
                                        positionGains=[sim.JOINT_POSITION_GAIN] * len(idx),
                                        velocityGains=[1.0] * len(idx), physicsClientId=cl)
        else:
            p.setJointMotorControlArray(bid, idx, p.VELOCITY_CONTROL, forces=[0.0] * len(idx), physicsClientId=cl)

    def joints() -> list[float]:
        return [s[0] for s in p.getJointStates(bid, idx, physicsClientId=cl)]

    start(sim.SOLVER_ITERATIONS, motors=True)
    torques = []
    for _ in range(steps):
        p.stepSimulation(physicsClientId=cl)
        torques.append([s[3] for s in p.getJointStates(bid, idx, physicsClientId=cl)])
    reference = joints()
    out: dict[str, list[tuple[float, float]]] = {}
    for _ in range(repeats):
        for motors, iterations in ((True, sim.SOLVER_ITERATIONS), (False, sim.SOLVER_ITERATIONS), (False, 10)):
            start(iterations, motors)
            t0 = time.perf_counter()
            for tau in torques:
                if not motors:
                    p.setJointMotorControlArray(bid, idx, p.TORQUE_CONTROL, forces=tau, physicsClientId=cl)
                p.stepSimulation(physicsClientId=cl)
            us = (time.perf_counter() - t0) / steps * 1e6
            diff = max(abs(a - b) for a, b in zip(joints(), reference, strict=True))
            name = "position motors" if motors else "their torques, motors off"
            out.setdefault(f"{name}, {iterations} iterations", []).append((us, diff))
    start(sim.SOLVER_ITERATIONS, motors=True)  # the robot as it was
    p.removeState(saved, physicsClientId=cl)
    robot._active_iterations = -1  # the solver's settings are sent again at the next tick
    return {k: (statistics.median(u for u, _ in v), max(d for _, d in v)) for k, v in out.items()}


def stable_pd_inputs_us(robot: SimRobot, n: int = 300) -> float:
    """µs a physics step would spend on what a stable PD over the whole chain needs (Tan et al.'s
    implicit PD): the floating base's mass matrix and bias forces from PyBullet (``flags=1``: the
    base's 7 position coordinates), at the robot's present state. PyBullet's own ``STABLE_PD_CONTROL``
    is DeepMimic's character's only (docs/architecture.md)."""
    cl, bid = robot.client, robot.body.id
    joints = list(range(p.getNumJoints(bid, physicsClientId=cl)))

    def inputs() -> None:
        pos, orn = p.getBasePositionAndOrientation(bid, physicsClientId=cl)
        v, w = p.getBaseVelocity(bid, physicsClientId=cl)
        js = p.getJointStates(bid, joints, physicsClientId=cl)
        q = [*pos, *orn, *(s[0] for s in js)]
        qd = [*v, *w, 0.0, *(s[1] for s in js)]
        p.calculateMassMatrix(bid, q, flags=1, physicsClientId=cl)
        p.calculateInverseDynamics(bid, q, qd, [0.0] * len(qd), flags=1, physicsClientId=cl)

    return per_call_us(inputs, n)


def clearance_from_transforms(model: RobotModel, joints: dict[str, float], rpy: np.ndarray) -> float:
    """``ground.sole_clearance`` as it was worked out before its heights-only form: the reference."""
    base = np.eye(4)
    base[:3, :3] = ground.world_rotation(rpy)
    ts = model.transforms_of(FEET_AND_WHEELS, joints, base)
    return float(model.sole_corners(joints, base, ts)[:, 2].min() - model.wheel_contacts(joints, base, ts)[:, 2].min())


def take_off(robot: SimRobot) -> None:
    pos = robot.state().position.copy()
    for k in range(400):
        pos[2] = min(1.0, 0.28 + 0.003 * k)
        robot.set_flight(FlightSetpoint(FlightMode.POSE, pos.copy(), rpy=np.zeros(3)))
        robot.step()
    robot.set_mode(Mode.AIR)
    if robot.truth()["position"][2] < 0.8:
        raise SystemExit("did not take off")


ROOT = Path(__file__).resolve().parents[1]
PIECES = (  # (label, owner, method): what the runner's tick is made of, outermost first
    ("runner tick", "aerohumanoid.mission.runner:Runner", "_tick"),
    ("  behaviour (timeouts, step, routing)", "aerohumanoid.mission.runner:Runner", "_tick_steps"),
    ("  sim tick", "aerohumanoid.worlds.sim:SimRobot", "step"),
    ("    physics (stepSimulation)", "pybullet", "stepSimulation"),
    ("    flight controller", "aerohumanoid.control.flight:FlightController", "update_floats"),
    ("    sensing", "aerohumanoid.worlds.sim:SimRobot", "_sense"),
    ("    joint commands", "aerohumanoid.worlds.sim:SimRobot", "_apply_joint_commands"),
    ("    proximity check", "aerohumanoid.worlds.sim:SimRobot", "_near_contact"),
    ("  telemetry row", "aerohumanoid.worlds.sim:SimRobot", "telemetry"),
    ("  log row", "aerohumanoid.mission.logwriter:LogWriter", "write"),
    ("  metrics row", "aerohumanoid.mission.metrics:MetricsRecorder", "add_row"),
)


@contextmanager
def timed_pieces(totals: dict[str, list[float]]) -> Iterator[None]:
    """Wrap every piece of :data:`PIECES` to add its CPU seconds and calls to ``totals[label]``."""
    import importlib

    undo = []
    for label, owner, name in PIECES:
        mod, _, cls = owner.partition(":")
        obj: Any = importlib.import_module(mod)
        if cls:
            obj = getattr(obj, cls)
        fn = getattr(obj, name)

        def wrapped(*a: Any, _fn: Any = fn, _acc: list[float] = totals[label], **k: Any) -> Any:
            t0 = time.process_time()
            try:
                return _fn(*a, **k)
            finally:
                _acc[0] += time.process_time() - t0
                _acc[1] += 1

        setattr(obj, name, wrapped)
        undo.append((obj, name, fn))
    try:
        yield
    finally:
        for obj, name, fn in undo:
            setattr(obj, name, fn)


def mission_breakdown(path: Path) -> None:
    """Run ``path`` (seed 0) through the runner and print CPU µs per tick of each piece."""
    from rich.console import Console

    from aerohumanoid.mission import Runner, compile_mission, load_mission
    from aerohumanoid.mission.api import mission_camera
    from aerohumanoid.worlds import create as create_world

    compiled = compile_mission(load_mission(path))
    m = compiled.mission
    backend = create_world(m.world, m.world_params, m.robot, 0, False, camera=mission_camera(m))
    totals: dict[str, list[float]] = defaultdict(lambda: [0.0, 0])
    with tempfile.TemporaryDirectory() as tmp, timed_pieces(totals):
        result = Runner(compiled, backend, log_path=Path(tmp) / "log.csv", console=Console(file=io.StringIO())).run()
    backend.close()
    ticks = totals["runner tick"][1]
    tick, phys = totals["runner tick"][0], totals["    physics (stepSimulation)"][0]
    print(f"{path.stem}: {result.outcome}, {ticks} ticks, {result.report['robot_time']:.1f} s robot time; "
          f"CPU µs per tick (calls per tick)")
    for label, _, _ in PIECES:
        cpu, calls = totals[label]
        print(f"  {label:40} {cpu / ticks * 1e6:8.1f}  ({calls / ticks:.2f})")
    print(f"  mission-level overhead (tick − physics) / physics = {(tick - phys) / phys:.3f}; "
          f"RTF of the ticks in CPU time {result.report['robot_time'] / tick:.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--ticks", type=int, default=100, help="control ticks per timed block")
    ap.add_argument("--mission", type=Path, nargs="*",
                    default=[ROOT / "missions/hover.yaml", ROOT / "missions/walk.yaml"],
                    help="missions to break the runner's tick down for (none: skip)")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    robot = create("flat", {}, load_robot_params(), seed=0)
    for _ in range(50):
        robot.step()
    print(f"{len(robot.model.joints)} joints, {len(robot._act_idx) + 4} position-controlled, 4 passive wheels; "
          f"CPU µs per 100 Hz tick (median of {args.repeats} interleaved blocks of {args.ticks} ticks)")
    print(f"{'':10} {'substeps':>8} {'tick':>8} {'physics':>8} {'control':>8} {'overhead':>9} "
          f"{'w/o control':>11} {'RTF':>6}")
    print("a standing physics step, µs (median), and the largest joint difference after 20 steps:")
    for what, (us, diff) in motor_rows(robot, args.repeats).items():
        print(f"  {what:<42} {us:8.1f}  {diff:.5f} rad")
    print(f"  a chain-wide stable PD's inputs (mass matrix, bias forces) {stable_pd_inputs_us(robot):8.1f}")
    rows = []
    for name in ("standing", "hovering"):
        if name == "hovering":
            take_off(robot)
        o = overhead(robot, args.repeats, args.ticks, airborne=name == "hovering")
        rows.append(o)
        print(f"{name:10} {robot._active_substeps:8d} {o['tick']:8.1f} {o['physics']:8.1f} {o['controller']:8.1f} "
              f"{o['overhead']:9.3f} {o['overhead_without_controller']:11.3f} {1e4 / o['tick']:6.1f}")
    apart, kept = collisions_apart(robot, args.repeats, args.ticks)
    print(f"hovering tick, the robot out of the collision detection while apart {apart:.1f} µs, "
          f"kept in it {kept:.1f} µs ({kept / apart:.2f}×)")
    n = 20 * args.ticks
    print("pieces of the tick while hovering, µs per call:")
    print(f"  sensing (truth, contacts, mocap, IMU, joints)  {per_call_us(robot._sense, n):8.1f}")
    print(f"  telemetry row                                  {per_call_us(robot.telemetry, n):8.1f}")
    print(f"  joint commands                                 {per_call_us(robot._apply_joint_commands, n):8.1f}")
    print(f"  contact proximity check                        {per_call_us(robot._near_contact, n):8.1f}")
    bid, cl = robot.body.id, robot.client
    force = per_call_us(lambda: p.applyExternalForce(bid, robot._servo_idx[0], (0.0, 0.0, 1.0), (0.0, 0.0, 0.0),
                                                     p.LINK_FRAME, physicsClientId=cl), n)
    print(f"  a rotor's force (6 such calls per substep)     {force:8.1f}")
    model, sensed = robot.model, robot.state()
    fast = per_call_us(lambda: ground.sole_clearance(model, sensed.joints, sensed.rpy), n)
    full = per_call_us(lambda: clearance_from_transforms(model, sensed.joints, sensed.rpy), n)
    print(f"  sole clearance (each tick on the wheels)       {fast:8.1f}   from the link transforms: {full:.1f}")
    robot.close()
    for path in args.mission:
        mission_breakdown(path)
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
