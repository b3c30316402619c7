"""``place_on_wall``: find an ArUco marker on a wall, fly the held object to it and press it on
(paper IV-C, aerial manipulation).

Phases (nested states of the step):

* **search** — turn in yaw at :data:`SEARCH_RATE` until the head stereo camera sees the marker, for at
  most ``search`` degrees (then ``failed``: the marker is not in view).
* **approach** — fly until the held object's face is ``standoff`` m in front of the marker, facing the
  wall. The target is set from the marker's world position as the camera measures it (stereo, posed by
  the robot's own state: :class:`~aerohumanoid.behaviors.perceive.PendingLook`), re-detected all the way;
  losing the marker for more than :data:`LOST_TIME` s is ``failed``, never a blind push.
* **push** — move into the wall at :data:`PUSH_SPEED` until the stall detector (perception/stall.py,
  paper: "the time variation of the position was below a threshold") reports contact. No contact
  within ``standoff`` + :data:`PUSH_MARGIN` m: there is no wall — back away, then ``failed``.
* **hold** — keep pressing for ``hold`` s.
* **release** — open the grippers (the plate stays only if its adhesive took).
* **back_away** — fly :data:`BACK_AWAY` m back from the wall, arms to the flight posture; then check,
  by motion capture, that the object stayed on the wall within :data:`PLACED` of the marker, and put
  ``placement_error`` (m, object's face centre to the marker's centre as the camera measured it).

From the search to contact the object's face is kept parallel to the wall by feedback of both hand
pitch joints on the object's pitch, as in the paper. The object's pitch is the motion-capture
measurement of the object (``ctx.world_objects``), as the paper's was; the wall is taken as vertical,
so the face is held vertical ("horizontal to the ground" in the paper's words).

Frames: world; yaw-frame = the world rotated by the robot's yaw. The camera takes a stereo pair only
during search and approach, at the rate each needs: :data:`SEARCH_FRAME_RATE` while turning,
:data:`FAR_FRAME_RATE` on the far approach, :data:`NEAR_FRAME_RATE` close to the standoff point.
The tick takes the pair; its detection runs on a thread and is taken :data:`DETECT_TIME` later
(behaviors/background.py).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from pydantic import Field, field_validator

from aerohumanoid.behaviors.background import Background
from aerohumanoid.behaviors.base import ENDS, Args, Behavior, Context, Metric, Outcome
from aerohumanoid.behaviors.objects import WorldObject, world_object
from aerohumanoid.behaviors.perceive import PendingLook, WorldMarker
from aerohumanoid.behaviors.setpoints import current_reference
from aerohumanoid.control.arm_ik import DualArmIK, GripTarget
from aerohumanoid.control.model import rotation
from aerohumanoid.control.trajectory import wrap_angle
from aerohumanoid.control.types import FlightMode, FlightSetpoint, Mode
from aerohumanoid.perception.calibration import aruco_dictionary, load_calibration
from aerohumanoid.perception.stall import StallDetector, StallSettings
from aerohumanoid.perception.stereo import StereoMarkerDetector, StereoSettings

SEARCH_RATE = math.radians(20.0)
"""rad/s, yaw turn while searching."""
SEARCH_FRAME_RATE = 1.5
"""Hz, stereo frames while searching: the view turns 13° between frames, so a marker crosses the
field of view in several (rendering is the costly part of a frame)."""
FAR_FRAME_RATE = 1.25
"""Hz, stereo frames on the far approach: the target moves at most 0.16 m between them, far from the goal."""
NEAR_FRAME_RATE = 2.5
"""Hz, stereo frames within :data:`NEAR_DISTANCE` of the standoff point, where the estimate settles
(the mean of :data:`ESTIMATE_FRAMES`) before arrival is judged."""
NEAR_DISTANCE = 0.25
"""m, the held object's face this close to its standoff point counts as near."""
LOST_TIME = 3.0
"""s, longest the marker may go unseen during the approach."""
ESTIMATE_FRAMES = 6
"""the marker's position is the mean of this many latest detections."""
APPROACH_SPEED = 0.2
"""m/s."""
APPROACH_ACCEL = 0.3
"""m/s²."""
YAW_RATE = math.radians(25.0)
"""rad/s, turn rate of the yaw reference during the approach."""
ARRIVE_POSITION = 0.006
"""m, the object's face this close to its standoff point counts as there."""
FACE_GAIN = 0.5
"""1/s, integral gain that moves the reference in the wall's plane until the object's face (measured)
lines up with the marker: it takes up the flight controller's steady error and the object's sag."""
FACE_RANGE = 0.05
"""m, largest such correction."""
FACE_NEAR = 0.05
"""m, the correction integrates only once the face is this close to its goal."""
ARRIVE_PITCH = math.radians(1.5)
"""rad, object pitch error at which the face counts as parallel to the wall."""
ARRIVE_TIME = 1.0
"""s, all arrival conditions held this long before the push."""
PUSH_SPEED = 0.05
"""m/s, towards the wall (the stall detector's slow-approach figure)."""
PUSH_MARGIN = 0.15
"""m, the push goes at most this far past where the wall should be."""
PRESS_DEPTH = 0.03
"""m, while holding, the reference sits this far into the wall from the contact point."""
RELEASE_TIME = 0.5
"""s, grippers opening before backing away."""
BACK_AWAY = 0.3
"""m, backed away from the wall."""
BACK_SPEED = 0.1
"""m/s."""
ARMS_CLEAR = 0.08
"""m backed away before the arms return to the flight posture."""
STAYED = 0.02
"""m, the object's face must stay within this of the wall plane after release."""
PLACED = 0.05
"""m, and its face centre within this of the marker centre (a plate that slid down the wall, or fell
and lies against its foot, is within STAYED of the wall plane but not placed)."""
PITCH_GAIN = 2.0
"""1/s, integral gain of the hand pitch joints on the object's pitch error."""
PITCH_RANGE = 0.6
"""rad, largest correction of the hand pitch joints."""
PRESENT = (0.15, -0.11)
"""m, (x, z) of the grip points in the base frame while placing: the object low enough in front that
the camera sees the marker over it, far enough forward that its face leads the rotors."""
DETECT_TIME = 0.1
"""s of robot time a stereo pair's detection is given, off the tick (behaviors/perceive.py's
PendingLook): 40-51 ms on the robot path of the 2-core development machine, in the tick before."""
PRESENT_TIME = 0.1
"""s of robot time the presenting posture's IK solve is given (behaviors/background.py): one solve, ~15-40
ms on the 2-core development machine; the arms hold the carry posture until it is taken. On the tick
in flight, it once took 0.5-2 s of wall time on a loaded machine (docs/robot.md)."""
ARM_SPEED = 0.5
"""rad/s."""
HEAD_TILT = 0.2
"""rad, the head pitches down this much (camera centred on the marker below it)."""


