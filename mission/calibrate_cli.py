"""``mission calibrate``: the head stereo camera's calibration file from images of a board.

    mission calibrate --left 'L*.png' --right 'R*.png' --board charuco --squares 7x5 \\
        --square 0.04 --marker 0.03 --dictionary DICT_4X4_50 -o calib.yaml [--json]

The left and right images are paired in sorted file-name order. Writes the calibration in the
format ``mission detect --calib`` and the robot file read (perception/calibration.py), and prints
the RMS reprojection error and the rectified epipolar error (docs/calibration.md).

Exit codes: 0 written; 2 bad arguments, unreadable or mismatched images, too few usable views
(the message says how many were found), or an unwritable output.
"""

from __future__ import annotations

import argparse
import glob
import json
import math
import sys
from pathlib import Path

from aerohumanoid.perception.calibrate import Board, CalibrateError, calibrate_stereo
from aerohumanoid.perception.calibration import CalibrationError, aruco_dictionary, save_calibration
from aerohumanoid.perception.detect_cli import read_image

MAX_VIEWS = 500
"""Most image pairs one run takes (a calibration needs tens; this bounds memory)."""


def _squares(text: str) -> tuple[int, int]:
    parts = text.lower().split("x")
    try:
        cols, rows = (int(v) for v in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected COLSxROWS like 7x5, got {text!r}") from None
    if not (2 <= cols <= 100 and 2 <= rows <= 100):
        raise argparse.ArgumentTypeError(f"columns and rows must be 2..100, got {text!r}")
    return cols, rows


def _length(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(v) and 0.001 <= v <= 1.0):
        raise argparse.ArgumentTypeError(f"must be a length in m between 0.001 and 1, got {text!r}")
    return v


def _views(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if not 3 <= v <= MAX_VIEWS:
        raise argparse.ArgumentTypeError(f"must be 3..{MAX_VIEWS}, got {v}")
    return v


def _files(patterns: list[str], side: str) -> list[str]:
    """Sorted files matching the patterns (a plain name that exists counts as itself)."""
    out: set[str] = set()
    for pat in patterns:
        hits = glob.glob(pat)
        if not hits:
            raise ValueError(f"--{side} {pat!r}: no such file")
        out.update(hits)
    files = sorted(out)
    if len(files) > MAX_VIEWS:
        raise ValueError(f"--{side}: {len(files)} files, at most {MAX_VIEWS}")
    return files


def _report(res_summary: dict, output: str) -> str:
    s = res_summary
    lines = [f"used {s['views_used']} of {s['views_total']} views"]
    for r in s["rejected"]:
        lines.append(f"  skipped: {r['reason']}")
    for side in ("left", "right"):
        c = s["cameras"][side]
        lines.append(f"{side:>5}: " + "  ".join(
            f"{n} {c[n]:.2f}" + (f" ±{c[n + '_std']:.2f}" if n + "_std" in c else "") for n in ("fx", "fy", "cx", "cy"))
            + " px")
    lines.append(f"baseline {s['baseline'] * 1000:.2f} mm")
    lines.append(f"RMS reprojection error: {s['rms_stereo']:.3f} px stereo "
                 f"(left {s['rms_left']:.3f}, right {s['rms_right']:.3f})")
    lines.append(f"rectified epipolar error: {s['epipolar_error']:.3f} px (mean |y_left - y_right|)")
    lines.append(f"wrote {output}")
    return "\n".join(lines)


def _output_problem(out: str | Path, lefts: list[str], rights: list[str]) -> str | None:
    """Why ``-o`` cannot be written (an input image, also through a link; a directory or device;
    unwritable), probed before the calibration runs as ``mission run`` probes its outputs, or None."""
    from aerohumanoid.mission.outputs import check_outputs

    inputs: dict[str, str | Path] = {f"--{side} image {i + 1}": f
                                     for side, files in (("left", lefts), ("right", rights))
                                     for i, f in enumerate(files)}
    return check_outputs(inputs, {"-o": out})


def run(args: argparse.Namespace) -> int:
    """The ``calibrate`` command; returns the exit code."""
    def fail(message: str) -> int:
        print(f"mission calibrate: error: {message}", file=sys.stderr)
        return 2

    out = Path(args.output)
    if args.board == "charuco" and args.marker is None:
        return fail("--board charuco needs --marker (the side of its markers, m)")
    try:
        aruco_dictionary(args.dictionary)
    except KeyError:
        return fail(f"unknown ArUco dictionary {args.dictionary!r} (expected a cv2.aruco name like DICT_4X4_50)")
    try:
        board = Board(args.board, args.squares, args.square, args.marker if args.board == "charuco" else None,
                      args.dictionary)
        lefts, rights = _files(args.left, "left"), _files(args.right, "right")
        if len(lefts) != len(rights):
            return fail(f"{len(lefts)} left images but {len(rights)} right images (they are paired in "
                        "sorted name order)")
        problem = _output_problem(args.output, lefts, rights)
        if problem:  # before any image is read: not an input, not a device, writable
            return fail(problem)
        pairs = [(read_image(a), read_image(b)) for a, b in zip(lefts, rights, strict=True)]
        res = calibrate_stereo(pairs, board, names=[f"{a} / {b}" for a, b in zip(lefts, rights, strict=True)],
                               min_views=args.min_views, marker_size=args.marker_size,
                               distortion=args.distortion)
    except (ValueError, CalibrateError, CalibrationError) as err:
        return fail(str(err))
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        save_calibration(res.calibration, out)
    except OSError as err:
        return fail(f"cannot write {out}: {err.strerror or err}")
    summary = res.summary()
    if args.json:
        print(json.dumps({**summary, "output": str(out)}))
    else:
        print(_report(summary, str(out)))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``calibrate`` sub-command to a ``mission`` argument parser (sets ``func``)."""
    p = subparsers.add_parser(
        "calibrate", help="calibrate the head stereo camera from images of a ChArUco board or chessboard",
        description="Calibrate the head stereo camera from pairs of images of a board and write the "
                    "calibration file that 'mission detect --calib' and the robot file read.")
    p.add_argument("--left", nargs="+", required=True, metavar="GLOB", help="left images (quote the pattern)")
    p.add_argument("--right", nargs="+", required=True, metavar="GLOB", help="right images, paired by sorted name")
    p.add_argument("--board", choices=("charuco", "chessboard"), default="charuco", help="board kind (charuco)")
    p.add_argument("--squares", type=_squares, required=True, metavar="COLSxROWS", help="squares, e.g. 7x5")
    p.add_argument("--square", type=_length, required=True, metavar="M", help="side of a square, m")
    p.add_argument("--marker", type=_length, metavar="M", help="side of a ChArUco marker, m")
    p.add_argument("--dictionary", default="DICT_4X4_50", help="the board's ArUco dictionary, also written to "
                   "the file for 'mission detect' (DICT_4X4_50)")
    p.add_argument("--marker-size", type=_length, metavar="M",
                   help="side of the mission's markers, m, written to the file as marker_size")
    p.add_argument("--distortion", choices=("full", "radial", "none"), default="full",
                   help="lens model: full (k1 k2 p1 p2 k3, default), radial (k1 k2 k3), none")
    p.add_argument("--min-views", type=_views, default=8, metavar="N", help="fewest usable views accepted (8)")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="calibration YAML to write")
    p.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    p.set_defaults(func=run)


__all__ = ["register", "run"]
