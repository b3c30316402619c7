"""Stereo marker detection on synthetic pairs rendered from known marker poses."""

from __future__ import annotations

import numpy as np
import pytest

from aerohumanoid.perception.calibration import calibration_from_dict, load_calibration
from aerohumanoid.perception.stereo import StereoMarkerDetector, StereoSettings, marker_model
from aerohumanoid.perception.synthetic import facing_pose, render_stereo_pair

CALIB = load_calibration()
DISTORTED = calibration_from_dict({
    **CALIB.model_dump(),
    "dist_left": [-0.28, 0.09, 0.0008, -0.0005, -0.01],
    "dist_right": [-0.26, 0.08, -0.0006, 0.0004, -0.01],
    "R": [[0.99998, 0.0, 0.00628], [0.0, 1.0, 0.0], [-0.00628, 0.0, 0.99998]],
    "T": [-0.0601, 0.0004, 0.0003],
    "K_right": [[503.0, 0.0, 322.0], [0.0, 502.0, 236.0], [0.0, 0.0, 1.0]],
})


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


def _poses(distance: float, n: int, seed: int, spread: float) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        pos = np.array([rng.uniform(-spread, spread) * distance, rng.uniform(-0.7, 0.7) * spread * distance,
                        distance])
        out.append(facing_pose(pos, yaw=rng.uniform(-0.6, 0.6), pitch=rng.uniform(-0.5, 0.5),
                               roll=rng.uniform(-np.pi, np.pi)))
    return out


@pytest.mark.parametrize("calib", [CALIB, DISTORTED], ids=["pinhole", "distorted"])
@pytest.mark.parametrize("distance", [0.5, 1.0, 1.5, 2.0])
def test_centre_within_1pct_of_range_and_normal_within_5deg(calib, distance):
    det = StereoMarkerDetector(calib)
    rng = np.random.default_rng(7)
    # off-centre views (up to ~±25° from the axis) so that the distortion matters
    for k, pose in enumerate(_poses(distance, 3, seed=int(distance * 10) + 100 * (calib is DISTORTED),
                                     spread=0.4)):
        left, right = render_stereo_pair(calib, pose, 7, 0.10, supersample=3, noise_std=2.0, rng=rng)
        res = det.analyse(left, right)
        assert [m.id for m in res.markers] == [7], (k, res.rejections)
        m = res.markers[0]
        centre, normal = pose[:3, 3], pose[:3, 2]
        assert np.linalg.norm(m.position - centre) < 0.01 * distance
        assert _angle_deg(m.normal, normal) < 5.0
        assert m.normal @ m.position < 0  # faces the camera
        assert abs(np.linalg.norm(m.normal) - 1) < 1e-9
        assert m.reprojection_error < 0.5
        assert abs(m.side_length - 0.10) < 0.10 * 0.10 * max(distance, 1.0)  # stereo only: weak at 2 m
        np.testing.assert_allclose(m.rotation.T @ m.rotation, np.eye(3), atol=1e-9)


def test_triangulation_only_without_marker_size():
    calib = calibration_from_dict({**CALIB.model_dump(), "marker_size": None})
    det = StereoMarkerDetector(calib)
    pose = facing_pose(np.array([0.05, -0.03, 1.0]), yaw=0.4, pitch=-0.2, roll=0.3)
    (m,) = det.detect(*render_stereo_pair(calib, pose, 3, 0.10))
    assert not m.used_known_size
    assert np.linalg.norm(m.position - pose[:3, 3]) < 0.01
    assert abs(m.side_length - 0.10) < 0.003
    np.testing.assert_allclose(m.corners_3d, marker_model(0.1) @ pose[:3, :3].T + pose[:3, 3], atol=0.01)


def test_different_ids_in_the_two_views_give_nothing():
    pose = facing_pose(np.array([0.0, 0.0, 1.2]), yaw=0.2)
    left, right = render_stereo_pair(CALIB, pose, 7, 0.10, right_marker_id=3)
    res = StereoMarkerDetector(CALIB).analyse(left, right)
    assert res.markers == []
    assert res.left_ids == [7] and res.right_ids == [3]
    assert {(r.id, r.reason) for r in res.rejections} == {(7, "left_only"), (3, "right_only")}


def test_id_filter():
    pose = facing_pose(np.array([0.0, 0.0, 1.2]))
    left, right = render_stereo_pair(CALIB, pose, 7, 0.10)
    det = StereoMarkerDetector(CALIB)
    assert det.detect(left, right, ids=[5]) == []
    assert [m.id for m in det.detect(left, right, ids=[7])] == [7]


def test_marker_seen_by_one_camera_only():
    # at the left edge of the right image's field: visible to the left camera only
    z = 0.6
    x = -(319.5 / 500.0) * z + 0.02  # just inside the left image's left border
    pose = facing_pose(np.array([x + 0.01, 0.0, z]))
    left, right = render_stereo_pair(CALIB, pose, 7, 0.05)
    res = StereoMarkerDetector(CALIB, StereoSettings(marker_size=0.05)).analyse(left, right)
    assert res.markers == []
    assert res.left_ids == [7] and res.right_ids == []
    assert res.rejections[0].reason == "left_only"


def test_views_that_disagree_are_rejected():
    pose = facing_pose(np.array([0.0, 0.0, 1.0]), yaw=0.3)
    left, right = render_stereo_pair(CALIB, pose, 7, 0.10)
    det = StereoMarkerDetector(CALIB)
    shifted = np.roll(right, 6, axis=0)  # 6 px vertical: off the epipolar lines
    res = det.analyse(left, shifted)
    assert res.markers == [] and res.rejections[0].reason == "epipolar"
    # a marker twice the configured size is rejected on size
    big = StereoMarkerDetector(CALIB, StereoSettings(marker_size=0.05))
    res = big.analyse(left, right)
    assert res.markers == [] and res.rejections[0].reason == "size"


def test_two_markers_sorted_by_id():
    a = render_stereo_pair(CALIB, facing_pose(np.array([-0.15, 0.0, 1.0])), 9, 0.10)
    b = render_stereo_pair(CALIB, facing_pose(np.array([0.15, 0.0, 1.0])), 2, 0.10)
    left = np.minimum(a[0], b[0])  # both markers on one background (their plates do not overlap)
    right = np.minimum(a[1], b[1])
    ms = StereoMarkerDetector(CALIB).detect(left, right)
    assert [m.id for m in ms] == [2, 9]
    assert ms[0].position[0] > 0.1 and ms[1].position[0] < -0.1


def test_image_checks():
    det = StereoMarkerDetector(CALIB)
    with pytest.raises(ValueError, match="calibration is 640x480"):
        det.detect(np.zeros((240, 320), np.uint8), np.zeros((240, 320), np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        det.detect(np.zeros((480, 640)), np.zeros((480, 640)))
    rgb = np.full((480, 640, 3), 128, np.uint8)
    assert det.detect(rgb, rgb) == []


def test_to_dict_is_json_ready():
    pose = facing_pose(np.array([0.0, 0.0, 1.0]))
    (m,) = StereoMarkerDetector(CALIB).detect(*render_stereo_pair(CALIB, pose, 7, 0.10))
    d = m.to_dict()
    assert set(d) >= {"id", "position", "normal", "reprojection_error"}
    assert all(isinstance(v, float) for v in d["position"] + d["normal"])