@functools.cache
def marker_dictionary() -> tuple[str, int]:
    """(name, number of ids) of the ArUco dictionary of the head camera's calibration (the shipped
    perception/head_camera.yaml, which ``mission run`` uses): ids are 0 … number − 1."""
    name = load_calibration().dictionary
    return name, int(aruco_dictionary(name).bytesList.shape[0])


class PlaceOnWallArgs(Args):
    marker: int = Field(ge=0, description="ArUco id of the marker that marks the spot (an id of the head "
                        "camera's dictionary)")
    standoff: float = Field(0.35, gt=0, description="distance of the held object's face from the wall "
                            "at the end of the approach, before pushing", json_schema_extra={"unit": "m"})
    hold: float = Field(3.0, ge=0, description="time to press the object on the wall before release",
                        json_schema_extra={"unit": "s"})
    marker_size: float | None = Field(None, gt=0, description="side of the marker's black square "
                                      "(default: the camera calibration's)", json_schema_extra={"unit": "m"})
    search: float = Field(360.0, gt=0, le=720, description="largest yaw turn while searching for the marker",
                          json_schema_extra={"unit": "deg"})

    @field_validator("marker")
    @classmethod
    def _in_the_dictionary(cls, v: int) -> int:
        name, n = marker_dictionary()
        if v >= n:
            raise ValueError(f"marker {v} is not in the camera's ArUco dictionary {name} (ids 0..{n - 1})")
        return v


def object_pitch(T: np.ndarray) -> float:  # noqa: N803
    """rad, pitch of the object's x axis (its face normal) below the horizontal (Z-Y-X Euler pitch)."""
    return float(math.asin(max(-1.0, min(1.0, -T[2, 0]))))


def object_yaw(T: np.ndarray) -> float:  # noqa: N803
    """rad, heading of the object's x axis."""
    return math.atan2(T[1, 0], T[0, 0])


