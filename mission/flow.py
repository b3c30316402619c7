"""Static check of modes and hands: follow (mode, held object) along every route of the table.

The robot starts in leg mode with empty hands. A step that succeeds leaves what its behaviour's
``leaves_mode`` / ``leaves_holding`` say; a step that fails, times out or is aborted may have done
its work or not, so both are followed. Routes come from the compiled routing table
(:mod:`mission.compiler`), the same one the runner's machine executes, so ``on`` jumps, retries,
a sequence's timeout anywhere inside it, and the fallback are followed exactly as they run; a step
reachable in several states is checked in each, and an error says by which route it got there
(docs/missions.md, "Static checks").
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from aerohumanoid.control.types import Mode
from aerohumanoid.mission.compiler import FALLBACK, RETRY, CompiledMission, compile_mission
from aerohumanoid.mission.errors import MissionError
from aerohumanoid.mission.steps import Mission, Step

State = tuple[Mode, "str | None"]
"""(mode, name of the held object or None)."""
START: State = (Mode.LEG, None)
_VERB = {"succeeded": "succeeded", "failed": "failed", "timeout": "timed out", "aborted": "was aborted"}


@dataclass
class _Flow:
    compiled: CompiledMission
    errors: dict[tuple[int, str], MissionError] = field(default_factory=dict)
    seen: dict[State, str] = field(default_factory=dict)
    """Every state the robot can be in anywhere in the mission, with how it got there."""
    seen_in: dict[str, dict[State, str]] = field(default_factory=dict)
    """Each step's own fallback state → the states the robot can be in inside that step."""
    visited: set[tuple[str, State]] = field(default_factory=set)
    work: deque[tuple[str, State, str, Step | None, str]] = field(default_factory=deque)
    """(state entered, robot state, how it got there, the step whose ending led there, the route taken
    on the way that is not the straight one: a retry or an ``on`` jump)."""

    @property
    def file(self) -> str:
        return self.compiled.mission.file

    def error(self, step: Step, kind: str, message: str) -> None:
        key = (id(step), kind)
        if key not in self.errors:
            self.errors[key] = MissionError(message, self.file, step.line, step.col)

    def check(self, step: Step, state: State, how: str) -> None:
        cls = step.behavior
        if cls is None:
            return
        mode, holding = state
        if cls.needs_modes is not None and mode not in cls.needs_modes:
            need = " or ".join(sorted(m.value for m in cls.needs_modes))
            self.error(step, "mode", f"'{step.key}' needs mode {need}, but the robot is in {mode.value} "
                                     f"mode here ({how})")
        if cls.needs_holding is True and holding is None:
            self.error(step, "holding", f"'{step.key}' needs a held object, but the hands are empty here "
                                        f"({how})")
        if cls.needs_holding is False and holding is not None:
            self.error(step, "holding", f"'{step.key}' needs empty hands, but the robot holds '{holding}' "
                                        f"here ({how})")

    def leaves(self, step: Step, state: State) -> State:
        cls = step.behavior
        if cls is None or step.args is None:  # invalid arguments were reported already
            return state
        mode, holding = state
        return cls.leaves_mode(step.args, mode), cls.leaves_holding(step.args, holding)

    # ---- following routes ------------------------------------------------------------------------

    def enter(self, path: str, state: State, how: str, cause: Step | None = None, via: str = "") -> None:
        """The machine enters state ``path`` with the robot in ``state``."""
        self.seen.setdefault(state, _how(how, via))
        if (path, state) not in self.visited:
            self.visited.add((path, state))
            self.work.append((path, state, how, cause, via))

    def run(self) -> None:
        while self.work:
            path, state, how, cause, via = self.work.popleft()
            end = self.compiled.table.ends.get(path)
            if end is not None:
                if end.of is not None:  # a sequence ended: its own route goes on
                    seq = self.compiled.steps[end.of]
                    self.leave(seq, end.outcome, state, how, cause=cause or seq, via=via)
                continue
            step = self.compiled.steps[path]
            if step.is_sequence:
                if step.children:
                    self.enter(step.children[0].path_str, state, how, via=via)
                continue
            self.leaf(step, state, how, via)

    def leaf(self, step: Step, state: State, how: str, via: str = "") -> None:
        self.check(step, state, _how(how, via))
        after = self.leaves(step, state)
        for outer in self.compiled.chains[step.path_str]:
            r = self.compiled.table.route(outer.path_str, FALLBACK)
            if r is not None and r.dest in self.compiled.fallbacks:
                inside = self.seen_in.setdefault(r.dest, {})
                inside.setdefault(state, how)
                inside.setdefault(after, f"after {step.path_str}")
        self.seen.setdefault(after, _how(f"after {step.path_str}", via))
        self.leave(step, "succeeded", after, f"after {step.path_str}", cause=step, via=via)
        for outcome in ("failed", "timeout", "aborted"):
            for s in (state, after):
                self.leave(step, outcome, s, f"after {step.path_str} {_VERB[outcome]}", cause=step, via=via)
        # any sequence around the step with a timeout can cut it here, done or not
        for seq in self.compiled.chains[step.path_str][:-1]:
            if seq.timeout is not None:
                for s in (state, after):
                    self.leave(seq, "timeout", s, f"after {seq.path_str} timed out during {step.path_str}",
                               cause=seq, via=via)

    def leave(self, step: Step, outcome: str, state: State, how: str, *, cause: Step, via: str = "") -> None:
        """``step`` ended with ``outcome``: take its retry (if any) and its route."""
        table = self.compiled.table
        if outcome in ("failed", "timeout") and table.route(step.path_str, RETRY) is not None:
            again = f"on the retry of '{step.name}' after '{cause.name}' {_VERB[outcome]}"
            self.enter(step.path_str, state, again, via=again)
        route = table.route(step.path_str, outcome)
        if route is None:
            return
        if route.dest == FALLBACK:
            return  # the fallback is followed from every state the mission can be in (check_flow)
        if route.target not in ("", "next", "fail"):  # an on: jump: say so on the way on
            via = f"on {outcome}: {route.target}"
        self.enter(route.dest, state, how, cause, via)


def _how(how: str, via: str) -> str:
    """``after fly_0, on the retry of 'attach' after 'place_on_wall' failed``."""
    return f"{how}, {via}" if via and via != how else how


def check_flow(mission: Mission, compiled: CompiledMission | None = None) -> list[MissionError]:
    """Every step whose mode or hands need is not met on some route, at the step's line."""
    compiled = compiled or compile_mission(mission)
    f = _Flow(compiled)
    f.seen[START] = "at the start"
    f.enter(mission.steps[0].path_str, START, "at the start")
    f.run()
    if compiled.fallback is not None:
        # The fallback may start wherever the mission fails or is interrupted.
        for state, how in list(f.seen.items()):
            f.enter(FALLBACK, state, f"if the mission stops {how}")
        f.run()
    for name, inside in list(f.seen_in.items()):  # a step's own fallback: wherever it can stop inside it
        for state, how in inside.items():
            f.enter(name, state, f"if the mission stops {how}")
        f.run()
    return list(f.errors.values())
