"""A checked mission as plain data: :class:`Mission`, its :class:`Step` trees, and the names the
compiled machine uses (docs/architecture.md, "Routing"). :mod:`mission.language` builds these."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from aerohumanoid.behaviors.base import Args, Behavior
from aerohumanoid.control.params import RobotParams
from aerohumanoid.mission.errors import MissionError

SEPARATOR = "/"
"""Joins step names into state paths (``patrol/fly_0``)."""
FALLBACK = "fallback"
"""The state of the ``on_failure`` steps."""
FINALS = ("succeeded", "failed", "aborted")
"""How a sequence, and the mission, can end."""
OUTCOMES = ("succeeded", "failed", "timeout", "aborted")
"""Outcome keys of a step's ``on`` map (values of :class:`~aerohumanoid.behaviors.base.Outcome`)."""
KEYWORD_TARGETS = ("next", "succeed", "fail", "abort")
"""``on`` targets that are not sibling names."""
DEFAULT_WORLD = "flat"


DEFAULT_OUTCOMES = frozenset({"succeeded", "failed", "aborted"})
"""What a behaviour class that declares no ``outcomes`` may return."""


def declared_outcomes(cls: type[Behavior]) -> frozenset[str]:
    """The outcomes a behaviour class may return from ``start``/``step`` (its ``outcomes``)."""
    return frozenset(getattr(o, "value", o) for o in getattr(cls, "outcomes", DEFAULT_OUTCOMES)) - {"timeout"}


def step_outcomes(cls: type[Behavior] | None) -> frozenset[str]:
    """The outcomes a step can end with, so its ``on`` keys: the behaviour's own (a sequence: how its
    steps end it), and ``timeout``, which the runner sets."""
    own = frozenset(FINALS) if cls is None else declared_outcomes(cls)
    return own | {"timeout"}


def join(parent: str | None, name: str) -> str:
    """The state path of ``name`` inside ``parent`` (None or '': the top level)."""
    return f"{parent}{SEPARATOR}{name}" if parent else name


def default_on() -> dict[str, str]:
    """``succeeded`` → ``next``, every other outcome → ``fail`` (docs/missions.md, "Steps")."""
    return {"succeeded": "next", "failed": "fail", "timeout": "fail", "aborted": "fail"}


@dataclass(eq=False)
class Step:
    """One checked step: a behaviour with its arguments, or a ``sequence`` of child steps."""

    name: str
    key: str
    """The behaviour's YAML key, or ``"sequence"``."""
    behavior: type[Behavior] | None
    """None for a sequence."""
    args: Args | None
    """Checked arguments (None for a sequence, or when they were invalid)."""
    line: int
    col: int
    path: tuple[str, ...] = ()
    """Names from the top level down to this step."""
    timeout: float | None = None
    """s, robot time."""
    retry: int = 0
    on: dict[str, str] = field(default_factory=default_on)
    """outcome → target, defaults filled in."""
    children: list[Step] = field(default_factory=list)
    on_failure: str | None = None
    """This subtree's own fallback: 'safe', 'none' or 'steps' (then ``fallback`` holds them); None:
    the enclosing one's."""
    fallback: list[Step] = field(default_factory=list)

    @property
    def is_sequence(self) -> bool:
        return self.behavior is None

    @property
    def path_str(self) -> str:
        """``"approach/fly_0"``: the step's state path in the compiled machine."""
        return SEPARATOR.join(self.path)

    def walk(self) -> Iterable[Step]:
        """This step and all steps below it, depth first."""
        yield self
        for c in self.children:
            yield from c.walk()


@dataclass(eq=False)
class Mission:
    """A checked mission file."""

    name: str
    steps: list[Step]
    file: str = "<mission>"
    description: str = ""
    world: str = DEFAULT_WORLD
    world_params: dict[str, Any] = field(default_factory=dict)
    robot_overrides: dict[str, Any] = field(default_factory=dict)
    robot_at: tuple[int, int] = (1, 1)
    """(line, col) of the ``robot:`` overrides in the file."""
    robot: RobotParams | None = None
    """The default robot parameters with ``robot_overrides`` applied."""
    params: dict[str, Any] = field(default_factory=dict)
    """After ``--set`` overrides."""
    on_failure: str = "safe"
    """'safe', 'none' or 'steps' (then ``fallback`` holds them)."""
    fallback: list[Step] = field(default_factory=list)
    """Steps run after ``fail``/``abort`` (for 'safe': one SafeStop step); empty for 'none'."""
    line: int = 1
    col: int = 1

    def walk(self) -> Iterable[Step]:
        """Every step of the mission and of every fallback, depth first."""
        for s in [*self.steps, *self.fallback]:
            yield from s.walk()
        for s in [*self.steps]:
            for inner in s.walk():
                for f in inner.fallback:
                    yield from f.walk()


def subtree_fallback(path: str) -> str:
    """The state name of the fallback of the step at ``path`` (``fallback__patrol__fly_0``)."""
    return FALLBACK + "__" + path.replace(SEPARATOR, "__")


def unimplemented(mission: Mission) -> list[MissionError]:
    """An error at every step whose behaviour is not implemented yet (``run`` refuses these)."""
    errors = []
    for s in mission.walk():
        if s.behavior is not None and not s.behavior.implemented:
            issue = getattr(s.behavior, "issue", "") or "planned"
            errors.append(MissionError(f"behaviour '{s.key}' is not implemented yet ({issue})",
                                       mission.file, s.line, s.col))
    return errors