def face_centre(obj: WorldObject) -> np.ndarray:
    """(3,) m, world: centre of the object's +x face (the plate's adhesive face), measured."""
    T = obj.pose()
    return T[:3, 3] + T[:3, 0] * obj.size[0] / 2


def _rz(yaw: float) -> np.ndarray:
    """(3, 3) rotation by ``yaw`` rad about the world z."""
    return rotation((0.0, 0.0, 1.0), yaw)


class PlaceOnWall(Behavior[PlaceOnWallArgs]):
    name = "place_on_wall"
    Args = PlaceOnWallArgs
    summary = "Find a marker, fly to it and press the held object onto the wall (paper IV-C)."
    needs_modes = frozenset({Mode.AIR})
    needs_holding = True
    phases = ("search", "approach", "push", "hold", "release", "back_away")
    needs_camera = True
    outcomes = ENDS
    metrics = (
        Metric("placement_error", "m", "object's face centre to the marker centre, after backing away"),
        Metric("placement_pitch_error", "rad", "|pitch| of the held object when it touched the wall"),
    )

    @classmethod
    def leaves_holding(cls, args: PlaceOnWallArgs, holding: str | None) -> str | None:
        return None

    # ------------------------------------------------------------------ lifecycle
    def setup(self, ctx: Context) -> None:
        calib = ctx.robot.camera
        self._detector: StereoMarkerDetector | None = None
        if calib is not None:
            a = self.args
            settings = StereoSettings() if a.marker_size is None else StereoSettings(marker_size=a.marker_size)
            self._detector = StereoMarkerDetector(calib, settings)
        self._ik = DualArmIK(ctx.robot.model)

    def on_enter(self, ctx: Context) -> Outcome | None:
        s = ctx.state
        self._carry: dict[str, float] = {}
        self._failure: str | None = None
        self._ref, self._yaw_ref = current_reference(ctx)
        self._vel = np.zeros(3)
        self._reset = False
        self._seen: list[WorldMarker] = []
        self._estimate: tuple[np.ndarray, np.ndarray] | None = None
        self._last_seen = -math.inf
        self._next_frame = 0.0
        self._looking: PendingLook | None = None
        self._turned = 0.0
        self._frames = 0
        self._obj = world_object(ctx, s.holding) if s.holding else None
        self._presenting: Background | None = None
        if s.mode != Mode.AIR:
            return self.fail(f"the robot is not flying (mode {s.mode.value})")
        if self._obj is None:
            return self.fail("the hands hold no object the robot can track")
        if self._detector is None:
            return self.fail("this robot has no head camera calibration to look for the marker with")
        self._present(ctx)
        self._dq = 0.0
        self._offset: np.ndarray | None = None
        self._yaw_offset = 0.0
        self._stall = StallDetector(StallSettings())
        self._pushed = 0.0
        self._pitch_avg = 0.0
        self._arrive_t = 0.0
        self._bias = np.zeros(3)
        self._face_avg = np.ones(3)
        return None

    def _present(self, ctx: Context) -> None:
        """Present the object: low and forward, face level (solved off the tick, :meth:`_presented`);
        the head looks down at the wall now."""
        robot = ctx.robot
        s = ctx.state
        ik = self._ik
        self._carry = {k: v for k, v in s.joints.items() if robot.model.links[robot.model.index[k]].group == "arm"}
        self._arms = dict(self._carry)  # until the presenting posture is solved
        torso, joints = s.joints.get("torso", 0.0), dict(s.joints)
        targets = []
        for chain in (ik.left, ik.right):
            p, c, _ = chain.grip(chain.names_of(joints), torso)
            targets.append(GripTarget(np.array([PRESENT[0], p[1], PRESENT[1]]), c, np.array([1.0, 0.0, -1.0])))
        self._presenting = Background(lambda: ik.solve(targets[0], targets[1], torso, joints), PRESENT_TIME,
                                      wall_clock=ctx.wall_clock, name="place_on_wall: presenting posture",
                                      now=self.elapsed)
        head = robot.model.postures["air"].get("head", 0.0)
        robot.set_joint_targets({"head": head + HEAD_TILT}, speed=ARM_SPEED)

    def _presented(self, ctx: Context) -> None:
        """Once the presenting posture is solved, the arms go to it (the carry posture if it fell short)."""
        assert self._presenting is not None
        if not self._presenting.ready(self.elapsed):
            return
        sol = self._presenting.result()
        self._presenting = None
        if sol.ok(0.01, math.radians(25.0)):
            self._arms = sol.joints
            ctx.robot.set_joint_targets(self._arms, speed=ARM_SPEED)

    # ------------------------------------------------------------------ measurements
    def _look(self, ctx: Context, rate: float) -> bool:
        """Take a frame if one is due (at ``rate`` Hz; detected off the tick, DETECT_TIME later); True
        if a detection that came in this tick saw the marker."""
        seen: list[WorldMarker] = []
        looking = self._looking
        if looking is not None and looking.ready(self.elapsed):
            self._looking = None
            seen = looking.markers()
            if seen:
                self._seen = (self._seen + [seen[0]])[-ESTIMATE_FRAMES:]
                self._last_seen = looking.taken  # when the pair was taken
                self._estimate = None  # the marker's estimate changes only with a new frame (:meth:`_marker`)
        if self._looking is None and self.elapsed + 1e-9 >= self._next_frame:
            self._next_frame = self.elapsed + 1.0 / rate
            self._frames += 1
            assert self._detector is not None
            self._looking = PendingLook(ctx.robot, self._detector, [self.args.marker], DETECT_TIME,
                                        wall_clock=ctx.wall_clock, now=self.elapsed)
        return bool(seen)

    def _marker(self) -> tuple[np.ndarray, np.ndarray]:
        """(centre (3,) m, horizontal unit normal towards the robot (3,)) of the marker, world: the
        mean of the frames seen, worked out once per new frame (it is asked for every tick)."""
        if self._estimate is None:
            m = np.mean([w.position for w in self._seen], axis=0)
            n = np.mean([w.normal for w in self._seen], axis=0)
            n[2] = 0.0
            self._estimate = m, n / np.linalg.norm(n)
        m, n = self._estimate
        return m.copy(), n.copy()

    def _track_object(self, ctx: Context) -> None:
        """Filter the object's face offset from the CoG (yaw frame) and its yaw relative to the robot."""
        assert self._obj is not None
        s = ctx.state
        T = self._obj.pose()
        off = _rz(-s.rpy[2]) @ (face_centre(self._obj) - s.position)
        dyaw = wrap_angle(object_yaw(T) - s.rpy[2])
        if self._offset is None:
            self._offset, self._yaw_offset = off, dyaw
        else:
            self._offset = self._offset + 0.05 * (off - self._offset)
            self._yaw_offset += 0.05 * wrap_angle(dyaw - self._yaw_offset)

    def _level_object(self, ctx: Context) -> float:
        """Integral feedback of both hand pitch joints on the object's pitch; returns the pitch error (rad)."""
        assert self._obj is not None
        err = -object_pitch(self._obj.pose())
        self._dq = max(-PITCH_RANGE, min(PITCH_RANGE, self._dq + PITCH_GAIN * err * ctx.dt))
        ctx.robot.set_joint_targets({k: v + self._dq for k, v in self._arms.items() if k.endswith("_hand")},
                                    speed=ARM_SPEED)
        return err

    def _target(self) -> tuple[np.ndarray, float]:
        """(CoG-frame position (3,) m, yaw rad) that puts the object's face ``standoff`` m from the marker."""
        assert self._offset is not None
        m, n = self._marker()
        yaw = math.atan2(-n[1], -n[0]) - self._yaw_offset
        return m + n * self.args.standoff - _rz(yaw) @ self._offset + self._bias, yaw

    def _face_error(self, ctx: Context, depth: float | None) -> np.ndarray:
        """(3,) m, the object's face goal minus where it is (measured), world; the goal is ``depth`` m
        in front of the marker (None: only the error in the wall's plane)."""
        assert self._obj is not None
        m, n = self._marker()
        err = m - face_centre(self._obj)
        if depth is None:
            return err - (err @ n) * n
        return err + n * depth

    def _line_up(self, ctx: Context) -> None:
        """Integrate the face's in-plane error into the reference bias (see FACE_GAIN)."""
        lat = self._face_error(ctx, None)
        if np.linalg.norm(lat) < FACE_NEAR:
            self._bias = np.clip(self._bias + FACE_GAIN * lat * ctx.dt, -FACE_RANGE, FACE_RANGE)

    def _steer(self, ctx: Context, target: np.ndarray, speed: float) -> None:
        """Move the position reference towards ``target`` at ≤ ``speed`` with bounded acceleration."""
        d = target - self._ref
        dist = float(np.linalg.norm(d))
        want = np.zeros(3) if dist < 1e-6 else d / dist * min(speed, math.sqrt(2 * APPROACH_ACCEL * dist))
        dv = want - self._vel
        step = APPROACH_ACCEL * ctx.dt
        if np.linalg.norm(dv) > step:
            dv *= step / np.linalg.norm(dv)
        self._vel = self._vel + dv
        self._ref = self._ref + self._vel * ctx.dt
        if dist < 1e-4:
            self._ref, self._vel = target.copy(), np.zeros(3)

    def _command(self, ctx: Context) -> None:
        ctx.robot.set_flight(FlightSetpoint(FlightMode.POSE, self._ref.copy(), self._vel.copy(),
                                            np.array([0.0, 0.0, self._yaw_ref]), reset_integrators=self._reset))
        self._reset = False

    # ------------------------------------------------------------------ the tick
    def tick(self, ctx: Context) -> Outcome | None:
        a = self.args
        s = ctx.state
        if s.mode != Mode.AIR:
            return self.fail(f"the robot is not flying (mode {s.mode.value})")
        holding = s.holding is not None
        if self._presenting is not None:
            self._presented(ctx)
        if holding:
            self._track_object(ctx)
        if self.phase in ("search", "approach", "push") and not holding:
            return self.fail("the object slipped out of the hands")
        outcome: Outcome | None = None
        if self.phase == "search":
            outcome = self._search(ctx)
        elif self.phase == "approach":
            outcome = self._approach(ctx)
        elif self.phase == "push":
            self._push(ctx)
        elif self.phase == "hold":
            if self.phase_elapsed >= a.hold:
                self.set_phase("release")
                ctx.robot.set_grippers(False)
                self._ref, self._vel = np.array(s.position, float), np.zeros(3)
                self._reset = True  # the integrators carried the push and the object's weight
        elif self.phase == "release":
            if self.phase_elapsed >= RELEASE_TIME:
                m, n = self._marker()
                self._back_from = self._ref.copy()
                self._back_to = self._ref + n * BACK_AWAY
                self.set_phase("back_away")
        elif self.phase == "back_away":
            outcome = self._back_away(ctx)
        self._command(ctx)
        return outcome

    def _search(self, ctx: Context) -> Outcome | None:
        a = self.args
        if self.phase_elapsed > 0.3 and self._look(ctx, SEARCH_FRAME_RATE):  # let the head tilt first
            ctx.say(f"marker {a.marker} seen after turning {math.degrees(self._turned):.0f}°")
            self.set_phase("approach")
            return None
        self._level_object(ctx)
        if self._turned >= math.radians(a.search):
            return self.fail(f"marker {a.marker} not seen after turning {a.search:.0f}° "
                             f"({self._frames} stereo frames)")
        step = SEARCH_RATE * ctx.dt
        self._yaw_ref = wrap_angle(self._yaw_ref + step)
        self._turned += step
        return None

    def _approach(self, ctx: Context) -> Outcome | None:
        s = ctx.state
        near = self._offset is not None and np.linalg.norm(self._face_error(ctx, self.args.standoff)) < NEAR_DISTANCE
        self._look(ctx, NEAR_FRAME_RATE if near else FAR_FRAME_RATE)
        if self.elapsed - self._last_seen > LOST_TIME:
            return self.fail(f"lost sight of marker {self.args.marker} for {LOST_TIME:.0f} s during the approach")
        pitch_err = self._level_object(ctx)
        face_err = self._face_error(ctx, self.args.standoff)
        if np.linalg.norm(face_err) < FACE_NEAR:
            self._line_up(ctx)
        target, yaw = self._target()
        self._steer(ctx, target, APPROACH_SPEED)
        dyaw = wrap_angle(yaw - self._yaw_ref)
        self._yaw_ref = wrap_angle(self._yaw_ref + max(-YAW_RATE * ctx.dt, min(YAW_RATE * ctx.dt, dyaw)))
        # the robot's attitude and height jitter shake the object by mm: arrival is judged on averages
        self._pitch_avg += 0.05 * (pitch_err - self._pitch_avg)
        self._face_avg += 0.02 * (face_err - self._face_avg)
        # the target moves by the detections' jitter (mm): arrival is judged on the robot, not the reference
        arrived = (np.linalg.norm(target - self._ref) < 0.005 and abs(dyaw) < math.radians(0.5)
                   and np.linalg.norm(self._face_avg) < ARRIVE_POSITION
                   and np.linalg.norm(s.velocity) < 0.1 and abs(self._pitch_avg) < ARRIVE_PITCH)
        self._arrive_t = self._arrive_t + ctx.dt if arrived else 0.0
        if self._arrive_t >= ARRIVE_TIME:
            m, n = self._marker()
            self._push_dir = -n
            self._stall = StallDetector(StallSettings(), direction=self._push_dir)
            self._pushed = 0.0
            ctx.say(f"at the standoff: marker {self.args.marker} at "
                    f"[{m[0]:.3f}, {m[1]:.3f}, {m[2]:.3f}] m ({len(self._seen)} frames averaged); pushing")
            self.set_phase("push")
        return None

    def _push(self, ctx: Context) -> None:
        s = ctx.state
        pitch_err = self._level_object(ctx)
        before = self._bias.copy()
        self._line_up(ctx)
        self._ref = self._ref + (self._bias - before)
        if self._pushed < self.args.standoff + PUSH_MARGIN:
            step = PUSH_SPEED * ctx.dt
            self._ref = self._ref + self._push_dir * step
            self._vel = self._push_dir * PUSH_SPEED
            self._pushed += step
        else:
            self._vel = np.zeros(3)
            if self.phase_elapsed > (self.args.standoff + PUSH_MARGIN) / PUSH_SPEED + 2.0:
                self._failure = (f"no contact: the push did not stall within {PUSH_MARGIN:.2f} m past the "
                                 "marker's plane (no wall there?)")
                ctx.say(self._failure + "; backing away")
                m, n = self._marker()
                self._back_from = self._ref.copy()
                self._back_to = self._ref + n * (self._pushed + BACK_AWAY)
                self.set_phase("back_away")
                return
        # once the reference stops the robot stops too: that is no contact
        if self._stall.update(self.elapsed, s.position, pushing=bool(np.any(self._vel))):
            if ctx.metrics is not None:
                ctx.metrics.put("placement_pitch_error", abs(pitch_err))
            ctx.say(f"contact (stall) after pushing {self._pushed:.3f} m; object pitch error "
                    f"{math.degrees(pitch_err):.2f}°")
            self._ref = np.array(s.position, float) + self._push_dir * PRESS_DEPTH
            self._vel = np.zeros(3)
            self.set_phase("hold")

    def pause(self, ctx: Context) -> None:
        """In the air: hold the position reference where it is now. Pushing on the wall (push, hold):
        the reference stays where it is, so the force on the wall is held."""
        self._vel = np.zeros(3)
        self._command(ctx)

    def on_exit(self, ctx: Context, outcome: Outcome) -> None:
        if outcome != Outcome.SUCCEEDED and ctx.state.holding is not None and self._carry:
            # still holding: carry it as it was carried in, clear of the legs for a landing
            ctx.robot.set_joint_targets(self._carry, speed=ARM_SPEED)
            ctx.robot.set_joint_targets({"head": ctx.robot.model.postures["air"].get("head", 0.0)}, speed=ARM_SPEED)

    def _back_away(self, ctx: Context) -> Outcome | None:
        s = ctx.state
        self._steer(ctx, self._back_to, BACK_SPEED)
        if s.holding is None and np.linalg.norm(self._ref - self._back_from) >= ARMS_CLEAR and self._arms:
            air = ctx.robot.model.postures["air"]
            ctx.robot.set_joint_targets({k: air.get(k, 0.0) for k in self._arms}, speed=1.0)
            ctx.robot.set_joint_targets({"head": air.get("head", 0.0)}, speed=1.0)
            self._arms = {}
        if np.linalg.norm(self._ref - self._back_to) > 1e-3 or np.linalg.norm(s.position - self._back_to) > 0.05:
            return None
        if self._failure is not None:
            return self.fail(self._failure)
        assert self._obj is not None
        m, n = self._marker()
        face = face_centre(self._obj)
        off_wall = float((face - m) @ n)
        if abs(off_wall) > STAYED:
            return self.fail(f"the object did not stay on the wall (its face is {off_wall:.2f} m off the wall)")
        err = float(np.linalg.norm(face - m))
        if ctx.metrics is not None:
            ctx.metrics.put("placement_error", err)
        if err > PLACED:
            return self.fail(f"the object is not where it was placed: its face centre is {err * 1000:.0f} mm "
                             "from the marker centre (it slid or fell)")
        ctx.say(f"placed: object face centre {err * 1000:.0f} mm from the marker centre")
        return Outcome.SUCCEEDED


__all__ = ["PlaceOnWall", "PlaceOnWallArgs", "face_centre", "object_pitch"]
