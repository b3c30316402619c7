"""Where a simulated control tick's time goes: physics per step, sensing, actuation, flight control.

    python bench/bench_sim.py

Runs on one core, headless. Prints µs per call for each piece, hovering and standing.
"""

from __future__ import annotations

import time

import numpy as np
import pybullet as p

from aerohumanoid.control.params import load_robot_params
from aerohumanoid.control.types import FlightMode, FlightSetpoint, Mode
from aerohumanoid.worlds.world import create


def per_call_us(fn, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def main() -> None:
    params = load_robot_params()
    robot = create("flat", {}, params, seed=0)
    cl = robot.client
    n = 500
    stand = per_call_us(lambda: p.stepSimulation(physicsClientId=cl), n)
    tick_stand = per_call_us(robot.step, n)
    # take off under flight control and measure while hovering
    pos = robot.state().position.copy()
    for k in range(400):
        pos[2] = min(1.0, 0.28 + 0.003 * k)
        robot.set_flight(FlightSetpoint(FlightMode.POSE, pos.copy(), rpy=np.zeros(3)))
        robot.step()
    robot.set_mode(Mode.AIR)
    assert robot.truth()["position"][2] > 0.8, "did not take off"
    tick_air = per_call_us(robot.step, n)
    s = robot.state()
    ctrl = per_call_us(lambda: robot.controller.update(robot.time, s.position, s.velocity, s.rpy, s.omega,
                                                       robot.setpoint, contact_force=0.0, dt=0.01), 2000)
    sense = per_call_us(robot._sense, n)
    joints = per_call_us(robot._apply_joint_commands, n)
    states = per_call_us(lambda: p.getLinkStates(robot.body.id, robot._servo_idx, physicsClientId=cl), 2000)
    step_air = per_call_us(lambda: p.stepSimulation(physicsClientId=cl), 200)
    sub, sub_air = robot.substeps, robot._active_substeps
    print(f"physics: {sub} steps per 100 Hz tick ({100 * sub} Hz) in contact, {sub_air} in free flight; "
          f"{len(robot.model.joints)} joints, {len(robot._act_idx) + 4} position-controlled, 4 passive wheels")
    print(f"  stepSimulation standing on the feet   {stand:8.1f} µs")
    print(f"  stepSimulation hovering               {step_air:8.1f} µs")
    print(f"control tick (SimRobot.step), standing  {tick_stand:8.1f} µs  -> real-time factor {1e4 / tick_stand:5.1f}")
    print(f"control tick (SimRobot.step), hovering  {tick_air:8.1f} µs  -> real-time factor {1e4 / tick_air:5.1f}")
    print(f"  flight controller update              {ctrl:8.1f} µs")
    print(f"  sensing (truth, mocap, IMU, joints)   {sense:8.1f} µs")
    print(f"  joint commands                        {joints:8.1f} µs")
    print(f"  rotor link states (per substep)       {states:8.1f} µs")
    print(f"  contact proximity check               {per_call_us(robot._near_contact, 2000):8.1f} µs")
    rest = tick_air - sub_air * step_air - ctrl - sense - joints - sub_air * states
    print(f"  rest (forces, servos, lag) per tick   {rest:8.1f} µs")
    robot.close()


if __name__ == "__main__":
    main()
