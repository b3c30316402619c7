"""``mission sitl``: a PyBullet world run in real time as a robot that speaks the robot's wire.

The flight unit is :class:`~aerohumanoid.worlds.sitl.firmware.Firmware` behind a MAVLink UDP
endpoint; the servos and motion capture are the :class:`~aerohumanoid.worlds.sitl.channel.ChannelServer`.
With ``--camera-fps`` a render process serves the head camera (worlds/sitl/render.py: the loop only
publishes the world's poses to it). Once all listen, the server writes the robot connection file for
itself (``--profile``), then steps the world at 100 Hz of wall-clock time until SIGINT or SIGTERM.
``--truth`` keeps a CSV of the simulated robot's true state every tick and, at exit, a JSON summary
beside it (docs/robot.md, "The SITL").
"""

from __future__ import annotations

import csv
import json
import os
import selectors
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import yaml

from aerohumanoid.control.params import load_robot_params
from aerohumanoid.mission.takeover import heeded
from aerohumanoid.robot.config import Safety
from aerohumanoid.robot.wire import FLIGHT_NAMES, FLIGHT_UNIT_SYSID, RUNNER_SYSID
from aerohumanoid.worlds.sitl.channel import ROBOT_BODY, ChannelServer, servo_names, tracked_bodies
from aerohumanoid.worlds.sitl.firmware import Firmware
from aerohumanoid.worlds.sitl.limits import CAMERA_MAX_AGE, profile_temporary
from aerohumanoid.worlds.sitl.mavserver import MavServer
from aerohumanoid.worlds.sitl.render import LATENCY

TRUTH_COLUMNS = ("t", "wall", "monotonic", "x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz", "armed", "flight",
                 "thrust", "contact_left", "contact_right", "mode")
"""The ground-truth CSV: robot time, wall s since start, time.monotonic(), the CoG frame's true pose
(m, rad) and velocity (m/s), the unit's armed flag and flight mode, total thrust (N), true foot forces (N)."""


@dataclass
class SitlOptions:
    world: str = "flat"
    world_params: dict[str, Any] | None = None
    host: str = "127.0.0.1"
    port: int = 0
    profile: Path | None = None
    truth: Path | None = None
    seed: int = 0
    signing_key: str | None = None
    runner_system_id: int = RUNNER_SYSID
    battery: float = 25.0
    dead_servos: frozenset[str] = frozenset()
    untracked: frozenset[str] = frozenset()
    safety: Safety = field(default_factory=Safety)
    duration: float | None = None
    """s of wall time to serve (None: until a signal)."""
    camera_fps: float | None = None
    """Serve the head stereo camera as MJPEG at this rate (None: no camera)."""


def profile_text(opts: SitlOptions, mav: MavServer, channel: ChannelServer, objects: dict[str, Any],
                 camera_url: str | None = None) -> str:
    """The robot connection file that reaches this SITL."""
    host, port = mav.address
    chost, cport = channel.address
    doc: dict[str, Any] = {
        "robot": f"sitl-{opts.world}",
        "flight_unit": {"link": f"udpout:{host}:{port}", "system_id": FLIGHT_UNIT_SYSID,
                        "runner_system_id": opts.runner_system_id},
        "servos": {"driver": "sitl", "port": f"tcp://{chost}:{cport}",
                   "joints": {n: {"id": i} for i, n in enumerate(channel.servo_names)}},
        "mocap": {"driver": "sitl", "hostname": f"tcp://{chost}:{cport}", "robot_body": ROBOT_BODY,
                  "objects": objects},
        "safety": opts.safety.model_dump(mode="json"),
    }
    if opts.signing_key:
        doc["flight_unit"]["signing_key"] = opts.signing_key
    if camera_url:
        # a slow camera with a constant latency (worlds/sitl/render.py)
        doc["camera"] = {"source": camera_url, "layout": "side_by_side", "calibration": None,
                         "max_age": CAMERA_MAX_AGE, "latency": LATENCY}
    return "# written by `mission sitl`; docs/robot.md describes every key\n" + yaml.safe_dump(doc, sort_keys=False)


class _Stop:
    def __init__(self) -> None:
        self.signal: int | None = None

    def __call__(self, signum: int, frame: Any) -> None:
        self.signal = signum


_S = TypeVar("_S")


