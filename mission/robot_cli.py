"""``mission sitl``, ``mission stop`` and ``mission run --robot`` (docs/robot.md)."""

from __future__ import annotations

import argparse
import re
import socket
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from aerohumanoid.mission.argtypes import real_number, seed
from aerohumanoid.mission.errors import MissionInvalid, one_line
from aerohumanoid.worlds.sitl.limits import (
    BATTERY_MAX,
    CAMERA_FPS_MAX,
    CAMERA_FPS_MIN,
    ROBOT_BODY,
    profile_temporary,
)


def _err(message: str) -> None:
    print(f"mission: error: {one_line(message)}", file=sys.stderr)


_battery = real_number(0.0, BATTERY_MAX, f"must be a battery voltage from 0 to {BATTERY_MAX:g} V")
_camera_fps = real_number(CAMERA_FPS_MIN, CAMERA_FPS_MAX, f"must be from {CAMERA_FPS_MIN:g} to {CAMERA_FPS_MAX:g} fps")
_duration = real_number(0.0, None, "must be a finite number of seconds, 0 or more")


def _listen(text: str) -> tuple[str, int]:
    m = re.fullmatch(r"udp:([^:]+):(\d+)", text)
    if not m or int(m.group(2)) > 65535:
        raise argparse.ArgumentTypeError(f"expected udp:HOST:PORT, got {text!r}")
    return m.group(1), int(m.group(2))


def _key(text: str) -> str:
    if not re.fullmatch(r"[0-9a-fA-F]{64}", text):
        raise argparse.ArgumentTypeError("a signing key is 64 hex digits")
    return text


_PARAM_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")


def world_params_of(world: str, pairs: Sequence[str]) -> tuple[dict[str, Any] | None, str | None]:
    """The world parameters of ``--world-param KEY=VALUE`` pairs, checked by the world's model (what a
    mission's ``world_params:`` would be): KEY a dot path into them (``marker.position``), VALUE one
    YAML scalar or list read as a ``--set`` value is. (params, None), or (None, why not) in one line."""
    from pydantic import ValidationError

    from aerohumanoid.mission.strict import coercions
    from aerohumanoid.mission.yamlnodes import value_of
    from aerohumanoid.worlds.registry import WORLD_PARAMS, check_world

    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, raw = pair.partition("=")
        key = key.strip()
        if not sep or not _PARAM_KEY.fullmatch(key):
            return None, f"--world-param takes KEY=VALUE, KEY a dot path like marker.position (got {pair!r})"
        value, problem = value_of(raw, f"--world-param {key}", 1, 1)  # read as a --set value is
        if problem is not None:
            return None, f"--world-param {key}: {problem}"
        *parents, leaf = key.split(".")
        node = out
        for name in parents:
            node = node.setdefault(name, {})
            if not isinstance(node, dict):
                return None, f"--world-param {key}: {name} is given a value of its own by another --world-param"
        if isinstance(node.get(leaf), dict):
            return None, f"--world-param {key}: another --world-param sets keys inside it"
        node[leaf] = value
    # text is never a number, nor 1 a boolean: the mission language's check of world_params (mission/language.py)
    converted = next(coercions(WORLD_PARAMS[world], out), None)
    if converted is not None:
        return None, f"--world-param {'.'.join(map(str, converted[0]))}: {converted[1]}"
    try:
        check_world(world, out)
    except ValidationError as e:
        first = e.errors()[0]
        where = ".".join(str(part) for part in first["loc"])
        more = f" (and {e.error_count() - 1} more)" if e.error_count() > 1 else ""
        return None, f"--world-param: world {world!r}, {where}: {first['msg']}{more}"
    return out or None, None


def sitl_outputs(profile: str | None, truth: str | None) -> str | None:
    """Why ``--profile`` and ``--truth`` cannot be written, or None: each probed as ``mission run``'s
    outputs are (mission/outputs.py), with the files the SITL also writes beside them (the profile's
    temporary file, the truth's CSV.json summary), none of which may be another."""
    from aerohumanoid.mission.outputs import check_outputs

    outputs: dict[str, str | Path] = {}
    unprobed: list[str] = []
    if profile is not None:
        outputs["--profile"] = profile
        try:
            outputs["--profile's temporary file"] = profile_temporary(Path(profile))
            if not Path(profile).exists():  # the profile appearing says the SITL is ready: not even a probe
                unprobed.append("--profile")  # there (its temporary file, renamed over it, is probed)
        except ValueError:  # no file name ("", "/", "a/.."): --profile itself is refused for that
            pass
    if truth is not None:
        outputs["--truth"] = truth
        outputs["--truth's summary"] = truth + ".json"
    return check_outputs({}, outputs, unprobed)


