"""``mission detect LEFT RIGHT --calib FILE [--json]``: stereo ArUco detection on two image files.

Exit codes: 0 ran (also when no marker is found: an empty list), 2 unreadable image or bad
calibration (a one-line message on stderr).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

from aerohumanoid.perception.calibration import CalibrationError, load_calibration
from aerohumanoid.perception.stereo import MarkerDetection, StereoMarkerDetector


def _read_image(path: str) -> np.ndarray:
    """(h, w) uint8 grey image; ValueError if it cannot be read."""
    if not Path(path).is_file():
        raise ValueError(f"{path}: no such image file")
    img = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise ValueError(f"{path}: not a readable image")
    return img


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
        left = _read_image(args.left)
        right = _read_image(args.right)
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
    p.add_argument("--id", type=int, action="append", metavar="ID",
                   help="only this marker id (repeatable)")
    p.set_defaults(func=run)


__all__ = ["register", "run"]
