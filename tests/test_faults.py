"""Fault models acting on the simulated robot itself (worlds/faults.py), without a mission: each
fault changes what the physics or the sensors do, and stops when its time is over."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from aerohumanoid.control.params import load_robot_params
from aerohumanoid.control.types import FlightMode, FlightSetpoint
from aerohumanoid.control.world_params import check_world
from aerohumanoid.perception import load_calibration
from aerohumanoid.perception.stereo import detect_markers
from aerohumanoid.worlds import create
from aerohumanoid.worlds.camera import look_at, render_stereo
from aerohumanoid.worlds.devices import Mocap, Rotors
from aerohumanoid.worlds.faults import FAULT_KINDS, FaultError, FaultInjector, world_markers

PARAMS = load_robot_params()
CALIB = load_calibration()


@pytest.fixture
def flat():
    robot = create("flat", None, PARAMS, seed=1)
    yield robot
    robot.close()


@pytest.fixture
def wall():
    world = {"marker": {"id": 7, "size": 0.10, "position": [1.5, 0.0, 1.2]}}
    robot = create("wall", check_world("wall", world).model_dump(), PARAMS, seed=1, camera=CALIB)
    yield robot
    robot.close()


def test_every_kind_has_a_model():
    from aerohumanoid.worlds.faults import _MODELS

    assert set(_MODELS) == set(FAULT_KINDS)


def test_rotor_efficiency_scales_the_thrust_made():
    rotors = Rotors(PARAMS.flight_unit)  # no fluctuation
    for _ in range(200):
        rotors.command(np.full(3, 10.0), 0.01)
    assert rotors.thrust == pytest.approx([10.0, 10.0, 10.0], rel=1e-6)
    rotors.efficiency[1] = 0.7
    rotors.command(np.full(3, 10.0), 0.01)
    assert rotors.thrust == pytest.approx([10.0, 7.0, 10.0], rel=1e-6)


def test_frozen_mocap_repeats_its_last_frame():
    m = Mocap(PARAMS.sensing, np.random.default_rng(0), 0.01)
    for x in np.linspace(0, 0.1, 10):
        last, _ = m.measure(np.array([x, 0.0, 1.0]))
    m.frozen = True
    pos, vel = m.measure(np.array([0.5, 0.0, 1.0]))
    assert np.array_equal(pos, last)
    for _ in range(30):
        _, vel2 = m.measure(np.array([0.5, 0.0, 1.0]))
    assert np.linalg.norm(vel2) < 0.1 * np.linalg.norm(vel)  # nothing moves in the reading: velocity decays
    m.frozen = False
    for _ in range(5):
        pos, _ = m.measure(np.array([0.5, 0.0, 1.0]))
    assert pos[0] == pytest.approx(0.5, abs=0.01)


def _steps(robot, n: int) -> None:
    for _ in range(n):
        robot.step()


def test_triggers_at_on_enter_after_and_duration(flat):
    inj: FaultInjector = flat.faults
    inj.install([{"kind": "imu_bias", "attitude": [0.1, 0, 0], "at": 0.2, "duration": 0.3},
                 {"kind": "mocap_jump", "offset": [0, 0.2, 0], "on_enter": "a/b", "after": 0.1}])
    bias0 = flat.imu.att_bias.copy()
    inj.on_state(0.0, "a")  # not the state: nothing
    _steps(flat, 30)
    inj.on_state(flat.time, "a/b/c")  # inside a/b: starts 0.1 s later
    entered = flat.time
    _steps(flat, 30)
    starts = {e["kind"]: e["t"] for e in inj.events if e["event"] == "start"}
    ends = {e["kind"]: e["t"] for e in inj.events if e["event"] == "end"}
    assert starts["imu_bias"] == pytest.approx(0.2) and ends["imu_bias"] == pytest.approx(0.5)
    assert starts["mocap_jump"] == pytest.approx(entered + 0.1)
    assert np.allclose(flat.imu.att_bias, bias0)  # the bias step is over
    s = inj.summary()
    assert s[1]["triggered_by"] == "a/b/c" and s[1]["ended"] is None
    off = flat.state().position - flat.truth()["position"]
    assert off[1] == pytest.approx(0.2, abs=0.005)  # the reading of a standing robot jumped
    assert flat.telemetry()["faults"] == "mocap_jump"


def test_install_refuses_what_the_world_cannot_do(flat):
    with pytest.raises(FaultError, match="no joint 'knee'"):
        flat.faults.install([{"kind": "joint_limp", "joint": "knee"}])
    with pytest.raises(FaultError, match="no ArUco marker"):
        flat.faults.install([{"kind": "marker_occluded"}])
    with pytest.raises(FaultError, match="no head camera"):
        flat.faults.install([{"kind": "camera_blackout"}])
    with pytest.raises(FaultError, match="no mass"):
        flat.faults.install([{"kind": "payload_mass", "error": -5.0}])
    with pytest.raises(FaultError, match="no wall adhesive"):
        flat.faults.install([{"kind": "adhesive_weak"}])


def test_stalled_joint_ignores_its_command_and_limp_joint_its_servo(flat):
    flat.faults.install([{"kind": "joint_stall", "joint": "l_shoulder", "at": 0.0}])
    j = {n: flat._jidx[n] for n in ("l_shoulder", "r_shoulder")}
    start = {n: p.getJointState(flat.body.id, i, physicsClientId=flat.client)[0] for n, i in j.items()}
    flat.set_joint_targets({"l_shoulder": start["l_shoulder"] - 1.0, "r_shoulder": start["r_shoulder"] - 1.0})
    _steps(flat, 100)
    now = {n: p.getJointState(flat.body.id, i, physicsClientId=flat.client)[0] for n, i in j.items()}
    assert now["r_shoulder"] == pytest.approx(start["r_shoulder"] - 1.0, abs=0.05)  # the healthy one moved
    assert now["l_shoulder"] == pytest.approx(start["l_shoulder"], abs=0.01)  # the stalled one did not
    assert flat.faults.summary()[0]["evidence"]["max_off_command"] > 0.9


def test_limp_elbow_hangs_away_from_its_command(flat):
    i = flat._jidx["l_elbow"]
    flat.set_joint_targets({"l_shoulder": -1.5, "l_elbow": -1.0})  # arm forward, forearm bent up
    _steps(flat, 150)
    held = p.getJointState(flat.body.id, i, physicsClientId=flat.client)[0]
    assert held == pytest.approx(-1.0, abs=0.05)
    flat.faults.install([{"kind": "joint_limp", "joint": "l_elbow", "at": flat.time}])
    _steps(flat, 150)
    sagged = p.getJointState(flat.body.id, i, physicsClientId=flat.client)[0]
    assert abs(sagged - held) > 0.3  # gravity takes it; the servo no longer holds it


def test_payload_error_changes_the_flight_unit_mass(flat):
    m0 = p.getDynamicsInfo(flat.body.id, -1, physicsClientId=flat.client)[0]
    flat.faults.install([{"kind": "payload_mass", "error": 0.5, "duration": 0.5}])
    _steps(flat, 40)
    assert p.getDynamicsInfo(flat.body.id, -1, physicsClientId=flat.client)[0] == pytest.approx(m0 + 0.5)
    feet = sum(flat._true_contact)
    assert feet == pytest.approx(PARAMS.weight + 0.5 * 9.80665, rel=0.03)  # the floor carries it
    _steps(flat, 15)
    assert p.getDynamicsInfo(flat.body.id, -1, physicsClientId=flat.client)[0] == pytest.approx(m0)


def test_gust_pushes_the_hovering_robot(flat):
    flat.set_flight(FlightSetpoint(FlightMode.POSE, flat.state().position + [0, 0, 0.3], np.zeros(3), np.zeros(3)))
    _steps(flat, 300)
    x0 = flat.truth()["position"][0]
    flat.faults.install([{"kind": "gust", "force": [4.0, 0.0, 0.0], "at": flat.time, "duration": 0.5}])
    _steps(flat, 50)
    assert flat.truth()["position"][0] - x0 > 0.02
    assert flat.faults.summary()[0]["evidence"]["impulse"] == pytest.approx([2.0, 0.0, 0.0], abs=0.03)


def test_gust_pushes_a_standing_robot_with_its_rotors_off(flat):
    """The rotors-off shortcut of a tick skipped the faults' forces: a gust on a standing, walking or
    driving robot did nothing, and a scenario that relied on it passed for nothing."""
    _steps(flat, 50)
    x0 = flat.truth()["position"][0]
    flat.faults.install([{"kind": "gust", "force": [30.0, 0.0, 0.0], "at": flat.time, "duration": 0.3}])
    _steps(flat, 40)
    assert flat.faults.summary()[0]["evidence"]["impulse"] == pytest.approx([9.0, 0.0, 0.0], abs=0.1)
    assert abs(flat.truth()["position"][0] - x0) > 0.01  # it moved (or fell): pushed, not stood through


def _view(robot):
    """A stereo pair of the marker from 1.2 m in front of it (a fixed camera, not the robot's head)."""
    (body, _), = world_markers(robot.client).items()
    pos = np.array(p.getBasePositionAndOrientation(body, physicsClientId=robot.client)[0])
    return render_stereo(robot.client, look_at(pos + [-1.2, 0.05, 0.0], pos), CALIB,
                         regions=robot.render_regions)


def test_occluded_marker_is_not_seen_and_moved_marker_is_seen_where_it_went(wall):
    assert [d.id for d in detect_markers(*_view(wall), CALIB)] == [7]
    wall.faults.install([{"kind": "marker_occluded", "marker": 7, "duration": 0.05}])
    wall.step()
    assert detect_markers(*_view(wall), CALIB) == []
    _steps(wall, 10)  # the cover is gone
    assert [d.id for d in detect_markers(*_view(wall), CALIB)] == [7]
    (body, info), = world_markers(wall.client).items()
    assert info[0] == 7
    before = np.array(p.getBasePositionAndOrientation(body, physicsClientId=wall.client)[0])
    wall.faults.install([{"kind": "marker_moved", "offset": [0.0, 0.2, 0.1], "at": wall.time}])
    wall.step()
    after = np.array(p.getBasePositionAndOrientation(body, physicsClientId=wall.client)[0])
    assert after - before == pytest.approx([0.0, 0.2, 0.1])
    assert wall.render_regions[0].mean(axis=0) == pytest.approx(after, abs=1e-6)  # supersampling follows


def test_camera_blackout_gives_black_images(wall):
    left, _ = wall.stereo_images()
    assert left.max() > 100
    wall.faults.install([{"kind": "camera_blackout"}])
    wall.step()
    left, right = wall.stereo_images()
    assert left.max() == 0 and right.max() == 0 and left.shape == (CALIB.image_size[1], CALIB.image_size[0], 3)