def cmd_sitl(args: argparse.Namespace) -> int:
    from aerohumanoid.worlds.registry import WORLD_PARAMS

    # the world, its parameters and the outputs first: they need no PyBullet, whose import prints a line of its own
    if args.world not in WORLD_PARAMS:
        _err(f"unknown world {args.world!r} (one of {', '.join(sorted(WORLD_PARAMS))})")
        return 2
    world_params, problem = world_params_of(args.world, args.world_param or ())
    if problem is None:
        problem = sitl_outputs(args.profile, args.truth)
    if problem is not None:
        _err(problem)
        return 2
    if args.camera_fps is not None:
        import importlib.util

        if importlib.util.find_spec("aerohumanoid.worlds.mjpeg") is None:
            _err("--camera-fps needs the MJPEG server (aerohumanoid.worlds.mjpeg), which this install lacks")
            return 1
    try:
        from aerohumanoid.worlds.sitl.server import SitlOptions, SitlRefused, serve
    except ImportError as e:
        _err(f"the SITL needs pymavlink and PyBullet ({e}); pip install -e '.[robot]'")
        return 1
    host, port = args.listen
    opts = SitlOptions(world=args.world, world_params=world_params, host=host, port=port,
                       profile=None if args.profile is None else Path(args.profile),
                       truth=None if args.truth is None else Path(args.truth), seed=args.seed,
                       signing_key=args.signing_key, battery=args.battery, dead_servos=frozenset(args.dead_servo or ()),
                       untracked=frozenset(args.untracked or ()), duration=args.duration, camera_fps=args.camera_fps)
    try:
        return serve(opts)
    except SitlRefused as e:  # an unknown servo or body, an address it cannot listen on: nothing written
        _err(str(e))
        return e.code


def link_problem(link: str) -> str | None:
    """Why the flight unit's network address ``link`` (pymavlink's udpout:/udpin:/udp:/tcp:/tcpin:
    HOST:PORT) cannot be used, or None (a serial device, or one that may be reached)."""
    m = re.fullmatch(r"(udpout|udpin|udp|udpbcast|tcp|tcpin):(.*):([^:]*)", link)
    if m is None:
        return None
    kind, host, port = m.groups()
    if not port.isdecimal() or int(port) > 65535:
        return f"port {port} is out of range (0 to 65535)" if port.isdecimal() else f"{port!r} is not a port number"
    try:
        socket.getaddrinfo(host, int(port), socket.AF_INET, socket.SOCK_STREAM if kind.startswith("tcp")
                           else socket.SOCK_DGRAM)
    except (OSError, UnicodeError) as e:
        return f"the name {host!r} does not resolve ({getattr(e, 'strerror', None) or e})"
    return None


def cmd_stop(args: argparse.Namespace) -> int:
    """Emergency stop: MAV_CMD_NAV_LAND straight to the flight unit, as the runner's system id."""
    from aerohumanoid.robot.config import load_robot_file

    try:
        cfg = load_robot_file(args.robot)
    except MissionInvalid as e:
        print(e, file=sys.stderr)
        return 2
    where = cfg.flight_unit.link
    if problem := link_problem(where):
        _err(f"cannot reach the flight unit at {where}: {problem}")
        return 1
    from aerohumanoid.robot.flight_link import FlightLink
    from aerohumanoid.robot.wire import mavlink

    try:
        link = FlightLink(cfg.flight_unit)
    except ImportError as e:
        _err(f"the flight unit's link needs the robot's device libraries ({e}); pip install -e '.[robot]'")
        return 1
    except (OSError, ValueError, OverflowError) as e:  # a name that does not resolve, a port out of range
        _err(f"cannot reach the flight unit at {where}: {e}")
        return 1
    try:
        if not link.wait_heartbeat(cfg.flight_unit.heartbeat_timeout):
            _err(f"no HEARTBEAT from the flight unit at {where}")
            return 1
        result = link.command_wait(mavlink.MAV_CMD_NAV_LAND, timeout=3.0)
    except (OSError, ValueError, OverflowError) as e:  # as mission run's pre-flight (robot_backend below)
        _err(f"cannot reach the flight unit at {where}: {e}")
        return 1
    finally:
        link.close()
    if result != mavlink.MAV_RESULT_ACCEPTED:
        _err(f"the flight unit did not accept the landing (result {result})")
        return 1
    print("stop: the flight unit is landing and will disarm")
    return 0


