"""The mission language (docs/missions.md): a YAML file → a checked :class:`Mission` of :class:`Step` trees.

Every problem is collected as a :class:`MissionError` at its line and column and raised together
as one :class:`MissionInvalid`, so a file's errors are all listed at once.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from aerohumanoid.behaviors.base import Behavior
from aerohumanoid.control.params import RobotParams, load_robot_params
from aerohumanoid.mission.checkutil import (
    deep_merge,
    fields_at,
    flow_errors,
    from_plain,
    hint,
    is_number,
    read_text,
    walk_loc,
)
from aerohumanoid.mission.errors import MissionError, MissionInvalid, shown
from aerohumanoid.mission.steps import (
    FALLBACK,
    KEYWORD_TARGETS,
    OUTCOMES,
    Mission,
    Step,
    default_on,
    step_outcomes,
    subtree_fallback,
)
from aerohumanoid.mission.strict import coercions
from aerohumanoid.mission.yamlnodes import (
    MAX_NODES,
    MAX_SCALAR,
    Node,
    load_nodes_lenient,
    plain,
    scalar,
    value_of,
)

MISSION_NAME = re.compile(r"[a-z][a-z0-9_]*")
MAX_NAME = 64
"""Longest mission name: it names the run's files (``runs/<name>-<time>.csv``) on any filesystem."""
STEP_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
PARAM_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")

COMMON_KEYS = ("name", "timeout", "retry", "on", "on_failure")
MAX_RETRY = 100
"""Most times a step may be entered again: more is a step that never ends, whatever its timeout."""
MAX_STEPS = 1000
"""Most steps in one list (sibling states of one machine level)."""
SEQUENCE = "sequence"
RESERVED_NAMES = frozenset(OUTCOMES) | frozenset(KEYWORD_TARGETS) | {FALLBACK, "retry", SEQUENCE}
"""Step names that would clash with the compiled machine's own states and triggers."""
TOP_KEYS = ("mission", "description", "world", "world_params", "robot", "params", "on_failure", "steps")


_REF = re.compile(r"\$\$|\$\{([^}]*)\}|\$\{")


