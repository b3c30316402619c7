"""Connecting to the robot, the pre-flight checks before arming, and leaving it safe (docs/robot.md).

Nothing moves before every check passed: the flight unit answers, every servo of the model answers,
motion capture tracks the robot and every object of the robot file, the battery is above its limit
and, if the mission looks through the camera, the camera delivers frames. Otherwise
:class:`PreflightFailed` names everything that is missing (the CLI exits 2). :func:`connect` checks
and :func:`arm` arms: the runner arms once every behaviour's ``setup`` is done, so that no heavy
one-off work runs with the robot armed (docs/robot.md, "Failsafes").
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

from aerohumanoid.behaviors.base import needs_camera
from aerohumanoid.control.params import RobotParams
from aerohumanoid.robot import wire
from aerohumanoid.robot.camera import FrameGrabber
from aerohumanoid.robot.config import RobotFile, servo_joints
from aerohumanoid.robot.devices import MocapSource, ServoBus, StereoSource
from aerohumanoid.robot.flight_link import FlightLink
from aerohumanoid.robot.wire import mavlink

if TYPE_CHECKING:
    from aerohumanoid.robot.backend import RobotBackend

CAMERA_TIMEOUT = 10.0
"""s the pre-flight check waits for the camera's first pair."""
LAND_TIMEOUT = 15.0
"""s the runner waits at shutdown for the unit's own landing to end disarmed."""


class PreflightFailed(Exception):
    """The robot is not ready; ``problems`` says what is missing, one item each."""

    def __init__(self, problems: list[str]) -> None:
        super().__init__("; ".join(problems))
        self.problems = problems


def _devices(cfg: RobotFile) -> tuple[ServoBus, MocapSource]:
    """The servo bus and mocap drivers the robot file names."""
    servos: ServoBus
    mocap: MocapSource
    if cfg.servos.driver == "sitl":
        from aerohumanoid.robot.sitl_channel import SitlServoBus

        servos = SitlServoBus(cfg.servos.port)
    else:  # the rcb4 adapter (robot/rcb4_bus.py)
        from aerohumanoid.robot.rcb4_bus import Rcb4ServoBus  # type: ignore[import-not-found]

        sv = cfg.servos  # the typed models as they are (ids whole numbers, no key dropped)
        servos = Rcb4ServoBus(sv.port, sv.joints, grippers=sv.gripper_servos or None, foot_sensors=sv.foot_sensors,
                              baudrate=sv.baud)
    if cfg.mocap.driver == "sitl":
        from aerohumanoid.robot.sitl_channel import SitlMocap

        mocap = SitlMocap(cfg.mocap.hostname)
    else:  # the motioncapture adapter (robot/mocap.py)
        from aerohumanoid.robot.mocap import MotionCaptureSource  # type: ignore[import-not-found]

        m = cfg.mocap
        mocap = MotionCaptureSource(m.driver, m.hostname, bodies=[m.robot_body, *(o.body for o in m.objects.values())])
    return servos, mocap


def _camera(cfg: RobotFile) -> tuple[StereoSource, Any]:
    """The stereo camera (robot/camera.py's VideoCaptureStereo) and its calibration."""
    from aerohumanoid.perception import load_calibration
    from aerohumanoid.robot.camera import VideoCaptureStereo  # type: ignore[import-not-found]

    assert cfg.camera is not None
    c = cfg.camera
    source = c.source if c.layout == "side_by_side" else (c.source, c.right)
    calib_path = None if c.calibration is None else str(cfg.base_dir / c.calibration)
    calibration = load_calibration(calib_path)
    # each eye must be the size the calibration is for: a pair of another size is refused at its read
    return VideoCaptureStereo(source, layout=c.layout, size=tuple(calibration.image_size)), calibration


