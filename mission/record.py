"""Recording a run as MCAP with Foxglove's well-known schemas, and the observers ``mission run`` builds.

:class:`FoxglovePublisher` is a runner observer (mission/runner.py ``RunObserver``) that logs the
run on the channels of one ``foxglove.Context``; whatever sinks are attached to that context get
them: :class:`McapRecorder` adds an MCAP file (``foxglove.open_mcap``), ``mission.live`` adds the
SDK's WebSocket server. The channels and their rates are listed in docs/recording.md.

Message times are robot time on the wall clock's date: ``epoch at the start + t``.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import foxglove
import numpy as np
from foxglove.channels import (
    CameraCalibrationChannel,
    CompressedImageChannel,
    FrameTransformsChannel,
    JointStatesChannel,
    LogChannel,
    SceneUpdateChannel,
)
from foxglove.messages import (
    CameraCalibration,
    Color,
    CompressedImage,
    CubePrimitive,
    FrameTransform,
    FrameTransforms,
    JointState,
    JointStates,
    Log,
    LogLevel,
    Pose,
    Quaternion,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from aerohumanoid.mission.record_options import STATE_RATE, _tap_detections, _untap_detections, state_every

if TYPE_CHECKING:
    from aerohumanoid.mission.runner import Runner

WORLD_FRAME = "world"
CAMERA_FRAMES = ("camera_left", "camera_right")
JPEG_QUALITY = 90
_INFINITIES = (math.inf, -math.inf)
_IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)


def _quat_rpy(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll), the log's convention."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def _quat_matrix(R: np.ndarray) -> Quaternion:  # noqa: N803
    x, y, z, w = matrix_quaternion(R)
    return Quaternion(x=x, y=y, z=z, w=w)


def matrix_quaternion(R: np.ndarray) -> tuple[float, float, float, float]:  # noqa: N803
    """(x, y, z, w) of a rotation matrix (Shepperd's method: the largest of w, x, y, z first)."""
    m = np.asarray(R, float)[:3, :3]
    tr = float(np.trace(m))
    i = int(np.argmax([tr, m[0, 0], m[1, 1], m[2, 2]]))
    if i == 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        w, x, y, z = s / 4, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif i == 1:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif i == 2:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4
    return float(x), float(y), float(z), float(w)


def _vec(v: Sequence[float]) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _finite(v: Any) -> Any:
    """JSON has no nan/inf: null instead (the log's ``*_des`` are nan while the rotors are off)."""
    if v.__class__ is float and not math.isfinite(v):
        return None
    if hasattr(v, "value") and isinstance(v.value, str):  # str enums
        return v.value
    return v


def _json_type(v: Any) -> dict[str, Any]:
    if isinstance(v, bool):
        return {"type": "boolean"}
    if isinstance(v, (int, float, np.floating, np.integer)):
        return {"type": ["number", "null"]}
    return {"type": ["string", "null"]}


# ---- the publisher ----------------------------------------------------------------------------------


class FoxglovePublisher:
    """A runner observer logging the run on foxglove channels of ``context`` (see the module docstring).

    ``images``: also the head camera's stereo pairs (JPEG) whenever the robot takes one.
    ``state_rate``: Hz of the frame-transform, joint, setpoint and contact channels."""

    tap_detections = True
    """Whether :meth:`on_start` taps perception's detections (not where another process sends them)."""

    def __init__(self, context: foxglove.Context | None = None, *, images: bool = True,
                 state_rate: float = STATE_RATE) -> None:
        self.context = context or foxglove.Context()
        self.images = images
        self.state_rate = state_rate
        self.counts: dict[str, int] = {}
        """topic → messages logged."""
        self.backend: Any = None
        self._epoch_ns = time.time_ns()
        self._t0 = 0.0
        self._tick = 0
        self._every = 1
        self._state: str | None = None
        self._telemetry: foxglove.Channel | None = None
        self._paused_live = False
        ctx = self.context
        self.ch_state = foxglove.Channel("/mission/state", schema=_STATE_SCHEMA, context=ctx)
        self.ch_events = foxglove.Channel("/mission/events", schema=_EVENT_SCHEMA, context=ctx)
        self.ch_log = LogChannel("/mission/log", context=ctx)
        self.ch_setpoint = foxglove.Channel("/robot/setpoint", schema=_SETPOINT_SCHEMA, context=ctx)
        self.ch_contacts = foxglove.Channel("/robot/contacts", schema=_CONTACT_SCHEMA, context=ctx)
        self.ch_tf = FrameTransformsChannel("/tf", context=ctx)
        self.ch_joints = JointStatesChannel("/robot/joints", context=ctx)
        self.ch_detections = SceneUpdateChannel("/perception/detections", context=ctx)
        self.ch_images = tuple(CompressedImageChannel(f"/camera/{s}/image", context=ctx) for s in ("left", "right"))
        self.ch_calib = tuple(CameraCalibrationChannel(f"/camera/{s}/calibration", context=ctx)
                              for s in ("left", "right"))

    # ---- time ----
    def _ns(self, t: float) -> int:
        return self._epoch_ns + round((t - self._t0) * 1e9)

    def _stamp(self, t: float) -> Timestamp:
        ns = self._ns(t)
        return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)

    def _log(self, channel: Any, topic: str, msg: Any, t: float) -> None:
        channel.log(msg, log_time=self._ns(t))
        self.counts[topic] = self.counts.get(topic, 0) + 1

    # ---- RunObserver ----
    def on_start(self, runner: Runner) -> None:
        self.backend = runner.backend
        self._t0 = float(self.backend.time)
        self._epoch_ns = getattr(runner, "epoch_ns", None) or time.time_ns()  # the run's process's, if it sent it
        dt = float(runner.ctx.dt)
        self._every = state_every(dt, self.state_rate)
        model = self.backend.model
        self._joints = [(lk.name, lk.parent or WORLD_FRAME, lk.origin, lk.axis, lk.joint, _vec(lk.origin))
                        for lk in model.links[1:]]
        self._camera_tf = self._camera_transforms(model)
        if self.images and hasattr(self.backend, "image_hooks"):
            self.backend.image_hooks.append(self._on_images)
        if self.tap_detections and getattr(self.backend, "camera", None) is not None:  # no camera, none
            _tap_detections(self._on_detections)
        try:  # the telemetry channel before the first tick: live clients see it with the others
            self._telemetry_channel({"t": self._t0, "state": "", **self.backend.telemetry()})
        except Exception:  # then at the first tick, from its row
            pass
        self.on_event(self._t0, "start", {"mission": runner.mission.name, "world": runner.mission.world})

    def on_state(self, t: float, state: str) -> None:
        self._log(self.ch_state, "/mission/state", json.dumps({"state": state, "previous": self._state}), t)
        self._state = state

    def _telemetry_channel(self, row: Mapping[str, Any]) -> foxglove.Channel:
        if self._telemetry is None:
            schema = {"title": "aerohumanoid.Telemetry", "type": "object",
                      "properties": {k: _json_type(v) for k, v in row.items()}}
            self._telemetry = foxglove.Channel("/robot/telemetry", schema=schema, context=self.context)
        return self._telemetry

    def on_tick(self, t: float, row: Mapping[str, Any]) -> None:
        channel = self._telemetry or self._telemetry_channel(row)
        data = json.dumps({k: None if (v != v or v in _INFINITIES) else v for k, v in row.items()},
                          default=_finite_default)
        self._log(channel, "/robot/telemetry", data, t)
        if self._every and self._tick % self._every == 0:
            self._publish_state(t, row)
        self._tick += 1

    def on_message(self, t: float, text: str) -> None:
        self._log(self.ch_log, "/mission/log", Log(timestamp=self._stamp(t), level=LogLevel.Info, message=text,
                                                   name="mission"), t)

    def on_event(self, t: float, event: str, detail: Mapping[str, Any] | None = None) -> None:
        """One event on ``/mission/events`` (start, pause, resume, end; docs/recording.md)."""
        self._log(self.ch_events, "/mission/events", json.dumps({"event": event, "detail": dict(detail or {})},
                                                                 default=str), t)

    def on_pause(self, t: float) -> None:
        """The operator paused the run (the runner's pause hook, when it calls observers)."""
        self._paused_live = True
        self.on_event(t, "pause")

    def on_resume(self, t: float) -> None:
        self.on_event(t, "resume")

    def on_end(self, report: dict[str, Any]) -> None:
        t = self._t0 + float(report.get("robot_time") or 0.0)
        if not self._paused_live:  # pauses the runner reported only in the report
            for pause in report.get("pauses") or []:
                self._pause_events(pause)
        self.on_event(t, "end", {"outcome": report.get("outcome"), "error": report.get("error")})
        self.detach()

    def detach(self) -> None:
        """Stop taking images and detections from the backend and perception."""
        if self.backend is not None and self._on_images in getattr(self.backend, "image_hooks", ()):
            self.backend.image_hooks.remove(self._on_images)
        _untap_detections(self._on_detections)

    def _pause_events(self, pause: Any) -> None:
        if isinstance(pause, Mapping):
            start = pause.get("start", pause.get("t"))
            end = pause.get("end")
            if isinstance(start, (int, float)):
                self.on_event(float(start), "pause", pause)
            if isinstance(end, (int, float)):
                self.on_event(float(end), "resume", pause)

    # ---- the state channels ----
    def _publish_state(self, t: float, row: Mapping[str, Any]) -> None:
        stamp = self._stamp(t)
        joints = self.backend.state().joints
        x, y, z, w = _quat_rpy(float(row["roll"]), float(row["pitch"]), float(row["yaw"]))
        tfs = [FrameTransform(timestamp=stamp, parent_frame_id=WORLD_FRAME, child_frame_id=self._base_name,
                              translation=Vector3(x=float(row["x"]), y=float(row["y"]), z=float(row["z"])),
                              rotation=Quaternion(x=x, y=y, z=z, w=w))]
        for name, parent, (ox, oy, oz), axis, kind, origin in self._joints:
            q = joints.get(name, 0.0)
            if kind == "prismatic":
                tr, rot = Vector3(x=ox + axis[0] * q, y=oy + axis[1] * q, z=oz + axis[2] * q), _IDENTITY
            elif kind == "fixed":
                tr, rot = origin, _IDENTITY
            else:
                s = math.sin(q / 2)
                tr, rot = origin, Quaternion(x=axis[0] * s, y=axis[1] * s, z=axis[2] * s, w=math.cos(q / 2))
            tfs.append(FrameTransform(timestamp=stamp, parent_frame_id=parent, child_frame_id=name,
                                      translation=tr, rotation=rot))
        for parent, child, tr, rot in self._camera_tf:
            tfs.append(FrameTransform(timestamp=stamp, parent_frame_id=parent, child_frame_id=child,
                                      translation=tr, rotation=rot))
        self._log(self.ch_tf, "/tf", FrameTransforms(transforms=tfs), t)
        states = [JointState(name=n, position=float(v)) for n, v in joints.items()]
        self._log(self.ch_joints, "/robot/joints", JointStates(timestamp=stamp, joints=states), t)
        sp = self.backend.setpoint
        self._log(self.ch_setpoint, "/robot/setpoint", json.dumps({
            "mode": _finite(sp.mode), "position": [_finite(float(v)) for v in sp.position],
            "velocity": [_finite(float(v)) for v in sp.velocity], "rpy": [_finite(float(v)) for v in sp.rpy],
            "contact_force_target": sp.contact_force_target,
            "accel_z_limits": list(sp.accel_z_limits) if sp.accel_z_limits else None}), t)
        contacts = self.backend.contacts() if callable(getattr(self.backend, "contacts", None)) else []
        self._log(self.ch_contacts, "/robot/contacts", json.dumps({
            "left": _finite(row.get("contact_left")), "right": _finite(row.get("contact_right")),
            "true_left": _finite(row.get("true_contact_left")), "true_right": _finite(row.get("true_contact_right")),
            "target": _finite(row.get("contact_target")),
            "links": [{"link": n, "force": float(f)} for n, f in contacts]}), t)

    @property
    def _base_name(self) -> str:
        return self.backend.model.base.name

    def _camera_transforms(self, model: Any) -> list[tuple[str, str, Vector3, Quaternion]]:
        """head → camera_left → camera_right (OpenCV axes, as perception/stereo.py reports detections)."""
        out = []
        T = model.camera_in_head()
        out.append(("head", CAMERA_FRAMES[0], _vec(T[:3, 3]), _quat_matrix(T)))
        calib = getattr(self.backend, "camera", None)
        if calib is not None:  # right camera from the left: x_r = R x_l + t, so T_left_right = [R^T | -R^T t]
            R, tv = np.asarray(calib.r, float), np.asarray(calib.t, float)
            out.append((CAMERA_FRAMES[0], CAMERA_FRAMES[1], _vec(-R.T @ tv), _quat_matrix(R.T)))
        return out

    # ---- camera and perception ----
    def _on_images(self, t: float, left: np.ndarray, right: np.ndarray, T_world_left: np.ndarray) -> None:  # noqa: N803
        import cv2

        stamp = self._stamp(t)
        calib = getattr(self.backend, "camera", None)
        for i, image in enumerate((left, right)):
            ok, jpg = cv2.imencode(".jpg", cv2.cvtColor(image[..., :3], cv2.COLOR_RGB2BGR),
                                   [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
            if not ok:
                continue
            topic = self.ch_images[i].topic()
            self._log(self.ch_images[i], topic, CompressedImage(timestamp=stamp, frame_id=CAMERA_FRAMES[i],
                                                                data=jpg.tobytes(), format="jpeg"), t)
            if calib is not None:
                k = np.asarray(calib.k_right if i else calib.k_left, float)
                w, h = calib.image_size
                P = np.hstack([k, np.zeros((3, 1))])
                self._log(self.ch_calib[i], self.ch_calib[i].topic(), CameraCalibration(
                    timestamp=stamp, frame_id=CAMERA_FRAMES[i], width=int(w), height=int(h),
                    distortion_model="plumb_bob", D=[0.0] * 5, K=k.ravel().tolist(),
                    R=np.eye(3).ravel().tolist(), P=P.ravel().tolist()), t)

    def _on_detections(self, result: Any) -> None:
        t = float(self.backend.time) if self.backend is not None else 0.0
        stamp = self._stamp(t)
        entities = []
        for d in result.markers:
            pose = Pose(position=_vec(d.position), orientation=_quat_matrix(d.rotation))
            side = float(d.side_length)
            entities.append(SceneEntity(
                timestamp=stamp, frame_id=CAMERA_FRAMES[0], id=f"marker_{d.id}",
                metadata=None,
                cubes=[CubePrimitive(pose=pose, size=Vector3(x=side, y=side, z=0.002),
                                     color=Color(r=0.1, g=0.8, b=0.2, a=0.6))],
                texts=[TextPrimitive(pose=pose, billboard=True, font_size=14.0, scale_invariant=True,
                                     color=Color(r=1.0, g=1.0, b=1.0, a=1.0),
                                     text=f"id {d.id}  {float(d.distance):.2f} m")]))
        update = SceneUpdate(deletions=[SceneEntityDeletion(timestamp=stamp, type=SceneEntityDeletionType.All)],
                             entities=entities)
        self._log(self.ch_detections, "/perception/detections", update, t)


def _finite_default(o: Any) -> Any:
    if hasattr(o, "tolist"):
        return o.tolist()
    return str(o)


_STATE_SCHEMA = {"title": "aerohumanoid.StateTransition", "type": "object",
                 "properties": {"state": {"type": "string"}, "previous": {"type": ["string", "null"]}}}
_EVENT_SCHEMA = {"title": "aerohumanoid.MissionEvent", "type": "object",
                 "properties": {"event": {"type": "string"}, "detail": {"type": "object"}}}
_VEC3 = {"type": "array", "items": {"type": ["number", "null"]}, "minItems": 3, "maxItems": 3}
_SETPOINT_SCHEMA = {"title": "aerohumanoid.FlightSetpoint", "type": "object", "properties": {
    "mode": {"type": "string"}, "position": _VEC3, "velocity": _VEC3, "rpy": _VEC3,
    "contact_force_target": {"type": ["number", "null"]},
    "accel_z_limits": {"type": ["array", "null"], "items": {"type": "number"}}}}
_CONTACT_SCHEMA = {"title": "aerohumanoid.Contacts", "type": "object", "properties": {
    **{k: {"type": ["number", "null"]} for k in ("left", "right", "true_left", "true_right", "target")},
    "links": {"type": "array", "items": {"type": "object", "properties": {
        "link": {"type": "string"}, "force": {"type": "number"}}}}}}


class McapRecorder(FoxglovePublisher):
    """Writes the run to an MCAP file at ``path`` (overwritten), with the robot's URDF and the run's
    report attached; the report gets ``record: path``."""

    def __init__(self, path: str | Path, images: bool = True, *, context: foxglove.Context | None = None,
                 state_rate: float = STATE_RATE) -> None:
        super().__init__(context, images=images, state_rate=state_rate)
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.writer: Any = None
        """The file's writer, opened by the run's first event (its setup's messages come before its start):
        a run refused before it has any leaves the path as it was."""

    def _open(self) -> None:
        if self.writer is None:
            self.writer = foxglove.open_mcap(self.path, allow_overwrite=True, context=self.context)

    def on_message(self, t: float, text: str) -> None:
        self._open()
        super().on_message(t, text)

    def on_state(self, t: float, state: str) -> None:
        self._open()
        super().on_state(t, state)

    def on_start(self, runner: Runner) -> None:
        self._open()
        super().on_start(runner)
        from aerohumanoid.control.urdf import robot_urdf

        now = time.time_ns()
        self.writer.attach(log_time=self._epoch_ns, create_time=now, name="robot.urdf", media_type="application/xml",
                           data=robot_urdf(self.backend.model).encode())

    def on_end(self, report: dict[str, Any]) -> None:
        self._open()  # a run that failed before it started (setup, arming) still has its record
        super().on_end(report)
        report["record"] = str(self.path)
        self.writer.write_metadata("run", {k: str(report.get(k)) for k in (
            "mission", "outcome", "robot_time", "wall_time", "world", "file")})
        now = time.time_ns()
        self.writer.attach(log_time=now, create_time=now, name="report.json", media_type="application/json",
                           data=json.dumps(report, default=_finite_default).encode())
        self.close()

    def close(self) -> None:
        """Finish the file (also after a run that never started)."""
        self.detach()
        if self.writer is not None:
            self.writer.close()
            self.writer = None
