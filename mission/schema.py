"""JSON Schema of the mission language (for editors), built from the behaviours', worlds' and robot's
pydantic models (docs/missions.md, "Editors").

It accepts every file ``mission validate`` accepts, and refuses what ``validate`` refuses wherever a
JSON Schema can say it (tests/test_schema_agreement.py checks both on every shipped mission and a
generated corpus). What it cannot say: duplicate step names, ``on`` targets that are not siblings,
the mode and hands check, a behaviour's own cross-field rules (``fly`` below the floor, ``drive``
with both ``distance`` and ``to``) and the type of a ``${param}``'s value.

A step is discriminated by its keys: ``propertyNames`` names every key a step may have, so an editor's
first message on a mistyped behaviour is that the key is unknown and which there are, and each
behaviour's arguments apply through ``if``/``then`` on its key.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

from aerohumanoid.behaviors.base import Behavior
from aerohumanoid.mission.language import (
    COMMON_KEYS,
    MAX_NAME,
    MAX_RETRY,
    MAX_STEPS,
    MISSION_NAME,
    PARAM_NAME,
    RESERVED_NAMES,
    SEQUENCE,
    STEP_NAME,
    TOP_KEYS,
)
from aerohumanoid.mission.steps import KEYWORD_TARGETS, OUTCOMES
from aerohumanoid.mission.yamlnodes import LIMIT

PARAM_REF = {"type": "string", "pattern": rf"^\$\{{\s*{PARAM_NAME.pattern}\s*\}}$",
             "description": "a parameter reference, replaced by the parameter's value"}
_REF = {"$ref": "#/$defs/param_ref"}
_SCALAR = {"anyOf": [{"type": ["string", "boolean", "null"]},
                     {"type": "number", "exclusiveMaximum": LIMIT, "exclusiveMinimum": -LIMIT}]}


def _bounded(s: dict[str, Any]) -> None:
    """Finite numbers: bound a number or integer schema that has no bound on a side."""
    if s.get("type") in ("number", "integer"):
        if "maximum" not in s and "exclusiveMaximum" not in s:
            s["exclusiveMaximum"] = LIMIT
        if "minimum" not in s and "exclusiveMinimum" not in s:
            s["exclusiveMinimum"] = -LIMIT


def _is_model(s: dict[str, Any], defs: Mapping[str, Any]) -> bool:
    if "$ref" in s:
        return _is_model(defs.get(s["$ref"].rsplit("/", 1)[-1], {}), defs)
    return s.get("type") == "object" or "properties" in s


def _values(s: dict[str, Any], defs: Mapping[str, Any], *, partial: bool = False) -> dict[str, Any]:
    """``s`` with every value below it also allowed to be a ``${param}`` reference (substitution happens
    everywhere but in names), numbers bounded; ``partial`` drops ``required`` (overrides)."""
    s = dict(s)
    _bounded(s)
    if partial:
        s.pop("required", None)
    for key in ("anyOf", "oneOf", "allOf"):
        if key in s:
            s[key] = [_values(a, defs, partial=partial) for a in s[key]]
    if "properties" in s:
        s["properties"] = {k: _value(v, defs, partial) for k, v in s["properties"].items()}
    if "prefixItems" in s:
        s["prefixItems"] = [_value(i, defs, partial) for i in s["prefixItems"]]
    if isinstance(s.get("items"), dict):
        s["items"] = _value(s["items"], defs, partial)
    return s


def _value(s: dict[str, Any], defs: Mapping[str, Any], partial: bool) -> dict[str, Any]:
    """One value's schema: a model stays an object (params are never mappings); anything else may
    also be a ``${param}``."""
    inner = _values(s, defs, partial=partial)
    if _is_model(s, defs):
        return inner
    keep = {k: inner.pop(k) for k in ("description", "default", "title", "unit") if k in inner}
    return {"anyOf": [inner, _REF], **keep}


def _model(model: Any, defs: dict[str, Any], *, partial: bool = False) -> dict[str, Any]:
    """The schema of a pydantic model, its sub-models added to ``defs`` (prefixed, transformed)."""
    raw = copy.deepcopy(model.model_json_schema(ref_template="#/$defs/" + ("partial_" if partial else "") + "{model}"))
    sub = raw.pop("$defs", {})
    for name, d in sub.items():
        defs[("partial_" if partial else "") + name] = _values(d, {**sub, **defs}, partial=partial)
    return _values(raw, {**sub, **defs}, partial=partial)


def _name(what: str) -> dict[str, Any]:
    return {"type": "string", "pattern": f"^{STEP_NAME.pattern}$", "not": {"enum": sorted(RESERVED_NAMES)},
            "description": f"{what} (letters, digits and '_'; literal, not a parameter)"}


def _common() -> dict[str, Any]:
    number = {"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": LIMIT}
    target = {"type": "string", "pattern": f"^{STEP_NAME.pattern}$",
              "description": "a sibling step's name or one of " + ", ".join(KEYWORD_TARGETS)}
    return {
        "name": _name("state name, unique among siblings"),
        "timeout": {"anyOf": [number, _REF], "description": "s of robot time; past it the step ends with 'timeout'"},
        "retry": {"anyOf": [{"type": "integer", "minimum": 0, "maximum": MAX_RETRY}, _REF],
                  "description": "re-entries after 'failed' or 'timeout'"},
        "on": {"type": "object", "additionalProperties": False, "propertyNames": {"enum": list(OUTCOMES)},
               "properties": {o: target for o in OUTCOMES}, "description": "outcome: target"},
    }


def _step(behaviors: Mapping[str, type[Behavior]], defs: dict[str, Any]) -> dict[str, Any]:
    keys = [*behaviors, SEQUENCE]
    common = _common()
    branches: list[dict[str, Any]] = []
    for key, cls in behaviors.items():
        args = _model(cls.Args, defs)
        args["description"] = cls.summary + ("" if cls.implemented else " (not implemented yet)")
        defs[f"args_{key}"] = args
        body: dict[str, Any] = {"$ref": f"#/$defs/args_{key}"}
        if not cls.Args.model_json_schema().get("required"):
            body = {"anyOf": [body, {"type": "null"}]}  # '- wait:' with no arguments
        branches.append({"if": {"required": [key]},
                         "then": {"properties": {key: body}, "additionalProperties": False,
                                  "patternProperties": {f"^({'|'.join(COMMON_KEYS)})$": True}}})
    seq_body = {"type": "object", "additionalProperties": False, "required": ["steps"],
                "properties": {"name": _name("the sequence's state name"), "steps": {"$ref": "#/$defs/steps"}}}
    branches.append({"if": {"required": [SEQUENCE]},
                     "then": {"properties": {SEQUENCE: seq_body}, "additionalProperties": False,
                              "patternProperties": {f"^({'|'.join(COMMON_KEYS)})$": True}}})
    branches.append({"if": {"required": [SEQUENCE, "name"]},  # named once: in the step or in the sequence
                     "then": {"properties": {SEQUENCE: {"not": {"required": ["name"]}}}}})
    # Editors cannot put the key itself in a message; the message stands on the unknown key.
    message = (f"unknown behaviour or step key: the behaviours are {', '.join(keys)}; a step may also have "
               f"{', '.join(COMMON_KEYS)}")
    branches.append({"if": {"propertyNames": {"enum": list(COMMON_KEYS)}},  # no behaviour key at all
                     "then": {"required": [keys[0]],
                              "errorMessage": f"a step needs a behaviour key (one of: {', '.join(keys)})"}})
    return {
        "type": "object",
        "description": "a behaviour with its arguments, or a sequence of steps; and name, timeout, retry, on",
        "propertyNames": {"enum": [*keys, *COMMON_KEYS], "errorMessage": message},
        "properties": common,
        "allOf": branches,
    }


def _worlds(defs: dict[str, Any]) -> tuple[list[str], list[dict[str, Any]]]:
    from aerohumanoid.mission.steps import DEFAULT_WORLD
    from aerohumanoid.worlds.registry import WORLD_PARAMS

    rules: list[dict[str, Any]] = []
    for world, model in WORLD_PARAMS.items():
        defs[f"world_params_{world}"] = _model(model, defs)
        then = {"properties": {"world_params": {"$ref": f"#/$defs/world_params_{world}"}}}
        rules.append({"if": {"required": ["world"], "properties": {"world": {"const": world}}}, "then": then})
        if world == DEFAULT_WORLD:
            rules.append({"if": {"not": {"required": ["world"]}}, "then": then})
    return list(WORLD_PARAMS), rules


def mission_schema(behaviors: Mapping[str, type[Behavior]] | None = None) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a mission file."""
    from aerohumanoid.behaviors.registry import BEHAVIORS
    from aerohumanoid.control.params import RobotParams
    from aerohumanoid.worlds.registry import WORLDS

    behaviors = BEHAVIORS if behaviors is None else behaviors
    defs: dict[str, Any] = {"param_ref": PARAM_REF}
    defs["step"] = _step(behaviors, defs)
    defs["steps"] = {"type": "array", "minItems": 1, "maxItems": MAX_STEPS, "items": {"$ref": "#/$defs/step"}}
    worlds, world_rules = _worlds(defs)
    robot = _model(RobotParams, defs, partial=True)
    robot["description"] = "overrides of the robot parameters (control/robot.yaml, same keys)"
    props: dict[str, Any] = {
        "mission": {"type": "string", "pattern": f"^{MISSION_NAME.pattern}$", "maxLength": MAX_NAME,
                    "description": "the mission's name (names the run's files)"},
        "description": {"anyOf": [{"type": "string"}, _REF]},
        "world": {"anyOf": [{"enum": worlds}, _REF], "default": "flat",
                  "description": "the PyBullet world; " + "; ".join(f"{w.name}: {w.summary}" for w in WORLDS.values())},
        "world_params": {"type": "object", "description": "world-specific parameters"},
        "robot": robot,
        "params": {"type": "object", "description": "values referenced as ${name}",
                   "propertyNames": {"pattern": f"^{PARAM_NAME.pattern}$"},
                   "additionalProperties": {"anyOf": [_SCALAR, {"type": "array", "items": _SCALAR}]}},
        "on_failure": {"anyOf": [{"enum": ["safe", "none"]}, {"$ref": "#/$defs/steps"}], "default": "safe"},
        "steps": {"$ref": "#/$defs/steps"},
    }
    assert set(props) == set(TOP_KEYS)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "$id": "https://aerohumanoid.example/mission.schema.json",
            "title": "aerohumanoid mission (v1)", "type": "object", "required": ["mission", "steps"],
            "additionalProperties": False, "properties": props, "allOf": world_rules, "$defs": defs}
