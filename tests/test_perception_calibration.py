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
    ({"marker_size": -0.1}, "marker_size: marker_size must be between 0.001 and 10.0 m"),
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


# ---- values no camera has and files that are not calibrations ------------------------


def _k(fx: float, fy: float | None = None, cx: float = 319.5, cy: float = 239.5) -> list:
    return [[fx, 0, cx], [0, fx if fy is None else fy, cy], [0, 0, 1]]


@pytest.mark.parametrize(("change", "message"), [
    ({"marker_size": True}, "marker_size: marker_size must hold numbers, got True"),
    ({"marker_size": 1e-5}, "marker_size: marker_size must be between 0.001 and 10.0 m"),
    ({"K_left": _k(1e-300)}, "K_left: focal lengths fx=1e-300, fy=1e-300 px are not a camera's at 640x480"),
    ({"K_right": _k(1e308)}, "K_right: focal lengths fx=1e\\+308"),
    ({"K_left": _k(500, 100)}, "K_left: fy/fx = 0.2 is not a pixel aspect"),
    ({"K_left": _k(500, cx=900)}, "K_left: principal point \\(900, 239.5\\) px is off the 640x480 image"),
    ({"K_left": [[500, 0, 319.5], [0, True, 239.5], [0, 0, 1]]}, "K_left: intrinsic matrix must hold numbers"),
    ({"T": [-1e-5, 0, 0]}, "T: baseline \\|T\\| = 1e-05 m is not a stereo camera's \\(0.001..10.0 m\\)"),
    ({"T": [-100, 0, 0]}, "T: baseline \\|T\\| = 100 m"),
    ({"T": [True, 0, 0]}, "T: T must hold numbers"),
    ({"image_size": [True, 480]}, "image_size: image_size must hold numbers"),
    ({"image_size": [64000, 480]}, "image_size: image_size must be \\[w, h\\] with each 16..16384 px"),
    ({"dist_left": [1e6, 0, 0, 0, 0]}, "dist_left: distortion coefficients must be within ±1000"),
])
def test_implausible_cameras_are_refused(change, message):
    with pytest.raises(CalibrationError, match="^calib.yaml: " + message):
        calibration_from_dict({**_base(), **change}, "calib.yaml")


def test_values_at_the_edge_of_plausible_are_kept():
    c = calibration_from_dict({**_base(), "T": [-0.001, 0, 0], "marker_size": 0.001,
                               "K_left": _k(0.05 * 640), "K_right": _k(100 * 640)}, "c.yaml")
    assert c.baseline == pytest.approx(0.001)


def test_file_errors_give_file_line_and_column(tmp_path):
    text = DEFAULT_CALIBRATION.read_text()
    bad = tmp_path / "c.yaml"
    bad.write_text(text.replace("marker_size: 0.10", "marker_size: true"))
    line = next(i for i, ln in enumerate(bad.read_text().splitlines(), 1) if ln.startswith("marker_size"))
    with pytest.raises(CalibrationError, match=f"^{bad}:{line}:14: marker_size: marker_size must hold numbers"):
        load_calibration(bad)
    bad.write_text(text.replace("K_left: [[500.0,", "K_left: [[1.0e-300,"))
    line = next(i for i, ln in enumerate(bad.read_text().splitlines(), 1) if ln.startswith("K_left"))
    with pytest.raises(CalibrationError, match=f"^{bad}:{line}:9: K_left: focal lengths"):
        load_calibration(bad)
    bad.write_text("image_size: [640, 480\nK_left: 1\n")
    with pytest.raises(CalibrationError, match=f"^{bad}:2:7: not valid YAML"):
        load_calibration(bad)


def test_non_utf8_file_is_named_with_its_line(tmp_path):
    bad = tmp_path / "latin1.yaml"
    bad.write_bytes(b"image_size: [640, 480]\n# caf\xe9\n")
    with pytest.raises(CalibrationError, match=f"^{bad}:2:6: not UTF-8 text \\(byte 0xe9\\)"):
        load_calibration(bad)


def test_devices_directories_and_huge_files_are_not_read(tmp_path):
    with pytest.raises(CalibrationError, match="^/dev/zero: cannot read calibration: not a regular file"):
        load_calibration("/dev/zero")
    with pytest.raises(CalibrationError, match="cannot read calibration: a directory"):
        load_calibration(tmp_path)
    big = tmp_path / "big.yaml"
    big.write_bytes(b"#" * ((1 << 20) + 1))
    with pytest.raises(CalibrationError, match=f"^{big}: cannot read calibration: 1048577 bytes, more than 1048576"):
        load_calibration(big)
    import os

    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)  # opening it would block: it must be refused unopened
    with pytest.raises(CalibrationError, match="not a regular file"):
        load_calibration(fifo)


def test_a_key_given_twice_is_an_error_at_the_second(tmp_path):
    """YAML keeps the last of two: a second T would silently replace the stereo baseline."""
    from aerohumanoid.perception.calibration import DEFAULT_CALIBRATION, CalibrationError, load_calibration

    text = DEFAULT_CALIBRATION.read_text()
    line = next(i for i, ln in enumerate(text.splitlines(), 1) if ln.startswith("T:"))
    f = tmp_path / "twice.yaml"
    f.write_text(text + "T: [-0.05, 0.0, 0.0]\n")
    with pytest.raises(CalibrationError) as e:
        load_calibration(f)
    assert e.value.problems == [(len(text.splitlines()) + 1, 1, "'T' is given twice")], (line, e.value.problems)
