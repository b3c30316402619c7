"""The simulation's speed-ups keep its physics: free flight at 100 Hz with fewer solver iterations
only while nothing is near, and the proximity check, though skipped while the robot is clear, still
switches to the contact rate before anything comes within CONTACT_MARGIN; apart, the robot is out of
the collision detection."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from aerohumanoid.control.params import load_robot_params
from aerohumanoid.control.types import FlightMode, FlightSetpoint, Mode
from aerohumanoid.worlds import sim
from aerohumanoid.worlds.world import create


@pytest.fixture(scope="module")
def hovering():
    robot = create("flat", {}, load_robot_params(), seed=0)
    assert (robot._active_substeps, robot._active_iterations) == (sim.PHYSICS_SUBSTEPS, sim.SOLVER_ITERATIONS)
    pos = robot.state().position.copy()
    for k in range(400):
        pos[2] = min(1.2, 0.28 + 0.003 * k)
        robot.set_flight(FlightSetpoint(FlightMode.POSE, pos.copy(), rpy=np.zeros(3)))
        robot.step()
    robot.set_mode(Mode.AIR)
    yield robot
    robot.close()


def test_free_flight_is_stepped_cheaper(hovering):
    robot = hovering
    assert robot.truth()["position"][2] > 1.0
    assert robot._active_substeps == sim.AIR_SUBSTEPS
    assert robot._active_iterations == sim.AIR_SOLVER_ITERATIONS < sim.SOLVER_ITERATIONS


def test_sensing_skips_the_contact_query_only_while_there_are_none(hovering):
    """In free flight the proximity check proves the robot apart on most ticks, and then PyBullet has
    no contact point of it (sensing does not ask)."""
    robot = hovering
    apart = 0
    for _ in range(50):
        robot.step()
        if robot._apart:
            apart += 1
            assert p.getContactPoints(bodyA=robot.body.id, physicsClientId=robot.client) == ()
            assert robot._contacts == ()
    assert apart > 40


def test_rotor_forces_in_the_link_frame_are_the_world_frame_ones(hovering):
    """The sim applies each rotor's thrust and reaction torque in the rotor link's frame (LINK_FRAME); the
    same wrench turned into the world frame by hand from the link states moves the robot the same
    (PyBullet's LINK_FRAME has had bugs, e.g. bullet3#1949, #3950: this pins what this version does),
    and a reaction torque of the other sign does not."""
    robot = hovering
    cl, bid, links = robot.client, robot.body.id, robot._servo_idx
    thrust, reaction = [11.0, 10.5, 12.0], [0.3, -0.2, 0.25]

    def after(how: str) -> np.ndarray:
        for _ in range(10):
            if how == "link":
                for i, link in enumerate(links):
                    p.applyExternalForce(bid, link, (0.0, 0.0, thrust[i]), robot._rotor_origin[i], p.LINK_FRAME,
                                         physicsClientId=cl)
                    p.applyExternalTorque(bid, link, (0.0, 0.0, reaction[i]), p.LINK_FRAME, physicsClientId=cl)
            else:
                sign = -1.0 if how == "flipped" else 1.0
                for i, st in enumerate(p.getLinkStates(bid, links, physicsClientId=cl)):
                    axis = np.array(p.getMatrixFromQuaternion(st[5])).reshape(3, 3)[:, 2]
                    p.applyExternalForce(bid, links[i], (thrust[i] * axis).tolist(), st[4], p.WORLD_FRAME,
                                         physicsClientId=cl)
                    p.applyExternalTorque(bid, links[i], (sign * reaction[i] * axis).tolist(), p.WORLD_FRAME,
                                          physicsClientId=cl)
            p.stepSimulation(physicsClientId=cl)
        v, w = p.getBaseVelocity(bid, physicsClientId=cl)
        return np.array([*v, *w, *(s[1] for s in p.getJointStates(bid, links, physicsClientId=cl))])

    saved = p.saveState(physicsClientId=cl)
    try:
        got = {}
        for how in ("link", "world", "flipped"):
            p.restoreState(saved, physicsClientId=cl)
            got[how] = after(how)
    finally:
        p.restoreState(saved, physicsClientId=cl)
        p.removeState(saved, physicsClientId=cl)
    assert np.abs(got["link"] - got["world"]).max() < 1e-6
    assert np.abs(got["flipped"] - got["world"]).max() > 1e-2


def test_an_approaching_body_is_seen_before_it_is_near(hovering):
    """A box moved at OTHERS_SPEED towards the hovering robot: at every tick it is within
    CONTACT_MARGIN of the robot, the robot is being stepped at the contact rate."""
    robot = hovering
    cl, bid = robot.client, robot.body.id
    half = 0.05
    box = p.createMultiBody(0, p.createCollisionShape(p.GEOM_BOX, halfExtents=[half] * 3, physicsClientId=cl),
                            basePosition=[1.0, 0, 1.0], physicsClientId=cl)
    try:
        x = robot.truth()["position"][0] + 1.0
        checked = 0
        for _ in range(60):
            x -= sim.OTHERS_SPEED * robot.dt
            p.resetBasePositionAndOrientation(box, [x, 0, robot.truth()["position"][2]], [0, 0, 0, 1],
                                              physicsClientId=cl)
            robot.step()
            gap = min((c[8] for c in p.getClosestPoints(bid, box, 1.0, physicsClientId=cl)), default=1.0)
            if gap < sim.CONTACT_MARGIN - sim.OTHERS_SPEED * robot.dt:
                # the decision for the next tick is taken on this state
                assert robot._near_contact()
                checked += 1
                break
        assert checked
    finally:
        p.removeBody(box, physicsClientId=cl)


def test_apart_the_robot_is_out_of_the_collision_detection_and_flies_as_in_it():
    """While the proximity check proves it apart, the robot is out of PyBullet's collision detection:
    it flies the same to the last bit as a robot kept in it (``collide_apart``), and it is back in
    before it reaches the floor: dropped with the rotors off, it lands on it, not through it."""
    out, kept = (create("flat", {}, load_robot_params(), seed=0) for _ in range(2))
    kept.collide_apart = True
    try:
        pos = out.state().position.copy()
        apart = 0
        for k in range(600):
            pos[2] = min(1.2, 0.28 + 0.003 * k)
            for robot in (out, kept):
                robot.set_flight(FlightSetpoint(FlightMode.POSE, pos.copy(), rpy=np.zeros(3)))
                robot.step()
            assert out._colliding is not out._apart and kept._colliding
            apart += out._apart
            assert out.truth()["position"].tolist() == kept.truth()["position"].tolist()
        assert apart > 300
        out.set_flight(FlightSetpoint())  # rotors off, 1.2 m up
        for _ in range(150):
            out.step()
        assert out._colliding
        assert out.truth()["position"][2] > 0.05
        assert p.getContactPoints(bodyA=out.body.id, bodyB=out.floor_id, physicsClientId=out.client)
    finally:
        out.close()
        kept.close()


def test_each_heel_wheel_touches_the_floor_at_one_point():
    """The wheels collide as spheres of their radius (worlds/body.py WHEEL_COLLISION): standing, each
    touches the floor at one point where the cylinder made two, and the soles still carry the robot."""
    robot = create("flat", {}, load_robot_params(), seed=0)
    try:
        for _ in range(100):
            robot.step()
        names = {i: n for n, i in robot.body.link_index.items()}
        points: dict[str, int] = {}
        for c in p.getContactPoints(bodyA=robot.body.id, bodyB=robot.floor_id, physicsClientId=robot.client):
            points[names[c[3]]] = points.get(names[c[3]], 0) + 1
        wheels = {n: k for n, k in points.items() if "wheel" in n}
        assert len(wheels) == 4 and max(wheels.values()) == 1
        assert points["l_foot"] >= 3 and points["r_foot"] >= 3
        assert sum(robot.state().foot_forces) > 0.9 * robot.params.weight
    finally:
        robot.close()


def test_a_loose_object_falling_far_from_the_robot_lands_on_the_floor_not_in_it():
    """The physics rate is not the robot's alone: the plate, dropped 1.5 m a few metres from the robot
    flying apart from everything (free-flight rate and iterations), is stepped finely enough on its way
    down to land on the floor. At the robot's rate a corner went 10.6 cm into it."""
    robot = create("wall", {}, load_robot_params(), seed=0)
    try:
        pos = robot.state().position.copy()
        for k in range(300):
            pos[2] = min(1.2, 0.28 + 0.004 * k)
            robot.set_flight(FlightSetpoint(FlightMode.POSE, pos.copy(), rpy=np.zeros(3)))
            robot.step()
        assert robot._apart and robot._active_substeps == sim.AIR_SUBSTEPS
        plate = robot.world_objects["plate"]
        half = np.array(plate.size) / 2
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
        p.resetBasePositionAndOrientation(plate.body, [-2.0, 1.5, 1.5], p.getQuaternionFromEuler([0.3, 0.2, 0.0]),
                                          physicsClientId=robot.client)
        lowest, finest = [], 0
        for _ in range(200):
            robot.set_flight(FlightSetpoint(FlightMode.POSE, pos.copy(), rpy=np.zeros(3)))
            robot.step()
            finest = max(finest, robot._active_substeps)
            x, q = p.getBasePositionAndOrientation(plate.body, physicsClientId=robot.client)
            R = np.array(p.getMatrixFromQuaternion(q)).reshape(3, 3)
            lowest.append(float((corners @ R.T + x)[:, 2].min()))
        assert min(lowest) > -0.02  # 5.4 m/s at the floor: within a step's travel of it
        assert abs(lowest[-1]) < 0.002  # at rest on it
        assert finest > sim.PHYSICS_SUBSTEPS and robot._apart  # finer than the contact rate on the way down
        assert robot._active_substeps == sim.AIR_SUBSTEPS  # and back once it lies still
    finally:
        robot.close()
