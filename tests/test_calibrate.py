"""``mission calibrate`` on views rendered by the simulated head camera recovers that camera.

A ChArUco board (10x7 squares of 30 mm, 22 mm markers) and a chessboard are printed as textured
quads in PyBullet and shown to the standing robot's head camera (worlds/calib_views.py) at seeded
poses; the views are ``SimRobot.stereo_images()`` written to PNG files, and the real CLI
calibrates from the files. The truth is perception/head_camera.yaml (fx = fy = 500 px,
cx = 319.5, cy = 239.5, 60 mm baseline, no distortion: TinyRenderer has none).

Measured (``python bench/bench_calibrate.py --views 16 --squares 10x7 --square 0.03 --marker 0.022``,
seeds 0-3): focal length within 0.2 %, principal point within 1.3 px, baseline within 0.05 mm, RMS
under 0.3 px, rectified epipolar error under 0.12 px. Asserted with margin below for 16 views.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from aerohumanoid.control.params import load_robot_params
from aerohumanoid.mission.cli import main
from aerohumanoid.perception.calibration import load_calibration
from aerohumanoid.worlds.calib_views import CalibrationRig, board_poses, charuco_image, chessboard_image
from aerohumanoid.worlds.world import create

TRUTH = load_calibration()
SQUARE, MARKER = 0.03, 0.022
CHARUCO = (10, 7)
pytestmark = pytest.mark.xdist_group("calibrate")  # one worker renders the views (7-8 s), not each


def _write(pairs, folder, prefix):
    folder.mkdir(parents=True, exist_ok=True)
    for i, (left, right) in enumerate(pairs):
        cv2.imwrite(str(folder / f"{prefix}L{i:02d}.png"), cv2.cvtColor(left, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(folder / f"{prefix}R{i:02d}.png"), cv2.cvtColor(right, cv2.COLOR_RGB2BGR))


@pytest.fixture(scope="module")
def views(tmp_path_factory):
    folder = tmp_path_factory.mktemp("views")
    robot = create("flat", {}, load_robot_params(), seed=3, camera=TRUTH)
    try:
        margin = SQUARE / 2
        size = (CHARUCO[0] * SQUARE + 2 * margin, CHARUCO[1] * SQUARE + 2 * margin)
        charuco = CalibrationRig(robot, charuco_image(CHARUCO, TRUTH.dictionary, MARKER / SQUARE), *size)
        cam = charuco.camera_pose()
        poses = board_poses(cam, TRUTH.k_left, TRUTH.image_size, 16, np.random.default_rng(7))
        _write(charuco.views(poses), folder, "c")
        chess = CalibrationRig(robot, chessboard_image((8, 6)), 8 * 0.04 + 0.04, 6 * 0.04 + 0.04)  # 40 mm squares
        poses = board_poses(cam, TRUTH.k_left, TRUTH.image_size, 10, np.random.default_rng(8),
                            distance=(0.5, 0.7), tilt=0.6, spread=0.15)
        _write(chess.views(poses), folder, "s")
    finally:
        robot.close()
    return folder


def _calibrate(capsys, *args):
    code = main(["calibrate", *args])
    out = capsys.readouterr()
    return code, out.out, out.err


def _charuco_args(folder, out):
    return ["--left", str(folder / "cL*.png"), "--right", str(folder / "cR*.png"), "--board", "charuco",
            "--squares", "10x7", "--square", "0.03", "--marker", "0.022", "--dictionary", "DICT_4X4_50",
            "-o", str(out)]


def _assert_recovers_the_camera(calib, focal_pct, pp_px, baseline_mm):
    for k, k_true in ((calib.k_left, TRUTH.k_left), (calib.k_right, TRUTH.k_right)):
        assert abs(k[0, 0] / k_true[0, 0] - 1) < focal_pct / 100, k
        assert abs(k[1, 1] / k_true[1, 1] - 1) < focal_pct / 100, k
        assert np.abs(k[:2, 2] - k_true[:2, 2]).max() < pp_px, k
    assert abs(calib.baseline - TRUTH.baseline) < baseline_mm / 1000, calib.T
    np.testing.assert_allclose(calib.t / calib.baseline, [-1, 0, 0], atol=0.01)  # right camera to the right
    assert np.degrees(np.linalg.norm(cv2.Rodrigues(calib.r)[0])) < 0.3  # parallel cameras


def test_charuco_calibration_recovers_the_simulated_head_camera(views, tmp_path, capsys):
    out = tmp_path / "calib.yaml"
    code, stdout, err = _calibrate(capsys, *_charuco_args(views, out), "--marker-size", "0.1", "--json")
    assert code == 0, err
    report = json.loads(stdout)
    assert report["views_used"] >= 14 and report["views_total"] == 16
    assert report["rms_stereo"] < 0.4 and report["rms_left"] < 0.4 and report["rms_right"] < 0.4
    assert report["epipolar_error"] < 0.2
    assert report["cameras"]["left"]["cx_std"] < 2.0  # what OpenCV thinks the views pin down
    calib = load_calibration(out)  # the file mission detect and the robot file read
    assert calib.dictionary == "DICT_4X4_50" and calib.marker_size == 0.1
    assert report["baseline"] == pytest.approx(calib.baseline, abs=1e-6)
    _assert_recovers_the_camera(calib, focal_pct=0.5, pp_px=2.0, baseline_mm=0.3)


def test_text_report(views, tmp_path, capsys):
    out = tmp_path / "c.yaml"
    code, stdout, _ = _calibrate(capsys, *_charuco_args(views, out), "--distortion", "radial")
    assert code == 0
    assert "RMS reprojection error:" in stdout and "rectified epipolar error:" in stdout
    assert f"wrote {out}" in stdout
    calib = load_calibration(out)
    assert calib.dist_left[2:4] == (0.0, 0.0)  # no tangential terms in the radial model
    _assert_recovers_the_camera(calib, focal_pct=0.5, pp_px=2.0, baseline_mm=0.3)


def test_chessboard_calibration(views, tmp_path, capsys):
    out = tmp_path / "chess.yaml"
    code, stdout, err = _calibrate(capsys, "--left", str(views / "sL*.png"), "--right", str(views / "sR*.png"),
                                   "--board", "chessboard", "--squares", "8x6", "--square", "0.04",
                                   "--min-views", "6", "--distortion", "radial", "-o", str(out), "--json")
    assert code == 0, err
    assert json.loads(stdout)["views_used"] >= 6
    _assert_recovers_the_camera(load_calibration(out), focal_pct=1.0, pp_px=4.0, baseline_mm=1.0)


def test_too_few_usable_views_is_refused_with_the_count(views, tmp_path, capsys):
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 200, np.uint8))
    lefts = [str(views / f"cL{i:02d}.png") for i in range(3)] + [str(blank)]
    rights = [str(views / f"cR{i:02d}.png") for i in range(3)] + [str(blank)]
    out = tmp_path / "c.yaml"
    code, _, err = _calibrate(capsys, "--left", *lefts, "--right", *rights, "--squares", "10x7", "--square", "0.03",
                              "--marker", "0.022", "-o", str(out))
    assert code == 2
    assert "found 3 usable views of 4 (need at least 8)" in err
    assert not out.exists()


def test_bad_inputs_exit_2_with_a_message(views, tmp_path, capsys):
    out = str(tmp_path / "c.yaml")
    base = ["--squares", "10x7", "--square", "0.03", "--marker", "0.022", "-o", out]
    code, _, err = _calibrate(capsys, "--left", str(views / "cL*.png"), "--right", str(views / "cR0*.png"), *base)
    assert code == 2 and "16 left images but 10 right images" in err
    code, _, err = _calibrate(capsys, "--left", str(tmp_path / "none*.png"), "--right", str(views / "cR*.png"), *base)
    assert code == 2 and "no such file" in err
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.zeros((240, 320), np.uint8))
    code, _, err = _calibrate(capsys, "--left", str(views / "cL00.png"), str(views / "cL01.png"),
                              "--right", str(views / "cR00.png"), str(small), *base)
    assert code == 2 and f"{small} (right): image is 320x240 px, the first image is 640x480" in err
    code, _, err = _calibrate(capsys, "--left", "/dev/zero", "--right", str(views / "cR00.png"), *base)
    assert code == 2 and "/dev/zero: not an image file" in err
    code, _, err = _calibrate(capsys, "--left", str(views / "cL*.png"), "--right", str(views / "cR*.png"),
                              "--squares", "10x7", "--square", "0.03", "-o", out)
    assert code == 2 and "--board charuco needs --marker" in err
    code, _, err = _calibrate(capsys, "--left", "a", "--right", "b", "--squares", "7by5", "--square", "0.04",
                              "-o", out)
    assert code == 2 and "expected COLSxROWS like 7x5" in err
    code, _, err = _calibrate(capsys, *_charuco_args(views, tmp_path / "x.yaml"), "--dictionary", "DICT_4X4_51")
    assert code == 2 and "unknown ArUco dictionary 'DICT_4X4_51'" in err
    code, _, err = _calibrate(capsys, *_charuco_args(views, tmp_path))
    assert code == 2 and "it is a directory" in err


def _copies(views: Path, folder: Path, n: int) -> Path:
    """The first ``n`` ChArUco pairs copied into ``folder`` (a test may lose them)."""
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        for side in "LR":
            shutil.copy(views / f"c{side}{i:02d}.png", folder / f"c{side}{i:02d}.png")
    return folder


def test_output_that_is_an_input_image_is_refused_before_the_calibration(views, tmp_path, capsys):
    folder = _copies(views, tmp_path / "v", 4)
    image = folder / "cL03.png"
    before = image.read_bytes()
    (folder / "hard.yaml").hardlink_to(folder / "cR01.png")
    (folder / "sym.yaml").symlink_to(image)
    for out, what in ((image, "--left image 4"), (folder / "hard.yaml", "--right image 2"),
                      (folder / "sym.yaml", "--left image 4")):
        code, stdout, err = _calibrate(capsys, *_charuco_args(folder, out), "--min-views", "3")
        assert code == 2, stdout
        assert f"-o {out} is {what} (" in err and "writing it would destroy it" in err
    assert image.read_bytes() == before and (folder / "cR01.png").read_bytes() == (views / "cR01.png").read_bytes()


def test_unwritable_output_is_refused_before_any_image_is_read(tmp_path, capsys):
    junk = tmp_path / "L0.png"
    junk.write_bytes(b"not an image: reading it would fail")
    args = ["--left", str(junk), "--right", str(junk), "--squares", "10x7", "--square", "0.03", "--marker", "0.022"]
    for out in ("/dev/null", "/dev/full"):
        code, stdout, err = _calibrate(capsys, *args, "-o", out)
        assert code == 2 and f"wrote {out}" not in stdout
        assert f"cannot write -o {out}: it is not a regular file (a device, pipe or socket)" in err
        assert "not a readable image" not in err  # refused before the images were read
    code, _, err = _calibrate(capsys, *args, "-o", str(junk / "c.yaml"))
    assert code == 2 and "a folder on its path is a file" in err
    if os.geteuid() != 0:  # root writes into a read-only folder
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o555)
        code, _, err = _calibrate(capsys, *args, "-o", str(ro / "c.yaml"))
        assert code == 2 and f"cannot write -o {ro / 'c.yaml'}: Permission denied" in err


def test_chessboard_smaller_than_opencv_takes_is_refused(tmp_path, capsys):
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 200, np.uint8))
    args = ["--left", str(blank), "--right", str(blank), "--board", "chessboard", "--square", "0.04",
            "-o", str(tmp_path / "c.yaml")]
    for squares in ("2x2", "3x8", "8x3"):
        code, _, err = _calibrate(capsys, *args, "--squares", squares)
        assert code == 2 and "internal error" not in err, err
        assert f"a chessboard needs at least 4x4 squares (OpenCV finds its interior corners only on a grid of " \
               f"at least 3x3), got {squares}" in err
    code, _, err = _calibrate(capsys, *args, "--squares", "4x4")  # the smallest OpenCV takes: looked for
    assert code == 2 and "found 0 usable views of 1" in err


def _png_header_only(width: int, height: int) -> bytes:
    """A PNG of a few bytes whose header claims ``width`` x ``height`` grey pixels."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"\0" * 16)) + chunk(b"IEND", b""))


def test_image_claiming_more_pixels_than_opencv_decodes_is_named(tmp_path, capsys):
    huge = tmp_path / "L00.png"
    huge.write_bytes(_png_header_only(60000, 60000))
    code, _, err = _calibrate(capsys, "--left", str(huge), "--right", str(huge), "--squares", "10x7",
                              "--square", "0.03", "--marker", "0.022", "-o", str(tmp_path / "c.yaml"))
    assert code == 2 and "internal error" not in err, err
    assert err.strip().splitlines()[-1] == (f"mission calibrate: error: {huge}: not a readable image (its header "
                                            "claims 60000x60000 px, more than OpenCV decodes)")