class SitlRefused(Exception):
    """The SITL cannot start as asked (:attr:`code` the exit code): a fault names a servo or a body the
    world lacks (2), an address cannot be listened on or the camera does not start (1). Whatever was
    built is closed again and neither the profile nor the truth is written."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code


def _check_faults(robot: Any, opts: SitlOptions) -> None:
    """Every ``--dead-servo`` names a servo and every ``--untracked`` a tracked body of this world: an
    unknown name would inject no fault, and a fault test would pass for nothing."""
    for option, what, given, known in (
            ("--dead-servo", ("servo", "servos"), opts.dead_servos, servo_names(robot)),
            ("--untracked", ("tracked body", "tracked bodies"), opts.untracked, tracked_bodies(robot))):
        unknown = sorted(set(given) - set(known))
        if unknown:
            raise SitlRefused(f"{option} {unknown[0]}: world '{opts.world}' has no such {what[0]} "
                              f"(its {what[1]}: {', '.join(known)})", 2)


def _listening(what: str, make: Callable[[], _S]) -> _S:
    """``make()``, a server binding its socket; an address that cannot be used is a :class:`SitlRefused`."""
    try:
        return make()
    except (OSError, OverflowError) as e:  # a name that does not resolve, an address not ours, a busy port
        raise SitlRefused(f"cannot listen on {what}: {getattr(e, 'strerror', None) or e}", 1) from None


def _close_all(parts: list[Any]) -> None:
    """Close what a start that failed had built, the newest first."""
    for part in reversed(parts):
        try:
            (getattr(part, "close", None) or part.stop)()
        except Exception:
            pass


def serve(opts: SitlOptions) -> int:
    """Run the SITL until a signal (or ``opts.duration``); returns the exit code. Raises
    :class:`SitlRefused` if it cannot start, before the profile or the truth is written.

    Longer than most functions here: it is the server's whole life in order (build, listen, write
    the profile, the real-time loop, the summary at exit), which reads best in one place."""
    from aerohumanoid.worlds import create

    params = load_robot_params()
    calibration = None
    if opts.camera_fps:
        from aerohumanoid.perception import load_calibration

        calibration = load_calibration()  # the shipped head camera: the profile names no other
    robot = create(opts.world, opts.world_params, params, seed=opts.seed, camera=calibration)
    parts: list[Any] = [robot]
    truth_file = None
    try:
        _check_faults(robot, opts)
        key = bytes.fromhex(opts.signing_key) if opts.signing_key else None
        mav = _listening(f"udp:{opts.host}:{opts.port}", lambda: MavServer(
            opts.host, opts.port, system_id=FLIGHT_UNIT_SYSID, runner_system_id=opts.runner_system_id, key=key))
        parts.append(mav)
        camera = None
        if opts.camera_fps:  # rendered in a process of its own: the loop only publishes the poses (render.py)
            from aerohumanoid.worlds.sitl.render import RenderedCamera

            try:
                camera = RenderedCamera(robot, opts.world, opts.world_params, opts.seed, opts.camera_fps, opts.host)
            except (RuntimeError, OSError) as e:
                raise SitlRefused(f"cannot start the head camera: {e}", 1) from None
            parts.append(camera)
        channel = _listening(f"tcp:{opts.host}:0 (the servos' and mocap's channel)", lambda: ChannelServer(
            robot, opts.host, 0, dead_servos=opts.dead_servos, untracked=opts.untracked))
        parts.append(channel)
        fw = Firmware(robot, mav, opts.safety, battery=opts.battery, seed=opts.seed)
        channel.t0 = fw.t0  # one clock for the unit's events and the servos'
        objects = {name: {"body": name, "size": list(o.size), "mass": o.mass}
                   for name, o in robot.world_objects.items() if hasattr(o, "pose")}
        truth_file = _open_truth(opts.truth)
        writer = csv.writer(truth_file) if truth_file else None
        if writer:
            writer.writerow(TRUTH_COLUMNS)
        if opts.profile:
            _write_profile(opts.profile, profile_text(opts, mav, channel, objects, camera.url if camera else None))
    except BaseException:
        if truth_file is not None:
            truth_file.close()
            Path(truth_file.name).unlink(missing_ok=True)
        _close_all(parts)
        raise
    stop = _Stop()
    old = {s: signal.signal(s, stop) for s in heeded()}  # Ctrl-C, SIGTERM, a hangup; not nohup's
    sel = selectors.DefaultSelector()
    sel.register(mav.sock, selectors.EVENT_READ)
    print(f"sitl: world '{opts.world}', MAVLink udp:{mav.address[0]}:{mav.address[1]}, "
          f"channel tcp://{channel.address[0]}:{channel.address[1]}" + (f", profile {opts.profile}" if opts.profile
                                                                       else ""), flush=True)
    dt = robot.dt
    t_start = time.monotonic()
    deadline = t_start
    overruns = 0
    try:
        while stop.signal is None and (opts.duration is None or time.monotonic() - t_start < opts.duration):
            now = time.monotonic()
            fw.handle(mav.poll(), now)
            channel.poll()
            fw.before_step(now)
            robot.step()
            fw.after_step(time.monotonic())
            channel.publish()
            if camera is not None:
                camera.publish()
            if writer:
                _truth_row(writer, robot, fw, now - t_start)
            deadline += dt
            if time.monotonic() > deadline + dt:
                overruns += 1
                deadline = time.monotonic()
            _wait(sel, mav, fw, channel, deadline)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if camera is not None:
            camera.stop()
        if truth_file:
            truth_file.close()
            summary = {"rejected": mav.rejected, "accepted": mav.accepted, "bad": mav.bad, "sent": mav.sent,
                       "overruns": overruns, "events": fw.events, "counts": fw.counts, "safety": fw.safety.params(),
                       "servo_events": channel.events, "servo_commands_dropped": channel.dropped,
                       "camera": None if camera is None else {"snapshots": camera.published, **camera.stats},
                       "objects": _objects(robot), "battery": round(fw.battery, 3), "robot_time": round(robot.time, 3),
                       "wall_time": round(time.monotonic() - t_start, 3)}
            Path(str(opts.truth) + ".json").write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
        mav.close()
        channel.close()
        robot.close()
    print(f"sitl: stopped after {time.monotonic() - t_start:.1f} s ({overruns} overruns, "
          f"{mav.rejected} messages rejected)", flush=True)
    return 0


def _open_truth(path: Path | None) -> Any:
    """The truth CSV open for writing, or None without ``--truth`` (probed before the start: mission/robot_cli.py)."""
    if path is None:
        return None
    try:
        return open(path, "w", newline="", encoding="utf-8")  # noqa: SIM115 - closed at the loop's end
    except OSError as e:
        raise SitlRefused(f"cannot write --truth {path}: {e.strerror or e}", 2) from None


def _write_profile(path: Path, text: str) -> None:
    """Write the profile atomically: a temporary file beside it (``FILE.tmp``), then renamed over it."""
    tmp = profile_temporary(path)
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise SitlRefused(f"cannot write --profile {path}: {e.strerror or e}", 2) from None


def _wait(sel: selectors.BaseSelector, mav: MavServer, fw: Firmware, channel: ChannelServer, deadline: float) -> None:
    """Until ``deadline``, take MAVLink messages as they come (the channel is read once per tick)."""
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            return
        if sel.select(timeout=min(left, 0.005)):
            fw.handle(mav.poll(), time.monotonic())
        channel.poll()


def _objects(robot: Any) -> dict[str, Any]:
    """Each tracked object's true pose at exit (position m, x axis), and whether the wall's adhesive took it."""
    out: dict[str, Any] = {}
    adhesive = robot.scene.get("adhesive") if isinstance(robot.scene, dict) else None
    for name, obj in robot.world_objects.items():
        if hasattr(obj, "true_pose"):
            T = obj.true_pose()
            out[name] = {"position": [round(float(v), 5) for v in T[:3, 3]],
                         "x_axis": [round(float(v), 5) for v in T[:3, 0]], "size": list(obj.size),
                         "on_wall": adhesive is not None and adhesive.plate is obj and adhesive.bond is not None}
    return out


def _truth_row(writer: Any, robot: Any, fw: Firmware, wall: float) -> None:
    tr = robot.truth()
    tl, trr = robot._true_contact
    writer.writerow([f"{robot.time:.3f}", f"{wall:.3f}", f"{time.monotonic():.4f}",
                     *(f"{v:.5f}" for v in tr["position"]),
                     *(f"{v:.5f}" for v in tr["rpy"]), *(f"{v:.4f}" for v in tr["velocity"]), int(fw.armed),
                     FLIGHT_NAMES.get(fw.flight, "?"), f"{float(robot.rotors.thrust.sum()):.3f}", f"{tl:.2f}",
                     f"{trr:.2f}", robot.mode.value])

