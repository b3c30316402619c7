"""``mission design``: flight-unit orientation and clutch-angle analysis (placeholder)."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("design", help="flight-unit orientation and clutch-angle analysis (paper II-D/E)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--plot")
    p.add_argument("--robot")
    p.set_defaults(func=lambda args: (print("mission design: not implemented yet"), 2)[1])
