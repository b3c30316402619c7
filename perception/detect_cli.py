"""``mission detect``: stereo ArUco detection on two image files (placeholder until perception lands)."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("detect", help="detect ArUco markers in a stereo pair of image files")
    p.add_argument("left")
    p.add_argument("right")
    p.add_argument("--calib", required=True)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=lambda args: (print("mission detect: not implemented yet"), 2)[1])
