"""Seeing markers in the world: the head camera's pose from the robot's own state, and detections
moved into the world frame (what the manipulation behaviours aim at)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aerohumanoid.behaviors.background import Background
from aerohumanoid.behaviors.base import Robot
from aerohumanoid.control.model import RobotModel
from aerohumanoid.control.types import RobotState
from aerohumanoid.perception.stereo import MarkerDetection, StereoMarkerDetector, StereoResult, deliver


def pose_matrix(position: np.ndarray, rpy: np.ndarray) -> np.ndarray:
    """(4, 4) pose from a position (3,) m and roll-pitch-yaw (3,) rad (R = Rz Ry Rx)."""
    cr, sr = np.cos(rpy[0]), np.sin(rpy[0])
    cp, sp = np.cos(rpy[1]), np.sin(rpy[1])
    cy, sy = np.cos(rpy[2]), np.sin(rpy[2])
    T = np.eye(4)
    T[:3, :3] = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    T[:3, 3] = position
    return T


def camera_pose(model: RobotModel, state: RobotState) -> np.ndarray:
    """(4, 4) left camera pose (OpenCV axes) in the world frame, from the sensed CoG-frame pose
    (mocap position, IMU attitude) and the measured joint angles through forward kinematics."""
    return model.camera_pose(state.joints, pose_matrix(state.position, state.rpy))


@dataclass(frozen=True)
class WorldMarker:
    """A detected marker in the world frame."""

    id: int
    position: np.ndarray
    """(3,) m, marker centre, world frame."""
    normal: np.ndarray
    """(3,) unit normal of the printed face (towards the camera), world frame."""
    distance: float
    """m, range from the camera when seen."""
    detection: MarkerDetection


def to_world(detection: MarkerDetection, T_world_cam: np.ndarray) -> WorldMarker:  # noqa: N803
    R, t = T_world_cam[:3, :3], T_world_cam[:3, 3]
    return WorldMarker(detection.id, R @ detection.position + t, R @ detection.normal, detection.distance, detection)


def _pair(robot: Robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(left, right, left camera pose in the world) of a stereo pair taken now. A robot whose pairs
    arrive late (the real camera's, robot/backend.py) poses the camera by the state it had when the
    pair was taken (its ``frame_state()``), not by the state now."""
    state = robot.state()
    left, right = robot.stereo_images()
    frame_state = getattr(robot, "frame_state", None)
    state = (frame_state() if callable(frame_state) else None) or state
    return left, right, camera_pose(robot.model, state)


def look(robot: Robot, detector: StereoMarkerDetector, ids: list[int] | None = None) -> list[WorldMarker]:
    """Take a stereo pair now and return the markers seen, in the world frame."""
    left, right, T = _pair(robot)
    return [to_world(d, T) for d in detector.detect(left, right, ids=ids)]


class PendingLook:
    """A stereo pair taken on this tick, its markers detected on a thread of their own and taken
    ``allowance`` s of robot time later (behaviors/background.py): the tick takes the pair and the
    camera's pose, never the detection (40-120 ms a pair on the robot path). ``now`` is the
    behaviour's clock (``self.elapsed``), which :meth:`ready` is asked with too."""

    def __init__(self, robot: Robot, detector: StereoMarkerDetector, ids: list[int] | None, allowance: float,
                 *, wall_clock: bool, now: float) -> None:
        left, right, self._T = _pair(robot)
        self._work: Background[StereoResult] = Background(lambda: detector.analyse(left, right, ids), allowance,
                                                          wall_clock=wall_clock, name="stereo detection", now=now)

    @property
    def taken(self) -> float:
        """The behaviour's clock when the pair was taken."""
        return self._work.started

    def ready(self, now: float) -> bool:
        return self._work.ready(now)

    def markers(self) -> list[WorldMarker]:
        """The markers seen in the pair, world frame (handed to perception's listeners now, on this thread)."""
        result = self._work.result()
        deliver(result)
        return [to_world(d, self._T) for d in result.markers]
