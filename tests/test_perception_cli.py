"""``mission detect`` through a small argparse harness (the real parser belongs to mission/)."""

from __future__ import annotations

import argparse
import json
import struct
import zlib

import cv2
import numpy as np
import pytest

from aerohumanoid.perception.calibration import DEFAULT_CALIBRATION, load_calibration
from aerohumanoid.perception.detect_cli import register
from aerohumanoid.perception.synthetic import facing_pose, render_stereo_pair


def _main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="mission")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.fixture()
def pair(tmp_path):
    pose = facing_pose(np.array([0.1, -0.05, 1.2]), yaw=0.3, pitch=0.1)
    left, right = render_stereo_pair(load_calibration(), pose, 7, 0.10)
    lp, rp = tmp_path / "left.png", tmp_path / "right.png"
    cv2.imwrite(str(lp), left)
    cv2.imwrite(str(rp), right)
    return str(lp), str(rp), pose


def test_json_output(pair, capsys):
    lp, rp, pose = pair
    assert _main(["detect", lp, rp, "--calib", str(DEFAULT_CALIBRATION), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    (m,) = out["markers"]
    assert m["id"] == 7
    assert np.linalg.norm(np.array(m["position"]) - pose[:3, 3]) < 0.012
    assert np.array(m["normal"]) @ pose[:3, 2] > np.cos(np.radians(5))
    assert m["reprojection_error"] >= 0


def test_table_output(pair, capsys):
    lp, rp, _ = pair
    assert _main(["detect", lp, rp, "--calib", str(DEFAULT_CALIBRATION)]) == 0
    out = capsys.readouterr().out
    assert "id" in out.splitlines()[0] and "   7  " in out


def test_no_marker_is_an_empty_list(tmp_path, capsys):
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 140, np.uint8))
    assert _main(["detect", str(blank), str(blank), "--calib", str(DEFAULT_CALIBRATION), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {"markers": []}


def test_id_filter(pair, capsys):
    lp, rp, _ = pair
    assert _main(["detect", lp, rp, "--calib", str(DEFAULT_CALIBRATION), "--json", "--id", "3"]) == 0
    assert json.loads(capsys.readouterr().out) == {"markers": []}


def test_bad_image_exits_2(pair, tmp_path, capsys):
    lp, _, _ = pair
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"not a png")
    assert _main(["detect", lp, str(junk), "--calib", str(DEFAULT_CALIBRATION)]) == 2
    assert "junk.png: not a readable image" in capsys.readouterr().err
    assert _main(["detect", lp, str(tmp_path / "missing.png"), "--calib", str(DEFAULT_CALIBRATION)]) == 2
    assert "no such image file" in capsys.readouterr().err
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.zeros((240, 320), np.uint8))
    assert _main(["detect", lp, str(small), "--calib", str(DEFAULT_CALIBRATION)]) == 2
    assert "320x240 px, the calibration is 640x480" in capsys.readouterr().err


def test_bad_calibration_exits_2(pair, tmp_path, capsys):
    lp, rp, _ = pair
    bad = tmp_path / "bad.yaml"
    bad.write_text("image_size: [640, 480]\nK_left: [[1, 0], [0, 1]]\n")
    assert _main(["detect", lp, rp, "--calib", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml" in err and "K_left" in err and "K_right: Field required" in err
    assert _main(["detect", lp, rp, "--calib", str(tmp_path / "none.yaml")]) == 2
    assert "cannot read calibration" in capsys.readouterr().err


def test_calibration_that_is_a_device_exits_2_at_once(pair, capsys):
    lp, rp, _ = pair
    assert _main(["detect", lp, rp, "--calib", "/dev/zero"]) == 2
    assert "/dev/zero: cannot read calibration: not a regular file" in capsys.readouterr().err
    assert _main(["detect", "/dev/zero", rp, "--calib", str(DEFAULT_CALIBRATION)]) == 2
    assert "/dev/zero: not an image file (not a regular file)" in capsys.readouterr().err


def test_size_mismatch_names_the_image(pair, tmp_path, capsys):
    lp, _, _ = pair
    small = tmp_path / "small_right.png"
    cv2.imwrite(str(small), np.zeros((240, 320), np.uint8))
    assert _main(["detect", lp, str(small), "--calib", str(DEFAULT_CALIBRATION)]) == 2
    assert f"{small}: image is 320x240 px, the calibration is 640x480" in capsys.readouterr().err


def test_non_utf8_calibration_names_the_file(pair, tmp_path, capsys):
    lp, rp, _ = pair
    bad = tmp_path / "latin1.yaml"
    bad.write_bytes(DEFAULT_CALIBRATION.read_bytes() + b"# \xff\n")
    assert _main(["detect", lp, rp, "--calib", str(bad)]) == 2
    assert f"{bad}:" in capsys.readouterr().err


def _png_header_only(width: int, height: int) -> bytes:
    """A PNG of a few bytes whose header claims ``width`` x ``height`` grey pixels."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"\0" * 16)) + chunk(b"IEND", b""))


def test_image_claiming_more_pixels_than_opencv_decodes_exits_2_naming_it(pair, tmp_path, capsys):
    lp, _, _ = pair
    huge = tmp_path / "huge.png"
    huge.write_bytes(_png_header_only(60000, 60000))
    assert len(huge.read_bytes()) < 100
    assert _main(["detect", lp, str(huge), "--calib", str(DEFAULT_CALIBRATION)]) == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == (
        f"mission detect: error: {huge}: not a readable image (its header claims 60000x60000 px, more than "
        "OpenCV decodes)")


def test_negative_marker_id_is_refused(pair, capsys):
    lp, rp, _ = pair
    with pytest.raises(SystemExit) as exit_:
        _main(["detect", lp, rp, "--calib", str(DEFAULT_CALIBRATION), "--id", "3", "--id", "-1"])
    assert exit_.value.code == 2
    assert "argument --id: a marker id is 0 or more, got -1" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        _main(["detect", lp, rp, "--calib", str(DEFAULT_CALIBRATION), "--id", "seven"])
    assert "argument --id: not a whole number: 'seven'" in capsys.readouterr().err
    assert _main(["detect", lp, rp, "--calib", str(DEFAULT_CALIBRATION), "--json", "--id", "0", "--id", "7"]) == 0
    assert [m["id"] for m in json.loads(capsys.readouterr().out)["markers"]] == [7]
