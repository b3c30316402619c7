"""The stereo calibration file: the shipped default, round trip, and every kind of error."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from aerohumanoid.perception.calibration import (
    DEFAULT_CALIBRATION,
    CalibrationError,
    calibration_from_dict,
    load_calibration,
    save_calibration,
    undistort_points,
)


def test_default_head_camera():
    c = load_calibration()
    assert c.image_size == (640, 480)
    assert c.dictionary == "DICT_4X4_50" and c.marker_size == 0.10
    assert c.baseline == pytest.approx(0.06)
    np.testing.assert_allclose(c.k_left, [[500, 0, 319.5], [0, 500, 239.5], [0, 0, 1]])
    # a point 2 m ahead: 15 px of disparity, right image shifted left
    x = np.array([0.1, 0.05, 2.0, 1.0])
    ul, ur = c.projection_left @ x, c.projection_right @ x
    assert ul[0] / ul[2] - ur[0] / ur[2] == pytest.approx(15.0)
    # epipolar constraint for the ideal projections
    hl, hr = ul / ul[2], ur / ur[2]
    assert abs(hr @ c.fundamental @ hl) < 1e-9


def test_round_trip(tmp_path):
    c = load_calibration(DEFAULT_CALIBRATION)
    path = tmp_path / "c.yaml"
    save_calibration(c, path)
    assert load_calibration(path) == c


def test_scaled_keeps_pixel_centres():
    k2 = load_calibration().scaled(2).k_left
    assert k2[0, 0] == 1000 and k2[0, 2] == pytest.approx((319.5 + 0.5) * 2 - 0.5)


def _base() -> dict:
    return yaml.safe_load(DEFAULT_CALIBRATION.read_text())


@pytest.mark.parametrize(("change", "message"), [
    ({"K_left": [[500, 0], [0, 500]]}, "K_left: intrinsic matrix must be 3x3"),
    ({"K_right": [[-5, 0, 1], [0, 5, 1], [0, 0, 1]]}, "K_right: focal lengths must be positive"),
    ({"dist_left": [0.1, 0.2, 0.3]}, "dist_left: distortion must have one of"),
    ({"R": [[1, 0, 0], [0, 1, 0], [0, 0, 2]]}, "R: R must be a rotation matrix"),
    ({"T": [0, 0, 0]}, "the two cameras coincide"),
    ({"T": [1, 2]}, "T: T must be 3 finite numbers"),
    ({"dictionary": "DICT_4X4_51"}, "unknown ArUco dictionary 'DICT_4X4_51'"),
    ({"marker_size": -0.1}, "marker_size: marker_size must be positive"),
    ({"baseline": 0.06}, "baseline: unknown key"),
    ({"image_size": [640]}, "image_size"),
])
def test_errors(change, message):
    with pytest.raises(CalibrationError, match="^calib.yaml: .*" + message.replace("[", r"\[")):
        calibration_from_dict({**_base(), **change}, "calib.yaml")


def test_missing_keys_are_all_reported():
    with pytest.raises(CalibrationError) as err:
        calibration_from_dict({"image_size": [640, 480]}, "c.yaml")
    for key in ("K_left", "K_right", "R", "T"):
        assert f"{key}: Field required" in str(err.value)


def test_file_errors(tmp_path):
    with pytest.raises(CalibrationError, match="cannot read calibration"):
        load_calibration(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("image_size: [640, 480\n")
    with pytest.raises(CalibrationError, match="not valid YAML"):
        load_calibration(bad)
    bad.write_text("- 1\n- 2\n")
    with pytest.raises(CalibrationError, match="expected a mapping"):
        load_calibration(bad)


def test_undistort_points_inverts_distortion():
    import cv2

    k = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    d = np.array([-0.3, 0.1, 0.001, -0.001, -0.02])
    ideal = np.array([[10.0, 10.0], [630, 470], [320, 240], [100, 400]])
    norm = (ideal - k[:2, 2]) / 500.0
    distorted, _ = cv2.projectPoints(np.hstack([norm, np.ones((4, 1))]), np.zeros(3), np.zeros(3), k, d)
    np.testing.assert_allclose(undistort_points(distorted.reshape(-1, 2), k, d), ideal, atol=1e-4)