class _Checker:
    """Walks the located YAML tree, collecting errors."""

    def __init__(self, file: str, behaviors: Mapping[str, type[Behavior]]) -> None:
        self.file = file
        self.behaviors = behaviors
        self.errors: list[MissionError] = []
        self.refused: set[tuple[int, int]] = set()
        self.bad_refs: set[int] = set()
        """ids of nodes whose ``${...}`` failed (reported once, not again by pydantic)."""
        self.from_params: set[int] = set()
        """ids of nodes made by ``${...}`` substitution (names may not come from parameters)."""
        self.expanded = 0
        """Values inserted by substitution so far (bounded like the file's own)."""
        self.param_pos: dict[str, tuple[int, int]] = {}
        self.set_by: dict[int, str] = {}
        """id of a node made by ``${name}`` alone → name, when ``--set`` gave it (its errors say so)."""
        self.overridden: set[str] = set()
        """The parameters ``--set`` gave."""
        self.refused_params: set[str] = set()
        """Parameters with a value the loader refused (``.nan``): a use of one is not reported again."""

    def err(self, where: Node | tuple[int, int] | None, message: str) -> None:
        if where is None:
            line, col = 1, 1
        elif isinstance(where, Node):
            line, col = where.line, where.col
        else:
            line, col = where
        if (line, col) in self.refused:
            return  # a node the loader refused (e.g. a Python tag) is reported once, by the loader
        if isinstance(where, Node) and self.set_by and (names := self._set_in(where)):
            message += f" (the value of --set {', '.join(names)})"
        self.errors.append(MissionError(message, self.file, line, col))

    def _set_in(self, node: Node) -> list[str]:
        """The ``--set`` parameters that gave ``node``, or a number of the list it is (``to: [0, 0, ${h}]``,
        whose checks judge its numbers together); not one deeper (a step list's length is not a value's)."""
        if (name := self.set_by.get(id(node))) is not None:
            return [name]
        items = node.value if node.kind == "seq" else ()
        return sorted({n for c in items if c.kind not in ("map", "seq") and (n := self.set_by.get(id(c)))})

    # ---- parameters -----------------------------------------------------------------------

    def substitute(self, node: Node, params: dict[str, Any]) -> Node:
        """A copy of ``node`` with every ``${name}`` replaced (``$$`` is a literal ``$``)."""
        if node.kind == "map":
            out = Node("map", {}, node.line, node.col, dict(node.keys))
            out.value = {k: self.substitute(v, params) for k, v in node.value.items()}
            return out
        if node.kind == "seq":
            return Node("seq", [self.substitute(v, params) for v in node.value], node.line, node.col)
        if not isinstance(node.value, str) or "$" not in node.value:
            return node
        text = node.value
        whole = re.fullmatch(r"\$\{([^}]*)\}", text)
        if whole:
            name = whole.group(1).strip()
            if self._check_ref(node, name, params):
                value = params[name]
                self.expanded += len(value) + 1 if isinstance(value, list) else 1
                if self.expanded > MAX_NODES:
                    self.err(node, f"parameters expand to more than {MAX_NODES} values: not a mission")
                    params.clear()
                else:
                    out = from_plain(value, node.line, node.col)
                    self.from_params.add(id(out))
                    if name in self.overridden:
                        self.set_by[id(out)] = name
                    return out
            self.bad_refs.add(id(node))
            return node
        parts: list[str] = []
        pos = 0
        for m in _REF.finditer(text):
            parts.append(text[pos:m.start()])
            pos = m.end()
            if m.group(0) == "$$":
                parts.append("$")
            elif m.group(1) is None:
                self.err(node, f"unclosed parameter reference in '{text}' (write '${{name}}', or '$$' for '$')")
                self.bad_refs.add(id(node))
                return node
            else:
                name = m.group(1).strip()
                if not self._check_ref(node, name, params):
                    self.bad_refs.add(id(node))
                    return node
                parts.append(str(params[name]))
                if sum(map(len, parts)) > MAX_SCALAR:
                    self.err(node, f"'{shown(text, 40)}' expands to more than {MAX_SCALAR // 1024} Ki characters")
                    self.bad_refs.add(id(node))
                    return node
        parts.append(text[pos:])
        out = scalar("".join(parts), node.line, node.col)
        self.from_params.add(id(out))
        return out

    def _check_ref(self, node: Node, name: str, params: dict[str, Any]) -> bool:
        if not PARAM_NAME.fullmatch(name):
            self.err(node, f"bad parameter reference '${{{name}}}' (a name is letters, digits and '_')")
            return False
        if name not in params:
            known = ", ".join(sorted(params)) or "none"
            self.err(node, f"undefined parameter '{name}'{hint(name, params)} (params: {known})")
            return False
        if name in self.refused_params:
            self.refused.add((node.line, node.col))
        return True

    def read_params(self, node: Node | None, overrides: Mapping[str, str]) -> dict[str, Any]:
        params: dict[str, Any] = {}
        if node is not None:
            if node.kind != "map":
                self.err(node, "'params' must be a mapping of name: value")
            else:
                for k, v in node.value.items():
                    if not PARAM_NAME.fullmatch(k):
                        self.err(node.key_pos(k), f"bad parameter name '{k}' (letters, digits and '_')")
                    elif v.kind == "map" or (v.kind == "seq" and v.height > 1):
                        self.err(v, f"parameter '{k}' must be a scalar or a list of scalars")
                    else:
                        params[k] = plain(v)
                        self.param_pos[k] = node.key_pos(k)
                        if any((n.line, n.col) in self.refused for n in (v, *(v.value if v.kind == "seq" else ()))):
                            self.refused_params.add(k)
        where = (node.line, node.col) if node is not None else None
        for key, raw in overrides.items():
            if key not in params:
                known = ", ".join(sorted(params)) or "none"
                self.err(where, f"--set {key}: the mission has no parameter '{key}'{hint(key, params)} "
                                f"(params: {known})")
                continue
            value, problem = value_of(raw, f"--set {key}", 1, 1)
            if problem is None and isinstance(value, list) and any(isinstance(v, (list, dict)) for v in value):
                problem = "give a scalar or a list of scalars"
            if problem is not None:
                self.err(self.param_pos[key], f"--set {key}={shown(raw, 40)[1:-1]}: {problem}")
                continue
            params[key] = value
            self.overridden.add(key)
        return params

    # ---- pydantic errors back to positions -------------------------------------------------

    def validation_errors(self, err: ValidationError, node: Node, prefix: str,
                          model: type[BaseModel] | None = None, noun: str = "key",
                          skip: set[tuple[Any, ...]] | frozenset[tuple[Any, ...]] = frozenset()) -> None:
        for e in err.errors():
            loc = tuple(e["loc"])
            if any(loc[:len(s)] == s for s in skip):
                continue
            said = str(e["msg"]).removeprefix("Value error, ")
            if not loc and any(s and said.startswith(f"'{s[0]}': ") for s in skip):
                continue  # the model's own check of a field the strict check has refused already
            etype = e["type"]
            extra = etype == "extra_forbidden" and bool(loc)
            target, walked, rest = walk_loc(node, loc[:-1] if extra else loc)
            if id(target) in self.bad_refs:
                continue
            path = ".".join(walked)
            if extra and not rest:
                key = str(loc[-1])
                pos = target.key_pos(key) if target.kind == "map" else (target.line, target.col)
                fields = fields_at(model, loc[:-1]) if model else []
                self.err(pos, f"{prefix}unknown {noun} '{key}'{hint(key, fields)}"
                              + (f" (known: {', '.join(fields)})" if fields and not hint(key, fields) else ""))
            elif etype == "missing":
                self.err(target, f"{prefix}missing {noun} '{'.'.join(str(p) for p in loc)}'")
            else:
                msg = e["msg"].removeprefix("Value error, ")
                field = re.match(r"'(\w+)': ", msg) if not loc and target.kind == "map" else None
                if field and field.group(1) in target.value:  # the model's check of one field: at its value
                    target = target.value[field.group(1)]
                where = f"'{path}': " if path else ""
                got = "" if etype.startswith("value_error") or not walked else f" (got {shown(e['input'])})"
                self.err(target, f"{prefix}{where}{msg}{got}")

    # ---- steps -------------------------------------------------------------------------------

    def steps(self, node: Node | None, parent: tuple[str, ...], where: str) -> list[Step]:
        if node is None:
            return []
        if node.kind != "seq":
            self.err(node, f"{where} must be a list of steps")
            return []
        if not node.value:
            self.err(node, f"{where}: the list is empty; give at least one step")
            return []
        if len(node.value) > MAX_STEPS:
            self.err(node, f"{where}: more than {MAX_STEPS} steps in one list; nest them in sequences")
            return []
        pairs: list[tuple[Step, Node]] = []
        names: dict[str, Step] = {}
        for index, item in enumerate(node.value):
            step = self.step(item, index, parent)
            if step is None:
                continue
            if step.name in names:
                seq_body = item.get(SEQUENCE)
                pos = item.get("name") or (seq_body.get("name") if seq_body else None) or item
                self.err(pos, f"duplicate step name '{step.name}' (first at line {names[step.name].line})")
                continue
            names[step.name] = step
            pairs.append((step, item))
        # 'on' targets can only be checked once the sibling names are known.
        for _step, item in pairs:
            on = item.get("on")
            if on is None or on.kind != "map":
                continue
            for outcome, tnode in on.value.items():
                target = tnode.value
                if outcome not in OUTCOMES or not isinstance(target, str) or id(tnode) in self.bad_refs:
                    continue
                if id(tnode) in self.from_params:
                    self.err(tnode, f"the target of '{outcome}' cannot come from a parameter (names are literal)")
                    continue
                if target not in names and target not in KEYWORD_TARGETS:
                    choices = [*names, *KEYWORD_TARGETS]
                    self.err(tnode, f"unknown target '{target}' for '{outcome}'{hint(target, choices)} "
                                    f"(a sibling step's name, or one of {', '.join(KEYWORD_TARGETS)})")
        out = [s for s, _ in pairs]
        return out

    def step(self, item: Node, index: int, parent: tuple[str, ...]) -> Step | None:
        if item.kind != "map":
            self.err(item, "a step is a mapping with one behaviour key, e.g. '- wait: {seconds: 1}'")
            return None
        known = [*self.behaviors, SEQUENCE]
        behaviour_keys = [k for k in item.value if k not in COMMON_KEYS]
        found = [k for k in behaviour_keys if k in known]
        ok = True
        for k in behaviour_keys:
            if k in found:
                continue
            ok = False
            common = hint(k, COMMON_KEYS)
            if common and (found or not hint(k, known)):
                self.err(item.key_pos(k), f"unknown step key '{k}'{common}")
            else:
                h = hint(k, known)
                self.err(item.key_pos(k), f"unknown behaviour '{k}'{h}"
                                          + ("" if h else f" (behaviours: {', '.join(known)})"))
        if len(found) > 1:
            self.err(item.key_pos(found[1]),
                     f"a step has exactly one behaviour; this one has {' and '.join(repr(f) for f in found)}")
            return None
        if not found:
            if ok:
                self.err(item, f"a step needs a behaviour key (one of: {', '.join(known)})")
            return None
        key = found[0]
        body = item.value[key]
        name = f"{key}_{index}"
        name_node = item.get("name")
        if key == SEQUENCE and body.kind == "map" and "name" in body.value:
            if name_node is not None:
                self.err(name_node, "the sequence is named twice: give 'name' in the step or in 'sequence'")
            name_node = body.value["name"]
        if name_node is not None and id(name_node) in self.bad_refs:
            pass  # the reference was reported
        elif name_node is not None and id(name_node) in self.from_params:
            self.err(name_node, "a step name cannot come from a parameter (names are literal)")
        elif name_node is not None:
            if not isinstance(name_node.value, str) or not STEP_NAME.fullmatch(name_node.value):
                self.err(name_node, f"bad step name {name_node.value!r} (letters, digits and '_', "
                                    "not starting with a digit)")
            elif name_node.value in RESERVED_NAMES or name_node.value.startswith(FALLBACK + "__"):
                self.err(name_node, f"'{name_node.value}' is reserved; choose another step name")
            else:
                name = name_node.value
        path = (*parent, name)
        step = Step(name=name, key=key, behavior=None, args=None, line=item.line, col=item.col, path=path)
        self.common(item, step)
        if "on_failure" in item.value:
            self.step_fallback(item, step)
        if key == SEQUENCE:
            self.sequence(body, step)
        else:
            self.behaviour_args(body, step)
        return step

    def common(self, item: Node, step: Step) -> None:
        t, r, on = (n if n is None or id(n) not in self.bad_refs else None
                    for n in (item.get("timeout"), item.get("retry"), item.get("on")))
        if t is not None:
            if not is_number(t.value) or not t.value > 0 or not math.isfinite(t.value):
                self.err(t, f"'timeout' must be a positive, finite number of seconds (got {shown(t.value)})")
            else:
                step.timeout = float(t.value)
        if r is not None:
            if not is_number(r.value) or not float(r.value).is_integer() or not 0 <= r.value <= MAX_RETRY:
                self.err(r, f"'retry' must be a whole number from 0 to {MAX_RETRY} (got {shown(r.value)})")
            else:
                step.retry = int(r.value)
        if on is not None:
            if on.kind != "map":
                self.err(on, f"'on' must be a mapping of outcome: target (outcomes: {', '.join(OUTCOMES)})")
                return
            possible = step_outcomes(self.behaviors.get(step.key))
            for outcome, tnode in on.value.items():
                if outcome not in OUTCOMES:
                    h = hint(outcome, OUTCOMES)
                    self.err(on.key_pos(outcome), f"unknown outcome '{outcome}'{h}"
                                                  + ("" if h else f" (outcomes: {', '.join(OUTCOMES)})"))
                elif outcome not in possible:
                    self.err(on.key_pos(outcome), f"'{step.key}' never ends '{outcome}' (it declares: "
                                                  f"{', '.join(o for o in OUTCOMES if o in possible)})")
                elif not isinstance(tnode.value, str):
                    self.err(tnode, f"the target of '{outcome}' must be a step name or one of "
                                    f"{', '.join(KEYWORD_TARGETS)} (got {tnode.value!r})")
                else:
                    step.on[outcome] = tnode.value

    def step_fallback(self, item: Node, step: Step) -> None:
        """A step's own ``on_failure``: the fallback when the mission fails or is stopped inside it."""
        node = item.value["on_failure"]
        if step.path and (step.path[0] == FALLBACK or step.path[0].startswith(FALLBACK + "__")):
            self.err(node, "'on_failure' cannot be given inside fallback steps")
            return
        kind, steps = fallback_steps(self, node, (subtree_fallback(step.path_str),))
        step.on_failure = kind
        step.fallback = steps

    def sequence(self, body: Node, step: Step) -> None:
        if body.kind != "map":
            self.err(body, "'sequence' takes a mapping: {name: ..., steps: [...]}")
            return
        for k in body.value:
            if k not in ("name", "steps"):
                self.err(body.key_pos(k), f"unknown key '{k}' in 'sequence'{hint(k, ('name', 'steps'))} "
                                          "(a sequence has 'name' and 'steps')")
        if "steps" not in body.value:
            self.err(body, "'sequence' needs 'steps'")
            return
        step.children = self.steps(body.value["steps"], step.path, f"the steps of sequence '{step.name}'")

    def behaviour_args(self, body: Node, step: Step) -> None:
        cls = self.behaviors[step.key]
        step.behavior = cls
        if body.kind == "scalar" and body.value is None:
            body = Node("map", {}, body.line, body.col)
        if body.kind != "map":
            self.err(body, f"the arguments of '{step.key}' must be a mapping, e.g. '{step.key}: {{...}}'")
            return
        step.args = self.validate(cls.Args, body, f"{step.key}: ", "argument")

    def validate(self, model: type[BaseModel], node: Node, prefix: str, noun: str,
                 data: Any = None) -> Any:
        """``model`` validated from ``node`` (or ``data``, located by ``node``); None after reporting
        its errors. A value pydantic would convert (text for a number, ...) is an error first."""
        data = plain(node) if data is None else data
        bad = list(coercions(model, plain(node)))
        for loc, message in bad:
            target, walked, _ = walk_loc(node, loc)
            if id(target) not in self.bad_refs:
                self.err(target, f"{prefix}'{'.'.join(walked)}': {message}")
        try:
            value = model.model_validate(data)
        except ValidationError as e:
            self.validation_errors(e, node, prefix, model, noun, skip={loc for loc, _ in bad})
            return None
        return None if bad else value