def connect(cfg: RobotFile, params: RobotParams, mission: Any) -> RobotBackend:
    """Open every link and run the pre-flight checks; raises PreflightFailed (nothing armed). The
    backend is returned unarmed: the runner arms it (``RobotBackend.begin``, :func:`arm`)."""
    from aerohumanoid.robot.backend import RobotBackend

    problems: list[str] = []
    link = FlightLink(cfg.flight_unit)
    opened: list[Any] = []
    stereo, calibration, grabber = None, None, None
    try:
        servos, mocap = _devices(cfg)  # a driver's constructor that raises must not leave the link open
        if not link.wait_heartbeat(cfg.flight_unit.heartbeat_timeout):
            why = (": its messages fail the signature check (the robot file's signing_key is not the unit's, or the "
                   "unit does not sign)" if cfg.flight_unit.signing_key and link.bad_signatures else "")
            problems.append(f"flight unit: no HEARTBEAT from system {cfg.flight_unit.system_id} at "
                            f"{cfg.flight_unit.link} within {cfg.flight_unit.heartbeat_timeout:g} s{why}")
        elif not cfg.flight_unit.signing_key and link.signed_heard:
            problems.append("flight unit: it signs its messages (MAVLink 2 signing), so it obeys only signed "
                            "commands, and the robot file has no flight_unit.signing_key")
        else:
            problems += _safety_problems(cfg, link)
        for name, dev in (("servo board", servos), ("motion capture", mocap)):
            try:
                dev.connect()
                opened.append(dev)
            except Exception as e:  # noqa: BLE001 - any driver's failure is a pre-flight problem
                problems.append(f"{name}: cannot connect ({type(e).__name__}: {e})")
        if needs_camera(mission):
            if cfg.camera is None:
                problems.append("camera: the mission looks through the camera but the robot file has none")
            else:
                try:
                    stereo, calibration = _camera(cfg)
                    stereo.open()
                    opened.append(stereo)
                    # read from now on, on its own thread: the stream's buffers never fill with old frames
                    grabber = FrameGrabber(stereo, f"camera {cfg.camera.source!r}", cfg.camera.max_age).start()
                    opened.insert(0, grabber)  # stopped before the capture it reads is released
                    grabber.wait_first(CAMERA_TIMEOUT)
                except Exception as e:  # noqa: BLE001
                    problems.append(f"camera: no frames from {cfg.camera.source} ({type(e).__name__}: {e})")
        if servos in opened:
            problems += _servo_problems(cfg, params, servos)
        if mocap in opened:
            lost, poses = _mocap_problems(cfg, mocap)
            problems += lost or _pose_problems(cfg, params, poses[cfg.mocap.robot_body])
        tm = link.tm
        if tm.battery is not None and tm.battery < cfg.safety.battery_min:
            problems.append(f"battery: {tm.battery:.2f} V is below safety.battery_min {cfg.safety.battery_min:g} V")
        elif tm.battery is None and tm.heartbeat > float("-inf"):
            problems.append("battery: the flight unit sent no SYS_STATUS")
        if not problems:
            return RobotBackend(cfg, params, link, servos, mocap, stereo, calibration, grabber)
    except BaseException:
        _close_all(link, opened)
        raise
    _close_all(link, opened)
    raise PreflightFailed(problems)


def arm(backend: RobotBackend) -> None:
    """Arm the checked robot and start its clock (time 0 is now); raises PreflightFailed if the unit
    refuses (the servos then stay held, docs/robot.md, "Servo hold")."""
    problems = _arm(backend)
    if problems:
        raise PreflightFailed(problems)
    backend.start_clock()


def _servo_problems(cfg: RobotFile, params: RobotParams, servos: ServoBus) -> list[str]:
    needed = servo_joints(params)
    out = []
    unmapped = [n for n in needed if n not in cfg.servos.joints]
    if unmapped:
        out.append(f"servos: no servo in the robot file for {', '.join(unmapped)}")
    try:
        silent = servos.missing()
    except Exception as e:  # noqa: BLE001
        return [*out, f"servos: the board does not answer ({type(e).__name__}: {e})"]
    if silent:
        out.append(f"servos: no answer from {', '.join(sorted(silent))}")
    return out


def _mocap_problems(cfg: RobotFile, mocap: MocapSource) -> tuple[list[str], dict[str, Any]]:
    """What motion capture does not track of the robot and the file's objects, and the poses checked
    (the robot's pose check takes these: a later frame may lack a body)."""
    wanted = {cfg.mocap.robot_body: "the robot",
              **{o.body: f"object '{name}'" for name, o in cfg.mocap.objects.items()}}
    end = time.monotonic() + 0.5
    poses: dict[str, Any] = {}
    while time.monotonic() < end:
        poses = mocap.poses()
        if all(b in poses and time.monotonic() - poses[b].t < cfg.mocap.max_age for b in wanted):
            return [], poses
        time.sleep(0.02)
    lost = [f"{what} (rigid body '{b}')" for b, what in wanted.items()
            if b not in poses or time.monotonic() - poses[b].t >= cfg.mocap.max_age]
    return [f"motion capture: does not track {', '.join(lost)}"], poses


PARAM_TIMEOUT = 2.0
"""s to wait for the unit's PARAM_VALUE answering one PARAM_SET (resent meanwhile)."""


def _safety_problems(cfg: RobotFile, link: FlightLink) -> list[str]:
    """Give the flight unit the robot file's safety limits (its failsafes act on them: docs/robot.md,
    "Failsafes"), each a PARAM_SET it must answer with the value (to float32's precision). The unit
    checks each against the others it holds (link_land above link_hold, the fence's min below its
    max), so one refused now may be taken once another has moved: the refused are sent again while
    that makes progress."""
    want = cfg.safety.params()
    pending, kept = dict(want), {}
    while pending:
        kept = {}
        for name, value in pending.items():
            held = link.set_param(name, value, PARAM_TIMEOUT)
            if held is None:
                return [f"flight unit: no answer to PARAM_SET {name} within {PARAM_TIMEOUT:g} s (a firmware "
                        "without the robot file's safety limits keeps its own)"]
            if abs(held - value) > 1e-6 * max(1.0, abs(value)):
                kept[name] = held
        if len(kept) == len(pending):
            break  # no progress: these stay refused
        pending = {name: want[name] for name in kept}
    return [f"flight unit: keeps {name} = {held:g}, the robot file's safety section says {want[name]:g}"
            for name, held in kept.items()]


