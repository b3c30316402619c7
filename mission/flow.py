"""Static check of modes and hands: follow (mode, held object) along every path through the steps.

The robot starts in leg mode with empty hands. A step that succeeds leaves what its behaviour's
``leaves_mode`` / ``leaves_holding`` say; a step that fails, times out or is aborted may have
done its work or not, so both are followed. ``on`` jumps and retries are followed too, so a step
reachable in several states is checked in each of them.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from aerohumanoid.control.types import Mode
from aerohumanoid.mission.errors import MissionError
from aerohumanoid.mission.language import Mission, Step

State = tuple[Mode, "str | None"]
"""(mode, name of the held object or None)."""
START: State = (Mode.LEG, None)
_ENDS = ("succeeded", "failed", "aborted")


@dataclass
class _Flow:
    file: str
    errors: dict[tuple[int, str], MissionError] = field(default_factory=dict)
    seen: dict[State, str] = field(default_factory=dict)
    """Every state the robot can be in anywhere, with how it got there."""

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

    def outcomes(self, step: Step, state: State, how: str) -> dict[str, dict[State, str]]:
        """outcome → {state after it: how it got there}."""
        if step.is_sequence:
            ends = self.run(step.children, {state: how})
            out = {"succeeded": ends["succeeded"], "failed": ends["failed"], "aborted": ends["aborted"]}
            if step.timeout is not None:  # the sequence can be cut anywhere inside
                out["timeout"] = {**ends["failed"], **ends["succeeded"], **ends["inside"]}
            return out
        self.check(step, state, how)
        after = self.leaves(step, state)
        done = {after: f"after {step.path_str}"}
        unsure = {state: f"after {step.path_str} ended early", after: f"after {step.path_str} ended early"}
        return {"succeeded": done, "failed": unsure, "timeout": unsure, "aborted": unsure}

    def run(self, steps: list[Step], entry: dict[State, str]) -> dict[str, dict[State, str]]:
        """Follow ``entry`` states through sibling ``steps``; returns how the list can end."""
        if not steps:  # only in a file with other errors (the language refuses empty lists)
            return {"succeeded": dict(entry), "failed": {}, "aborted": {}, "inside": dict(entry)}
        index = {s.name: i for i, s in enumerate(steps)}
        at: list[dict[State, str]] = [{} for _ in steps]
        ends: dict[str, dict[State, str]] = {k: {} for k in (*_ENDS, "inside")}
        work: deque[tuple[int, State]] = deque()

        def enter(i: int, state: State, how: str) -> None:
            self.seen.setdefault(state, how)
            ends["inside"].setdefault(state, how)
            if state not in at[i]:
                at[i][state] = how
                work.append((i, state))

        for state, how in entry.items():
            enter(0, state, how)
        while work:
            i, state = work.popleft()
            step = steps[i]
            for outcome, afters in self.outcomes(step, state, at[i][state]).items():
                for after, how in afters.items():
                    self.seen.setdefault(after, how)
                    ends["inside"].setdefault(after, how)
                    if step.retry and outcome in ("failed", "timeout"):
                        enter(i, after, f"on a retry of {step.path_str}")
                    target = step.on.get(outcome, "fail")
                    if target in index:
                        enter(index[target], after, how)
                    elif target == "next" and i + 1 < len(steps):
                        enter(i + 1, after, how)
                    elif target in ("next", "succeed"):
                        ends["succeeded"].setdefault(after, how)
                    elif target == "fail":
                        ends["failed"].setdefault(after, how)
                    elif target == "abort":
                        ends["aborted"].setdefault(after, how)
        return ends


def check_flow(mission: Mission) -> list[MissionError]:
    """Every step whose mode or hands need is not met on some path, at the step's line."""
    f = _Flow(mission.file)
    f.seen[START] = "at the start"
    f.run(mission.steps, {START: "at the start"})
    if mission.fallback:
        # The fallback may start wherever the mission fails or is interrupted.
        entry = {s: f"if the mission stops {how}" for s, how in f.seen.items()}
        f.run(mission.fallback, entry)
    return list(f.errors.values())