def load_mission(path: str | Path, overrides: Mapping[str, str] | None = None, *,
                 text: str | None = None,
                 behaviors: Mapping[str, type[Behavior]] | None = None) -> Mission:
    """Read and check a mission file; raises :class:`MissionInvalid` listing every problem.

    ``overrides`` are ``--set KEY=VALUE`` pairs (VALUE is YAML). ``text`` replaces reading ``path``
    (which then only names the file in errors). ``behaviors`` replaces the registry (tests).
    """
    from aerohumanoid.behaviors.registry import BEHAVIORS
    from aerohumanoid.mission.compiler import compile_mission
    from aerohumanoid.mission.flow import check_flow

    file = str(path)
    if text is None:
        text = read_text(path)
    root, load_errors = load_nodes_lenient(text, file)
    c = _Checker(file, behaviors if behaviors is not None else BEHAVIORS)
    c.errors.extend(load_errors)
    c.refused = {(e.line, e.col) for e in load_errors}
    if root.kind != "map":
        c.err(root, "a mission file is a mapping with at least 'mission' and 'steps'")
        raise MissionInvalid(c.errors)
    for k in root.value:
        if k not in TOP_KEYS:
            c.err(root.key_pos(k), f"unknown top-level key '{k}'{hint(k, TOP_KEYS)}"
                                   + ("" if hint(k, TOP_KEYS) else f" (keys: {', '.join(TOP_KEYS)})"))
    params = c.read_params(root.get("params"), overrides or {})
    doc = {k: (v if k == "params" else c.substitute(v, params)) for k, v in root.value.items()}

    m = Mission(name="", steps=[], file=file, params=params)
    name = doc.get("mission")
    if name is None:
        c.err((1, 1), "missing 'mission: <name>' (the mission's name, [a-z][a-z0-9_]*)")
    elif id(name) in c.from_params:
        c.err(name, "the mission's name cannot come from a parameter (names are literal)")
    elif not isinstance(name.value, str) or not MISSION_NAME.fullmatch(name.value) or len(name.value) > MAX_NAME:
        c.err(name, f"bad mission name {shown(name.value)}: use [a-z][a-z0-9_]* (lower case, digits, '_'), "
                    f"at most {MAX_NAME} characters")
    else:
        m.name = name.value
    desc = doc.get("description")
    if desc is not None:
        if not isinstance(desc.value, str):
            c.err(desc, "'description' must be text")
        else:
            m.description = desc.value

    before = len(c.errors)
    _check_world(c, m, doc.get("world"), doc.get("world_params"))
    _strict_world_params(c, m, doc.get("world_params"), before)
    _check_robot(c, m, doc.get("robot"))

    steps = doc.get("steps")
    if steps is None:
        c.err((1, 1), "missing 'steps: [...]' (the mission's steps)")
    m.steps = c.steps(steps, (), "'steps'")
    _check_on_failure(c, m, doc.get("on_failure"))
    if m.steps:
        compiled = compile_mission(m)  # once: flow_errors may check the flow nine times (checkutil.py)
        c.errors.extend(flow_errors(m, lambda mission: check_flow(mission, compiled)))
    if c.errors:
        raise MissionInvalid(c.errors)
    return m