START_HEIGHT_TOL = 0.1
"""m, how far the robot body's height may be from the model's standing height at pre-flight (a robot
at rest on its feet; its posture's few cm are inside it, a Y-up frame or an origin off the floor not)."""
START_TILT_MAX = 10.0
"""deg, the most the robot body may lean from upright at pre-flight."""


def _pose_problems(cfg: RobotFile, params: RobotParams, pose: Any) -> list[str]:
    """What the robot's motion-capture pose says is wrong with the frame before arming: it must stand
    on the floor at the model's standing height, upright, inside the geofence (docs/robot.md: the
    frame is x forward, y left, z up, its origin on the floor; the robot body's frame is the CoG
    frame). Landing aims at the standing height as a height above the floor."""
    from aerohumanoid.control.clutch import standing_height
    from aerohumanoid.control.model import build_model

    stand = standing_height(build_model(params))
    (x, y, z), (qx, qy, _, _) = (float(v) for v in pose.position), (float(v) for v in pose.quaternion)
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy)))))
    frame = "is the frame z up with its origin on the floor, and the body's origin the CoG frame? docs/robot.md"
    out = []
    if abs(z - stand) > START_HEIGHT_TOL:
        out.append(f"motion capture: the robot body is at z {z:.2f} m, standing it is {stand:.2f} m ({frame})")
    if tilt > START_TILT_MAX:
        out.append(f"motion capture: the robot body leans {tilt:.0f}° from upright, over {START_TILT_MAX:g}° "
                   f"({frame})")
    fence = cfg.safety.geofence
    if not fence.contains((x, y)):
        out.append(f"motion capture: the robot stands at [{x:.2f}, {y:.2f}] m, outside safety.geofence "
                   f"{list(fence.min)}..{list(fence.max)}")
    return out


def _arm(backend: RobotBackend) -> list[str]:
    """Hold the servos where they stand, stream the mocap pose, set the unit's mode (rotors off, leg),
    then arm. The servos are held first: a free servo drops every target (rcb4), and nothing of the
    mission may move before the robot is armed and stiff (docs/robot.md, "Servo hold")."""
    link = backend.link
    try:
        backend.hold_servos()
    except Exception as e:  # noqa: BLE001 - any driver's failure is a pre-flight problem
        return [f"servos: cannot hold them ({type(e).__name__}: {e})"]

    def stream() -> None:
        link.poll()
        backend._forward_mocap()
        link.send_setpoint(backend.setpoint, None)
        link.heartbeat(time.monotonic())

    end = time.monotonic() + 0.3
    while time.monotonic() < end:  # the unit refuses to arm without a fresh mocap pose
        stream()
        time.sleep(0.01)
    if link.command_wait(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                         wire.custom_mode(wire.FLIGHT_OFF, backend.mode), during=stream) != mavlink.MAV_RESULT_ACCEPTED:
        return ["flight unit: did not accept the mode command"]
    backend._flight_sent = (wire.FLIGHT_OFF, backend.mode)
    result = link.command_wait(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, during=stream)
    if result != mavlink.MAV_RESULT_ACCEPTED:
        why = link.tm.texts[-1] if link.tm.texts else f"result {result}"
        return [f"flight unit: arming refused ({why})"]
    return []


def _close_all(link: FlightLink, opened: list[Any]) -> None:
    for dev in opened:
        try:
            dev.stop(6.0) if isinstance(dev, FrameGrabber) else dev.close()  # 6 s: past a read timeout
        except Exception:  # noqa: BLE001
            pass
    link.close()


def shutdown(backend: RobotBackend) -> None:
    """Land now if flying (the unit's own landing, MAV_CMD_NAV_LAND), wait until disarmed, then disarm."""
    link = backend.link
    link.poll()
    tm = link.tm
    if tm.armed and (tm.flight != wire.FLIGHT_OFF or float(tm.thrusts.sum()) > 0.5):
        if tm.flight != wire.FLIGHT_LAND:  # not landing by itself already
            link.command_wait(mavlink.MAV_CMD_NAV_LAND, timeout=2.0, during=backend._forward_mocap)
        end = time.monotonic() + LAND_TIMEOUT
        while time.monotonic() < end and link.tm.armed:
            link.poll()
            backend._forward_mocap()
            link.heartbeat(time.monotonic())
            time.sleep(0.01)
    if link.tm.armed:
        link.command_wait(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, timeout=1.0)
