"""``mission urdf``: the robot model as URDF, for 3D viewers such as Foxglove (docs/recording.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from aerohumanoid.control.params import load_robot_params


def register(subparsers: argparse._SubParsersAction) -> None:
    """Register ``mission urdf`` (called by mission/cli.py)."""
    p = subparsers.add_parser("urdf", help="the robot model as URDF (for 3D viewers)")
    p.add_argument("-o", "--output", metavar="PATH", help="file to write (default: standard output)")
    p.add_argument("--robot", metavar="PARAMS",
                   help="robot parameter YAML: keys of control/robot.yaml replacing the packaged values")
    p.set_defaults(func=run)


add_parser = register


def _fail(message: str) -> int:
    print(f"mission urdf: error: {message}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    """Write the URDF; 0 on success, 2 on a bad robot file or an unwritable output."""
    from aerohumanoid.control.model import build_model
    from aerohumanoid.control.urdf import robot_urdf
    from aerohumanoid.mission.design_cli import ROBOT_FILE_ERRORS, robot_file_error, robot_file_inputs
    from aerohumanoid.mission.outputs import check_outputs

    path = args.robot
    from aerohumanoid.mission.errors import MissionInvalid
    from aerohumanoid.mission.language import load_robot_param_file

    try:
        params = load_robot_params() if path is None else load_robot_param_file(path)
    except MissionInvalid as e:  # every problem at its line
        print(e, file=sys.stderr)
        return 2
    except ROBOT_FILE_ERRORS as e:
        return _fail(robot_file_error(path, e))
    if args.output is not None and (refused := check_outputs(robot_file_inputs(path), {"-o": args.output})):
        return _fail(refused)  # never over an input (mission/outputs.py)
    text = robot_urdf(build_model(params))
    if not args.output:
        sys.stdout.write(text)
        return 0
    out = Path(args.output)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
    except OSError as e:
        return _fail(f"cannot write {out}: {e.strerror or e}")
    print(f"wrote {out}", file=sys.stderr)
    return 0
