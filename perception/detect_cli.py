"""``mission detect LEFT RIGHT --calib FILE [--json]``: stereo ArUco detection on two image files.

Exit codes: 0 ran (also when no marker is found: an empty list), 2 unreadable image or bad
calibration (a one-line message on stderr).
"""

from __future__ import annotations

import argparse
import json
import stat
import struct
import sys
from pathlib import Path

import cv2
import numpy as np

from aerohumanoid.mission.argtypes import whole_number
from aerohumanoid.perception.calibration import CalibrationError, load_calibration
from aerohumanoid.perception.stereo import MarkerDetection, StereoMarkerDetector

MAX_IMAGE_BYTES = 256 << 20
"""Largest image file read (a 4K PNG is ~25 MB); larger ones, devices and FIFOs are refused unread."""


def read_image(path: str, max_bytes: int = MAX_IMAGE_BYTES) -> np.ndarray:
    """(h, w) uint8 grey image from a regular file of at most ``max_bytes``; ValueError naming the
    file if it cannot be read (a device such as /dev/zero is refused before it is opened)."""
    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        raise ValueError(f"{path}: no such image file") from None
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"{path}: not an image file ({'a directory' if p.is_dir() else 'not a regular file'})")
    if st.st_size > max_bytes:
        raise ValueError(f"{path}: {st.st_size} bytes, more than {max_bytes} (not a camera image)")
    try:
        with open(p, "rb") as f:
            raw = f.read(max_bytes + 1)
    except OSError as err:
        raise ValueError(f"{path}: cannot read: {err.strerror or err}") from None
    try:
        img = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_GRAYSCALE) if 0 < len(raw) <= max_bytes else None
    except cv2.error as err:  # OpenCV refuses e.g. a header claiming more pixels than it decodes
        raise ValueError(f"{path}: not a readable image ({_refusal(raw, err)})") from None
    if img is None:
        raise ValueError(f"{path}: not a readable image")
    return img


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _refusal(raw: bytes, err: cv2.error) -> str:
    """Why OpenCV refused to decode ``raw``, in words (its size when the header gives one)."""
    text = str(getattr(err, "err", "") or err).strip()
    if "CV_IO_MAX_IMAGE" not in text:
        return f"OpenCV: {text.splitlines()[-1] if text else 'decoding failed'}"
    if raw.startswith(_PNG_SIGNATURE) and raw[12:16] == b"IHDR" and len(raw) >= 24:
        w, h = struct.unpack(">II", raw[16:24])
        return f"its header claims {w}x{h} px, more than OpenCV decodes"
    return "its header claims more pixels than OpenCV decodes"


_marker_id = whole_number(0, rule="a marker id is 0 or more")
"""An ``--id``: ArUco ids count from 0."""


def _check_size(path: str, img: np.ndarray, size: tuple[int, int]) -> None:
    w, h = size
    if img.shape != (h, w):
        raise ValueError(f"{path}: image is {img.shape[1]}x{img.shape[0]} px, the calibration is {w}x{h}")


def _table(markers: list[MarkerDetection]) -> str:
    if not markers:
        return "no markers found"
    lines = [f"{'id':>4}  {'x [m]':>8} {'y [m]':>8} {'z [m]':>8}  {'nx':>6} {'ny':>6} {'nz':>6}  "
             f"{'range [m]':>9}  {'side [m]':>8}  {'reproj [px]':>11}"]
    for m in markers:
        x, y, z = m.position
        nx, ny, nz = m.normal
        lines.append(f"{m.id:>4}  {x:8.4f} {y:8.4f} {z:8.4f}  {nx:6.3f} {ny:6.3f} {nz:6.3f}  "
                     f"{m.distance:9.4f}  {m.side_length:8.4f}  {m.reprojection_error:11.3f}")
    lines.append("(left camera frame: x right, y down, z forward)")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """The ``detect`` command; returns the exit code."""
    try:
        calib = load_calibration(args.calib)
        left = read_image(args.left)
        right = read_image(args.right)
        _check_size(args.left, left, calib.image_size)
        _check_size(args.right, right, calib.image_size)
        detector = StereoMarkerDetector(calib)
        markers = detector.detect(left, right, ids=args.id or None)
    except (CalibrationError, ValueError) as err:
        print(f"mission detect: error: {err}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps({"markers": [m.to_dict() for m in markers]}))
    else:
        print(_table(markers))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``detect`` sub-command to a ``mission`` argument parser (sets ``func``)."""
    p = subparsers.add_parser(
        "detect", help="detect ArUco markers in a stereo pair of image files",
        description="Detect ArUco markers in a stereo pair and print each marker's centre and normal "
                    "in the left camera frame (x right, y down, z forward; metres).")
    p.add_argument("left", help="left image file")
    p.add_argument("right", help="right image file")
    p.add_argument("--calib", required=True, metavar="FILE", help="stereo calibration YAML")
    p.add_argument("--json", action="store_true",
                   help='print {"markers": [{"id", "position", "normal", "reprojection_error", ...}]}')
    p.add_argument("--id", type=_marker_id, action="append", metavar="ID",
                   help="only this marker id (repeatable)")
    p.set_defaults(func=run)


__all__ = ["MAX_IMAGE_BYTES", "read_image", "register", "run"]
