"""Strings are never numbers (docs/missions.md, "Numbers and text").

pydantic's lax mode turns ``"5"`` into 5, ``"true"`` into True and ``1`` into True; a mission file
means what YAML says it is, so before a model validates its data, :func:`coercions` finds every
value pydantic would convert and says where. A whole number may be written ``2`` or ``2.0`` (as in
JSON Schema); anything else of the wrong type is left for pydantic to report.
"""

from __future__ import annotations

import enum
import re
import types
import typing
from collections.abc import Iterator
from typing import Any

from pydantic import BaseModel

from aerohumanoid.mission.errors import shown
from aerohumanoid.mission.yamlnodes import looks_like_yaml11_number

Loc = tuple[str | int, ...]
_FLOAT_TEXT = re.compile(r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?")


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _problem(ann: Any, v: Any) -> str | None:
    """Why ``v`` would only pass as ``ann`` by conversion, or None (fits, or pydantic refuses it)."""
    if ann is float or ann is int:
        if isinstance(v, bool):
            return f"expected a number, got a boolean ({str(v).lower()})"  # as YAML spells it
        if isinstance(v, str):
            why = ""
            if looks_like_yaml11_number(v):
                why = " (numbers are written in decimal, e.g. 90 or 1.5e3; YAML 1.1 forms are text)"
            elif _FLOAT_TEXT.fullmatch(v.strip()):
                why = " (quoted, so it is text: write the number without quotes)"
            return f"expected a number, got text {shown(v)}{why}"
        if ann is int and isinstance(v, float) and v.is_integer():
            return None
        return None
    if ann is bool:
        if isinstance(v, str) or _is_number(v):
            return f"expected true or false, got {shown(v)}"
        return None
    if ann is str:
        if _is_number(v) or isinstance(v, bool):
            return f"expected text, got {shown(v)}"
        return None
    if isinstance(ann, type) and issubclass(ann, enum.Enum):
        if not isinstance(v, str) and any(isinstance(m.value, str) for m in ann):
            return f"expected one of {', '.join(str(m.value) for m in ann)}, got {shown(v)}"
    return None


def _options(ann: Any) -> list[Any]:
    while typing.get_origin(ann) is typing.Annotated:  # Annotated[float, ...] inside a tuple: pydantic strips
        ann = typing.get_args(ann)[0]  # it from a field's own annotation only
    origin = typing.get_origin(ann)
    if origin is typing.Union or origin is types.UnionType:
        return [a for a in typing.get_args(ann) if a is not type(None)]
    return [ann]


def coercions(model: type[BaseModel], data: Any, loc: Loc = ()) -> Iterator[tuple[Loc, str]]:
    """(location in ``data``, message) of every value of ``data`` that ``model`` would convert."""
    if not isinstance(data, dict):
        return
    for name, value in data.items():
        info = model.model_fields.get(name)
        if info is not None:
            yield from _check(info.annotation, value, (*loc, name))


def _check(ann: Any, value: Any, loc: Loc) -> Iterator[tuple[Loc, str]]:
    if value is None:
        return
    found: list[list[tuple[Loc, str]]] = []
    for option in _options(ann):
        errs = list(_check_one(option, value, loc))
        if not errs:
            return
        found.append(errs)
    if found:
        yield from found[0]


def _check_one(ann: Any, value: Any, loc: Loc) -> Iterator[tuple[Loc, str]]:
    origin = typing.get_origin(ann)
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        yield from coercions(ann, value, loc)
    elif origin in (tuple, list) and isinstance(value, list):
        args = typing.get_args(ann)
        for i, item in enumerate(value):
            if origin is tuple and args and args[-1] is not Ellipsis:
                if i >= len(args):
                    return
                item_ann = args[i]
            else:
                item_ann = args[0] if args else Any
            yield from _check(item_ann, item, (*loc, i))
    elif origin is typing.Literal:
        if not any(type(a) is type(value) and a == value for a in typing.get_args(ann)):
            if isinstance(value, (bool, int, float)) and any(isinstance(a, str) for a in typing.get_args(ann)):
                yield loc, f"expected one of {', '.join(map(str, typing.get_args(ann)))}, got {shown(value)}"
    else:
        problem = _problem(ann, value)
        if problem:
            yield loc, problem