def _check_world(c: _Checker, m: Mission, world: Node | None, wparams: Node | None) -> None:
    """``world`` names an entry of the world registry; ``world_params`` are checked by its model."""
    from aerohumanoid.worlds.registry import WORLDS, check_world  # no pybullet: builders load it

    if world is not None:
        if not isinstance(world.value, str):
            c.err(world, f"'world' must be a world's name (worlds: {', '.join(WORLDS)})")
            return
        m.world = world.value
    if wparams is not None and wparams.kind != "map":
        c.err(wparams, "'world_params' must be a mapping")
        return
    m.world_params = plain(wparams) or {}
    try:
        check_world(m.world, m.world_params)
    except KeyError:
        h = hint(m.world, WORLDS)
        c.err(world or (1, 1), f"unknown world '{m.world}'{h} (worlds: {', '.join(WORLDS)})")
    except ValidationError as e:
        c.validation_errors(e, wparams or world or Node("map", {}, 1, 1), "world_params: ",
                            WORLDS[m.world].params)


def _strict_world_params(c: _Checker, m: Mission, wparams: Node | None, before: int) -> None:
    """Text is never a number in ``world_params`` either (docs/missions.md, "Numbers and text"): a
    value the world's model would convert is an error, in place of the world's own message there."""
    from aerohumanoid.worlds.registry import WORLD_PARAMS

    model = WORLD_PARAMS.get(m.world)
    if model is None or wparams is None or wparams.kind != "map":
        return
    found = [(*walk_loc(wparams, loc)[:2], msg) for loc, msg in coercions(model, plain(wparams))]
    found = [f for f in found if id(f[0]) not in c.bad_refs]  # an unresolved ${...} was reported
    places = {(n.line, n.col) for n, _, _ in found}
    c.errors[before:] = [e for e in c.errors[before:] if (e.line, e.col) not in places]
    for node, walked, msg in found:  # named as the model's own errors are ('plate.size[1]')
        c.err(node, f"world_params: '{'.'.join(walked)}': {msg}")


