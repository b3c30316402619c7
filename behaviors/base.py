"""What every behaviour is, what it sees of the robot, and what it may return.

A behaviour never blocks. The runner builds one instance per mission step before the run and calls
:meth:`Behavior.setup` on each; then, each time the step is entered, :meth:`Behavior.start` (which
calls ``on_enter``), then :meth:`Behavior.step` (which calls ``tick``) at the control rate (100 Hz
robot time) until it returns an :class:`Outcome`, then :meth:`Behavior.finish` (``on_exit``). An
operator pause calls ``pause`` and, later, ``resume``. The behaviour sees the robot only through
:class:`Robot`, which ``worlds/`` implements for PyBullet and a driver implements on the robot. The
contract and a template behaviour are in docs/behaviors.md.
"""

from __future__ import annotations

import enum
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, ClassVar, Generic, Protocol, TypeVar

import numpy as np
from pydantic import BaseModel, ConfigDict, model_validator

from aerohumanoid.behaviors.trail import Trail
from aerohumanoid.control.model import RobotModel
from aerohumanoid.control.params import RobotParams
from aerohumanoid.control.types import FlightMode, FlightSetpoint, Mode, RobotState

if TYPE_CHECKING:  # only for the annotation: importing perception loads OpenCV (0.3 s)
    from aerohumanoid.perception.calibration import StereoCalibration


class Outcome(str, enum.Enum):
    """How a step ended."""

    SUCCEEDED = "succeeded"
    """It did what it was asked."""
    FAILED = "failed"
    """It could not, and says why in its message."""
    TIMEOUT = "timeout"
    """It ran past the step's ``timeout`` (set by the runner, never by a behaviour)."""
    ABORTED = "aborted"
    """The operator (Ctrl-C) or the runner stopped it."""


