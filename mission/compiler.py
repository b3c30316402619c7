"""Checked mission → the dict form ``transitions.extensions.HierarchicalMachine`` takes.

The machine (state names joined by ``/``):

- each step is a state; a ``sequence`` is a nested state whose children are its steps plus final
  states ``succeeded``, ``failed``, ``aborted`` (how the sequence ends); a behaviour with ``phases``
  is a nested state with one child per phase (triggers ``phase_<name>``);
- a step's outcome is the trigger of the same name (``succeeded``, ``failed``, ``timeout``,
  ``aborted``), going where its ``on`` map says: a sibling, or the parent's final state (inside a
  sequence, ``succeed``/``fail``/``abort`` and the last step's ``next`` end the sequence with
  ``succeeded``/``failed``/``aborted``, routed by the sequence's own ``on``); a sequence's own
  outcome fires from its final child (events bubble up to the sequence);
- ``retry`` re-enters a step (a sequence at its first child);
- top level: ``fallback`` (the ``on_failure`` steps, a sequence) and final ``succeeded``,
  ``failed``, ``aborted``; ``fail`` goes to the fallback, which ends with trigger ``failed`` or
  ``aborted`` (why it was entered); ``abort`` (Ctrl-C) leads from any step to the fallback, and
  from the fallback straight to ``aborted``.

Timeouts are not in the machine (transitions' ``Timeout`` uses wall-clock threads): the runner
measures robot time and fires ``timeout``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

from transitions.extensions.nesting import HierarchicalMachine, NestedState

from aerohumanoid.mission.language import Mission, Step

SEPARATOR = "/"
FALLBACK = "fallback"
FINALS = ("succeeded", "failed", "aborted")
_END_OF = {"succeed": "succeeded", "fail": "failed", "abort": "aborted"}


class MissionState(NestedState):
    """Nested state whose path separator is ``/`` (step names may contain ``_``)."""

    separator = SEPARATOR


class MissionMachine(HierarchicalMachine):
    """HierarchicalMachine over :class:`MissionState`."""

    state_cls = MissionState


@dataclass
class CompiledMission:
    """A mission and its machine definition."""

    mission: Mission
    config: dict[str, Any]
    """``{"states": [...], "transitions": [...], "initial": ...}`` for HierarchicalMachine."""
    steps: dict[str, Step] = field(default_factory=dict)
    """state path → step, for every step and the fallback's (``"fallback/safe_stop"``)."""
    fallback: Step | None = None
    """The ``on_failure`` steps as one sequence step named ``fallback`` (None for 'none')."""

    def machine(self, model: Any) -> MissionMachine:
        """A fresh machine for ``model`` (transitions copies the config, which stays untouched)."""
        # transitions warns once per nested level that binds a trigger name already on the model
        # (``succeeded`` in every sequence): expected here, so keep it off the user's terminal.
        log = logging.getLogger("transitions.core")
        level = log.level
        log.setLevel(logging.ERROR)
        try:
            return MissionMachine(model=model, auto_transitions=False, ignore_invalid_triggers=False,
                                  send_event=False, **self.config)
        finally:
            log.setLevel(level)

    def step_tree(self) -> list[dict[str, Any]]:
        """The steps as plain data: name, behaviour, args, timeout, retry, on, line, children."""
        roots = [*self.mission.steps, *([self.fallback] if self.fallback else [])]
        return [_tree(s) for s in roots]


def _tree(s: Step) -> dict[str, Any]:
    return {"name": s.name, "path": s.path_str, "behavior": s.key,
            "class": s.behavior.__name__ if s.behavior else None,
            "args": s.args.model_dump() if s.args is not None else None, "timeout": s.timeout,
            "retry": s.retry, "on": dict(s.on), "line": s.line,
            "phases": list(s.behavior.phases) if s.behavior else [],
            "children": [_tree(c) for c in s.children]}


def _state(step: Step) -> dict[str, Any]:
    if step.is_sequence:
        children = [_state(c) for c in step.children] + [{"name": f, "final": True} for f in FINALS]
        return {"name": step.name, "children": children, "initial": step.children[0].name,
                "transitions": _sibling_transitions(step.children, inside_sequence=True)}
    assert step.behavior is not None
    phases = step.behavior.phases
    if not phases:
        return {"name": step.name}
    return {"name": step.name, "children": [{"name": p} for p in phases], "initial": phases[0],
            "transitions": [{"trigger": f"phase_{p}", "source": [q for q in phases if q != p], "dest": p}
                            for p in phases]}


def _sibling_transitions(steps: list[Step], *, inside_sequence: bool,
                         on_fail: str = "failed", on_abort: str = "aborted") -> list[dict[str, Any]]:
    """Outcome and retry transitions of sibling ``steps`` (names local to their parent)."""
    names = [s.name for s in steps]
    out: list[dict[str, Any]] = []
    for i, s in enumerate(steps):
        for outcome, target in s.on.items():
            if target in names:
                dest = target
            elif target == "next" and i + 1 < len(steps):
                dest = names[i + 1]
            else:
                end = "succeeded" if target == "next" else _END_OF[target]
                if not inside_sequence:
                    end = {"failed": on_fail, "aborted": on_abort}.get(end, end)
                dest = end
            out.append({"trigger": outcome, "source": s.name, "dest": dest})
        if s.retry:
            out.append({"trigger": "retry", "source": s.name, "dest": s.name})
    return out


def compile_mission(mission: Mission) -> CompiledMission:
    """The machine definition of a checked mission (see the module docstring for its shape)."""
    fallback = None
    if mission.fallback:
        fallback = Step(name=FALLBACK, key="sequence", behavior=None, args=None, line=mission.fallback[0].line,
                        col=mission.fallback[0].col, path=(FALLBACK,), children=mission.fallback)
    to_fail = FALLBACK if fallback else "failed"
    to_abort = FALLBACK if fallback else "aborted"
    states = [_state(s) for s in mission.steps]
    transitions = _sibling_transitions(mission.steps, inside_sequence=False, on_fail=to_fail, on_abort=to_abort)
    top = [s.name for s in mission.steps]
    transitions.append({"trigger": "abort", "source": top, "dest": to_abort})
    if fallback:
        states.append(_state(fallback))
        transitions += [{"trigger": "failed", "source": FALLBACK, "dest": "failed"},
                        {"trigger": "aborted", "source": FALLBACK, "dest": "aborted"},
                        {"trigger": "abort", "source": FALLBACK, "dest": "aborted"}]
    states += [{"name": f, "final": True} for f in FINALS]
    config = {"states": states, "transitions": transitions, "initial": mission.steps[0].name}
    steps = {s.path_str: s for root in [*mission.steps, *([fallback] if fallback else [])] for s in root.walk()}
    return CompiledMission(mission=mission, config=config, steps=steps, fallback=fallback)