def robot_backend(file: str, mission: Any) -> Any:
    """The connected and checked robot of ``file``, or an exit code after a message. It is not armed
    yet: the runner arms it once the behaviours are set up (``RobotBackend.begin``)."""
    from aerohumanoid.robot.config import load_robot_file, servo_joints, servo_map_errors
    from aerohumanoid.robot.mission_check import mission_robot_errors

    try:
        cfg = load_robot_file(file)
        if errors := servo_map_errors(cfg, servo_joints(mission.robot)) + mission_robot_errors(cfg, mission):
            raise MissionInvalid(errors)
    except MissionInvalid as e:
        print(e, file=sys.stderr)
        return 2
    if problem := link_problem(cfg.flight_unit.link):  # not a silent unit: an address that cannot be used
        _err(f"cannot reach the robot at {cfg.flight_unit.link}: {problem}")
        return 1
    try:
        from aerohumanoid.robot.preflight import PreflightFailed, connect
    except ImportError as e:
        _err(f"the robot needs its device libraries ({e}); pip install -e '.[robot]'")
        return 1
    try:  # a stop signal meanwhile: links closed, nothing armed, "nothing ran" (mission/cli.py's main)
        backend = connect(cfg, mission.robot, mission)
        print(f"{mission.name}: on robot '{cfg.robot}' ({cfg.flight_unit.link}), pre-flight checks passed; "
              "it arms once the behaviours are set up")
        return backend
    except PreflightFailed as e:
        _err("pre-flight checks failed, nothing armed:")
        for p in e.problems:
            print(f"  - {p}", file=sys.stderr)
        return 2
    except ImportError as e:  # pyserial for a serial link, say
        _err(f"the robot needs its device libraries ({e}); pip install -e '.[robot]'")
        return 1
    except (OSError, ValueError, OverflowError) as e:
        _err(f"cannot reach the robot: {e}")
        return 1


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sitl", help="run a PyBullet world in real time as a robot on the robot's wire")
    p.add_argument("--world", default="flat", help="world name (default flat)")
    p.add_argument("--world-param", action="append", metavar="KEY=VALUE",
                   help="a world parameter, as in a mission's world_params (e.g. marker.position=[1.1,0,1.2])")
    p.add_argument("--listen", type=_listen, default=("127.0.0.1", 14550), metavar="udp:HOST:PORT",
                   help="the flight unit's MAVLink address (default udp:127.0.0.1:14550; port 0: any free)")
    p.add_argument("--profile", metavar="FILE", help="write the robot connection file for this SITL here")
    p.add_argument("--truth", metavar="CSV", help="ground truth every tick (and CSV.json at exit)")
    p.add_argument("--seed", type=seed, default=0, help="seed of sensor noise etc., 0 to 2**32 - 1 (default 0)")
    p.add_argument("--signing-key", type=_key, metavar="HEX", help="MAVLink 2 signing key (64 hex digits)")
    p.add_argument("--battery", type=_battery, default=25.0, metavar="V",
                   help=f"battery V at start, 0 to {BATTERY_MAX:g} (default 25.0)")
    p.add_argument("--dead-servo", action="append", metavar="JOINT",
                   help="a servo that does not answer (one of the world's servos)")
    p.add_argument("--untracked", action="append", metavar="BODY",
                   help=f"a rigid body mocap does not track ({ROBOT_BODY} or one of the world's objects)")
    p.add_argument("--duration", type=_duration, metavar="S",
                   help="s of wall time, 0 or more, then stop (default: until SIGINT/SIGTERM)")
    p.add_argument("--camera-fps", type=_camera_fps, metavar="FPS",
                   help=f"serve the head camera as MJPEG over HTTP at FPS, {CAMERA_FPS_MIN:g} to {CAMERA_FPS_MAX:g} "
                        "(needs worlds/mjpeg.py)")
    p.set_defaults(func=cmd_sitl)
    p = sub.add_parser("stop", help="emergency stop: the robot of FILE lands now and disarms")
    p.add_argument("--robot", required=True, metavar="FILE", help="the robot connection file")
    p.set_defaults(func=cmd_stop, takes_ctrl_c=True)  # a stop signal may come after LAND went: not "nothing ran"