class Robot(Protocol):
    """The robot as behaviours see it."""

    params: RobotParams
    model: RobotModel
    """The kinematic model built from ``params`` (postures, forward kinematics)."""
    setpoint: FlightSetpoint
    """The flight setpoint last given (FlightMode.OFF at start)."""
    camera: StereoCalibration | None
    """The head stereo camera's calibration (None: this robot has no camera)."""

    def state(self) -> RobotState:
        """The sensed state now."""
        ...

    def set_flight(self, setpoint: FlightSetpoint) -> None:
        """Target of the onboard 100 Hz flight controller (FlightMode.OFF stops the rotors)."""
        ...

    def set_joint_targets(self, targets: Mapping[str, float], speed: float | None = None) -> None:
        """rad, position targets of named joints; ``speed`` rad/s limits the motion (None: servo max)."""
        ...

    def set_grippers(self, closed: bool) -> None: ...

    def set_clutch(self, angle: float | None) -> None:
        """rad, lock the clutch at ``angle`` (torso pitch − flight-unit pitch); None releases it."""
        ...

    def set_mode(self, mode: Mode) -> None:
        """Declare the locomotion mode (the flight controller and the log follow it)."""
        ...

    def stereo_images(self) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) HxWx3 uint8 images from the head camera, taken now."""
        ...


class Args(BaseModel):
    """Base of every behaviour's argument model: unknown keys are errors, numbers are finite, and a
    boolean is never taken for a number (YAML's ``true`` is not 1 m)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _no_booleans_for_numbers(cls, data: Any) -> Any:
        if isinstance(data, dict):
            for name, info in cls.model_fields.items():
                if name in data and _takes_numbers(info.annotation) and _has_bool(data[name]):
                    raise ValueError(f"'{name}': expected a number, got a boolean ({data[name]!r})")
        return data


def _takes_numbers(annotation: Any) -> bool:
    """Whether a field's type is made of numbers (float, int, tuples of them, optional), not bool."""
    text = str(annotation)
    return ("float" in text or "int" in text) and "bool" not in text


def _has_bool(value: Any) -> bool:
    if isinstance(value, bool):
        return True
    return isinstance(value, (list, tuple)) and any(isinstance(v, bool) for v in value)


@dataclass
class Context:
    """What the runner shares with the behaviour it ticks."""

    robot: Robot
    dt: float
    """s, control period."""
    metrics: Any = None
    """The runner's metrics recorder (see mission.metrics)."""
    world_objects: Mapping[str, Any] = field(default_factory=dict)
    """Object name → pose etc. as the world gives them (the paper gave object poses)."""
    messages: list[str] = field(default_factory=list)
    trail: Trail = field(default_factory=Trail)
    """Where the robot has stood and flown this run (the runner adds each tick; behaviors/trail.py)."""
    wall_clock: bool = False
    """True where robot time is the wall clock (the robot, the SITL over the wire): nothing may wait
    there. False in simulation, where a tick may wait for slow work (behaviors/background.py)."""

    def say(self, msg: str) -> None:
        """Record a human-readable note (printed by the CLI, stored in the report)."""
        self.messages.append(msg)

    @property
    def state(self) -> RobotState:
        return self.robot.state()


METRIC_NAME = re.compile(r"[a-z][a-z0-9_]*")
"""A metric's name: what a scenario's ``expect.metrics`` writes before any ``.suffix``."""


@dataclass(frozen=True)
class Metric:
    """A metric a behaviour (or the runner's recorder) can put in the run report's ``metrics``
    (docs/missions.md, "Metrics"): a number, unless ``axes`` or ``per_behavior`` says otherwise."""

    name: str
    unit: str
    """SI unit of the value (of each element): "m", "m/s", "rad", "N"."""
    meaning: str
    """One line: what it measures, and when."""
    axes: tuple[str, ...] = ()
    """A list with one element per axis, named here (("x", "y", "z")); a scenario reaches one by
    index (``name.0``). Empty: not a list."""
    per_behavior: bool = False
    """A mapping, behaviour key → value (``name.fly``)."""
    segment: str | None = None
    """Computed over the ticks of this ``ctx.metrics.segment`` only: a run reports it only if one of
    its steps opens that segment (:meth:`Behavior.opens_segments`)."""

    def __post_init__(self) -> None:
        if not METRIC_NAME.fullmatch(self.name):
            raise ValueError(f"bad metric name {self.name!r}: use [a-z][a-z0-9_]*")
        if self.axes and self.per_behavior:
            raise ValueError(f"metric {self.name!r} is either per axis or per behaviour, not both")

    def describe(self) -> str:
        """One line for ``mission behaviors``: ``name [unit], per axis x|y|z — meaning``."""
        shape = f", per axis {'|'.join(self.axes)}" if self.axes else ", per behaviour" if self.per_behavior else ""
        return f"{self.name} [{self.unit}]{shape} — {self.meaning}"


A = TypeVar("A", bound=Args)
"""A behaviour's argument model."""

ENDS: frozenset[Outcome] = frozenset({Outcome.SUCCEEDED, Outcome.FAILED})
"""What most behaviours may return (``timeout`` and ``aborted`` come from the runner)."""


class Behavior(Generic[A]):
    """A mission step's behaviour (docs/behaviors.md). Subclasses set ``name``, ``Args``,
    ``outcomes`` and the mode rules, and override the hooks; the runner calls ``setup`` once, then
    ``start`` / ``step`` / ``finish`` (and ``pause`` / ``resume``), never the hooks directly."""

    name: ClassVar[str]
    """The YAML key."""
    Args: ClassVar[type[Args]]
    summary: ClassVar[str] = ""
    needs_modes: ClassVar[frozenset[Mode] | None] = None
    """Modes the step may start in (None: any)."""
    needs_holding: ClassVar[bool | None] = None
    """True: must hold an object; False: hands must be empty; None: either."""
    phases: ClassVar[tuple[str, ...]] = ()
    """Named phases, compiled as nested states (visible in ``mission graph``); the first is where
    every entry starts."""
    implemented: ClassVar[bool] = True
    needs_camera: ClassVar[bool] = False
    """True if the behaviour looks through the head camera (``ctx.robot.stereo_images()``): a mission
    with such a step gets the camera in simulation and has it checked before the robot flies."""
    outcomes: ClassVar[frozenset[Outcome]]
    """What ``start`` / ``step`` may return (never ``timeout``: the runner sets it; ``aborted`` comes
    from the runner too). Every implemented behaviour declares it (checked at class creation)."""
    metrics: ClassVar[tuple[Metric, ...]] = ()
    """Every metric the step can put (``ctx.metrics.put`` / ``put_max`` / ``sample``), its own and its
    parts' (a part has the same ``name``): scenario files are checked against these, and a test reads
    each behaviour's source for names it puts without declaring them (docs/missions.md, "Metrics")."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        declared = getattr(cls, "outcomes", None)
        if cls.implemented and "tick" in cls.__dict__ and declared is None:
            raise TypeError(f"behaviour {cls.__name__} must declare its 'outcomes'")
        if declared is not None and Outcome.TIMEOUT in declared:
            raise TypeError(f"behaviour {cls.__name__} declares 'timeout', which only the runner sets")
        metrics = cls.metrics if isinstance(cls.metrics, tuple) else ()
        names = [m.name for m in metrics if isinstance(m, Metric)]
        if metrics is not cls.metrics or len(names) != len(metrics) or len(set(names)) != len(names):
            raise TypeError(f"behaviour {cls.__name__}: 'metrics' is a tuple of Metric with distinct names")

    def __init__(self, args: A) -> None:
        """Cheap: keep the (already checked) arguments; heavy work goes in :meth:`setup`."""
        self.args: A = args
        self.phase: str | None = self.phases[0] if self.phases else None
        self.message: str = ""
        self.elapsed: float = 0.0
        """s of (unpaused) robot time since the step was entered, to the end of the current tick."""
        self.phase_elapsed: float = 0.0
        """s of (unpaused) robot time since the current phase began, to the end of the current tick."""

    # What the mode and hands are after the step succeeds; the compiler follows these statically.
    @classmethod
    def leaves_mode(cls, args: A, mode: Mode) -> Mode:
        return mode

    @classmethod
    def leaves_holding(cls, args: A, holding: str | None) -> str | None:
        return holding

    @classmethod
    def opens_segments(cls, args: A) -> frozenset[str]:
        """The ``ctx.metrics.segment`` labels a step with these arguments may set that a recorder metric
        is computed over (:attr:`Metric.segment`; ``fly`` with ``hover`` > 0: ``"hover"``)."""
        return frozenset()

    # ---- hooks (override these) ----------------------------------------------------------------
    def setup(self, ctx: Context) -> None:
        """Once per run, before the robot moves and before the first ``start``: one-off heavy work
        (a detector, the clutch design)."""

    def on_enter(self, ctx: Context) -> Outcome | None:
        """Each entry (a retry re-enters the same instance: reset per-entry state here). Return
        ``self.fail(why)`` to end the step at once; raising is the same, with the exception's text."""
        return None

    def tick(self, ctx: Context) -> Outcome | None:
        """One control tick; None while still running. Must return at once."""
        raise NotImplementedError

    def on_exit(self, ctx: Context, outcome: Outcome) -> None:
        """Once when the step ends, whatever the outcome."""

    def pause(self, ctx: Context) -> None:
        """Operator pause: hold safely until :meth:`resume`. The default holds what is commanded:
        the flight setpoint stays, without its velocity feed-forward; the joints keep their targets."""
        hold_flight(ctx)

    def resume(self, ctx: Context) -> None:
        """Continue where the pause left off (the next ``tick`` commands again). Time paused is not
        counted in ``elapsed`` / ``phase_elapsed``."""

    # ---- the lifecycle the runner calls (not overridden) ---------------------------------------
    def start(self, ctx: Context) -> Outcome | None:
        """Enter the step: message cleared, first phase, clocks at 0, then ``on_enter``."""
        self.message = ""
        self.phase = self.phases[0] if self.phases else None
        self.elapsed = self.phase_elapsed = 0.0
        return self.on_enter(ctx)

    def step(self, ctx: Context) -> Outcome | None:
        """One control tick: the clocks advance by ``ctx.dt``, then ``tick``. So ``tick`` sees the time
        at the end of its own tick: ``elapsed`` is k dt at the k-th tick of the step, ``phase_elapsed``
        k dt at the k-th tick after the ``set_phase`` call (the same count wherever the phase began)."""
        self.elapsed += ctx.dt
        self.phase_elapsed += ctx.dt
        return self.tick(ctx)

    def finish(self, ctx: Context, outcome: Outcome) -> None:
        """Leave the step (``on_exit``)."""
        self.on_exit(ctx, outcome)

    # ---- helpers -------------------------------------------------------------------------------
    def fail(self, message: str) -> Outcome:
        """``failed``, with ``message`` saying why."""
        self.message = message
        return Outcome.FAILED

    def set_phase(self, phase: str) -> None:
        """Move to a named phase (the runner mirrors it as a nested state) and restart its clock."""
        if phase not in self.phases:
            raise ValueError(f"{type(self).__name__} has no phase {phase!r} (phases: {', '.join(self.phases)})")
        self.phase = phase
        self.phase_elapsed = 0.0


def hold_flight(ctx: Context) -> None:
    """Hold the flight setpoint as commanded, without its velocity feed-forward (rotors off: nothing)."""
    sp = ctx.robot.setpoint
    if sp.mode != FlightMode.OFF:
        ctx.robot.set_flight(replace(sp, velocity=np.zeros(3), reset_integrators=False))


def needs_camera(mission: Any) -> bool:
    """Whether any step of ``mission`` (a checked Mission, fallbacks included) looks through the camera."""
    return any(s.behavior is not None and getattr(s.behavior, "needs_camera", False) for s in mission.walk())
