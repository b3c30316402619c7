"""The head camera sees a marker in PyBullet and the robot places it in the world from its own state."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from aerohumanoid.behaviors.perceive import camera_pose, look, pose_matrix
from aerohumanoid.control.params import load_robot_params
from aerohumanoid.perception import StereoMarkerDetector, load_calibration
from aerohumanoid.worlds.camera import render_view
from aerohumanoid.worlds.markers import add_marker, facing_quaternion, marker_corners_world
from aerohumanoid.worlds.world import create


def test_pose_matrix_matches_pybullet() -> None:
    rpy = np.array([0.1, -0.2, 2.5])
    R = np.array(p.getMatrixFromQuaternion(p.getQuaternionFromEuler(rpy))).reshape(3, 3)
    np.testing.assert_allclose(pose_matrix(np.zeros(3), rpy)[:3, :3], R, atol=1e-12)


@pytest.mark.parametrize("target", [(1.2, 0.1, 0.35), (1.8, -0.3, 0.6)])
def test_marker_seen_from_the_standing_robot_is_placed_in_the_world(target) -> None:
    calib = load_calibration()
    robot = create("flat", {}, load_robot_params(), seed=4, camera=calib)
    try:
        target = np.array(target)
        quat = facing_quaternion(np.array([-1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]))
        body = add_marker(robot.client, calib.dictionary, 7, calib.marker_size, target, quat)
        robot.render_regions.append(marker_corners_world(robot.client, body, calib.dictionary, calib.marker_size))
        for _ in range(20):
            robot.step()
        # the FK camera pose from the sensed state agrees with the rendered camera's true pose
        st = p.getLinkState(robot.body.id, robot.body.link_index["head"], computeForwardKinematics=True,
                            physicsClientId=robot.client)
        true_cam = np.eye(4)
        true_cam[:3, :3] = np.array(p.getMatrixFromQuaternion(st[5])).reshape(3, 3)
        true_cam[:3, 3] = st[4]
        true_cam = true_cam @ robot.model.camera_in_head()
        est = camera_pose(robot.model, robot.state())
        assert np.linalg.norm(est[:3, 3] - true_cam[:3, 3]) < 0.01  # mocap bias and noise only
        seen = look(robot, StereoMarkerDetector(calib))
        assert [m.id for m in seen] == [7]
        m = seen[0]
        err = np.linalg.norm(m.position - target)
        assert err < 0.01 * m.distance + 0.01, err  # 1 % of range, plus the mocap/IMU pose error
        assert np.degrees(np.arccos(np.clip(m.normal @ [-1.0, 0.0, 0.0], -1, 1))) < 6.0
    finally:
        robot.close()


def _floor_view(client: int) -> np.ndarray:
    """640×480 TinyRenderer frame of the floor behind the robot, from 1.2 m up, 40° down (no wall)."""
    a = np.radians(40.0)
    fwd, right = np.array([-np.cos(a), 0.2, -np.sin(a)]), np.array([0.0, 1.0, 0.0])
    fwd /= np.linalg.norm(fwd)
    right -= (right @ fwd) * fwd
    right /= np.linalg.norm(right)
    T = np.eye(4)
    T[:3, :3] = np.stack([right, np.cross(fwd, right), fwd], axis=1)
    T[:3, 3] = [-0.6, 0.3, 1.2]
    return render_view(client, T, np.array([[400.0, 0, 319.5], [0, 400.0, 239.5], [0, 0, 1]]), (640, 480), 1)


def test_the_floor_is_drawn_last_and_looks_like_tinyrenderers_plane() -> None:
    """TinyRenderer draws bodies in the order they were made: the floor's checker is a body of its own
    made after the world (the plane drawn first cost a third of a marker box's render in the wall
    world: docs/architecture.md), and it looks as TinyRenderer's own plane does."""
    robot = create("wall", {}, load_robot_params(), seed=0, camera=load_calibration(), renderer="tiny")
    plane = p.connect(p.DIRECT)
    try:
        cl = robot.client
        last = p.getBodyUniqueId(p.getNumBodies(physicsClientId=cl) - 1, physicsClientId=cl)
        assert last != robot.floor_id and p.getCollisionShapeData(last, -1, physicsClientId=cl) == ()
        assert p.getVisualShapeData(robot.floor_id, physicsClientId=cl)[0][7][3] == 0.0  # the plane is clear
        p.createMultiBody(0.0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=plane), physicsClientId=plane)
        ours, theirs = _floor_view(cl).astype(int), _floor_view(plane).astype(int)
        white = (ours.min(axis=2) > 230).mean()
        assert 0.2 < white < 0.8  # both squares in view
        assert (np.abs(ours - theirs).max(axis=2) > 10).mean() < 0.001
    finally:
        p.disconnect(physicsClientId=plane)
        robot.close()