@functools.lru_cache(maxsize=1)
def _default_robot() -> RobotParams:
    """control/robot.yaml, read once per process (RobotParams is frozen)."""
    return load_robot_params()


def load_robot_param_file(path: str | Path) -> RobotParams:
    """A robot parameter file (``mission design``/``urdf --robot``): keys of control/robot.yaml, each
    given replacing its value (the rest keep the packaged file's), checked as a mission's ``robot:``
    overrides are. Raises :class:`MissionInvalid` with every problem at its line."""
    file = str(path)
    root, errors = load_nodes_lenient(read_text(path, "a robot parameter file is a YAML text file"), file)
    if errors:
        raise MissionInvalid(errors)
    if root.kind != "map":
        raise MissionInvalid([MissionError("a robot parameter file is a mapping of control/robot.yaml's keys",
                                           file, root.line, root.col)])
    c = _Checker(file, {})
    params = c.validate(RobotParams, root, "", "parameter", data=deep_merge(_default_robot().model_dump(),
                                                                              plain(root)))
    if c.errors or params is None:
        raise MissionInvalid(c.errors)
    return params


def _check_robot(c: _Checker, m: Mission, robot: Node | None) -> None:
    base = _default_robot()
    m.robot = base
    if robot is None:
        return
    if robot.kind != "map":
        c.err(robot, "'robot' must be a mapping of parameter overrides, e.g. {payload_mass: 0.1}")
        return
    m.robot_overrides = plain(robot)
    m.robot_at = (robot.line, robot.col)
    merged = deep_merge(base.model_dump(), m.robot_overrides)
    m.robot = c.validate(RobotParams, robot, "robot: ", "parameter", data=merged) or base


def _check_on_failure(c: _Checker, m: Mission, node: Node | None) -> None:
    m.on_failure, m.fallback = fallback_steps(c, node, (FALLBACK,), (m.line, m.col))


def fallback_steps(c: _Checker, node: Node | None, path: tuple[str, ...],
                   where: tuple[int, int] = (1, 1)) -> tuple[str, list[Step]]:
    """An ``on_failure`` value → ('safe' | 'none' | 'steps', its steps) under state ``path``."""
    from aerohumanoid.behaviors.safe import SafeStop

    if node is None or node.value == "safe":
        line, col = (node.line, node.col) if node else where
        return "safe", [Step(name="safe_stop", key=SafeStop.name, behavior=SafeStop, args=SafeStop.Args(),
                             line=line, col=col, path=(*path, "safe_stop"), on=default_on())]
    if node.value == "none":
        return "none", []
    if node.kind == "seq":
        return "steps", c.steps(node, path, "'on_failure'")
    c.err(node, f"'on_failure' must be 'safe', 'none' or a list of steps (got {node.value!r})")
    return "safe", []
