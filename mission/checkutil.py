"""Helpers of the mission language's checker (mission.language): reading a file, hints, walking
pydantic locations back to YAML nodes, the robot overrides' merge, and the mode check that skips
the consequences of a refused step (docs/missions.md, "Static checks")."""

from __future__ import annotations

import difflib
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel

from aerohumanoid.behaviors.base import Args
from aerohumanoid.mission.errors import MissionError, MissionInvalid
from aerohumanoid.mission.yamlnodes import Node, position, scalar

if TYPE_CHECKING:
    from aerohumanoid.mission.steps import Mission

MAX_HINT_CHOICES = 100
"""Names compared for a "did you mean" hint (a file with thousands of names stays fast)."""
MAX_FILE_BYTES = 1 << 20
"""A mission file larger than this is refused unread."""


def hint(word: str, choices: Iterable[str]) -> str:
    """"; did you mean 'x'?" when a close match exists, else "". Bounded work: only names of about the
    word's length are compared, at most :data:`MAX_HINT_CHOICES` of them."""
    if len(word) > 64:
        return ""
    near = [c for c in choices if abs(len(c) - len(word)) <= len(word) // 2 + 3][:MAX_HINT_CHOICES]
    match = difflib.get_close_matches(word, near, n=1, cutoff=0.6)
    return f"; did you mean '{match[0]}'?" if match else ""


def from_plain(value: Any, line: int, col: int) -> Node:
    if isinstance(value, dict):
        n = Node("map", {}, line, col)
        for k, v in value.items():
            n.value[str(k)] = from_plain(v, line, col)
            n.keys[str(k)] = (line, col)
        return n
    if isinstance(value, list):
        return Node("seq", [from_plain(v, line, col) for v in value], line, col)
    return scalar(value, line, col)


def walk_loc(node: Node, loc: tuple[Any, ...]) -> tuple[Node, list[str], tuple[Any, ...]]:
    """The deepest node along pydantic's ``loc``, the path walked ("to[2]" style) and the rest."""
    target = node
    walked: list[str] = []
    for i, part in enumerate(loc):
        if target.kind == "map" and isinstance(part, str) and part in target.value:
            target = target.value[part]
            walked.append(part)
        elif target.kind == "seq" and isinstance(part, int) and 0 <= part < len(target.value):
            target = target.value[part]
            if walked:
                walked[-1] += f"[{part}]"
            else:
                walked.append(f"[{part}]")
        else:
            return target, walked, loc[i:]
    return target, walked, ()


def fields_at(model: type[BaseModel] | None, loc: tuple[Any, ...]) -> list[str]:
    """Field names of the (nested) pydantic model at ``loc``, for hints."""
    for part in loc:
        if model is None or not isinstance(part, str) or part not in model.model_fields:
            return []
        ann = model.model_fields[part].annotation
        model = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
    return list(model.model_fields) if model else []


def read_text(path: str | Path, kind: str = "a mission is a YAML text file", limit: int = MAX_FILE_BYTES) -> str:
    """The text of a mission file (or what ``kind`` says): a regular file of at most ``limit`` bytes in
    UTF-8, or :class:`MissionInvalid` saying where it is not. A device or a pipe is refused before it
    is opened: ``/dev/zero`` would be read without end, a FIFO would wait for a writer."""
    file, f = str(path), Path(path)
    try:
        if f.exists() and not f.is_file():
            raise MissionInvalid([MissionError(f"not a regular file ({kind})", file)])
        with open(f, "rb") as stream:
            data = stream.read(limit + 1)
    except OSError as e:
        raise MissionInvalid([MissionError(f"cannot read the file: {e.strerror or e}", file)]) from None
    if len(data) > limit:
        raise MissionInvalid([MissionError(f"the file is larger than {limit // 1024} KiB ({kind})", file)])
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        good = data[:e.start].decode("utf-8")
        line, col = position(good, len(good))
        raise MissionInvalid([MissionError(f"not UTF-8 text: byte 0x{data[e.start]:02x} ({kind}, in UTF-8)",
                                           file, line, col)]) from None


def flow_errors(m: Mission, check_flow: Callable[[Mission], Iterable[MissionError]]) -> list[MissionError]:
    """The mode and hands errors of ``m``, less those that follow from a step whose arguments were
    refused: such a step is tried as leaving every mode and hand state, and only errors that occur
    whatever it does are kept (a cascade of an earlier error is not another error)."""
    from aerohumanoid.control.types import Mode

    unsure = [(s, s.behavior, s.args) for s in m.walk() if s.behavior is not None and s.args is None]
    if not unsure:
        return list(check_flow(m))
    kept: dict[tuple[int, int, str], MissionError] | None = None
    try:
        for mode in Mode:
            for holding in ("keep", None, "an object"):
                for s, cls, _ in unsure:
                    s.behavior = type(cls.__name__, (cls,), {
                        "leaves_mode": classmethod(lambda c, a, before, mode=mode: mode),
                        "leaves_holding": classmethod(lambda c, a, before, h=holding: before if h == "keep" else h)})
                    s.args = Args.model_construct()
                found = {(e.line, e.col, e.message.split(", but")[0]): e for e in check_flow(m)}
                kept = found if kept is None else {k: v for k, v in kept.items() if k in found}
    finally:
        for s, cls, args in unsure:
            s.behavior, s.args = cls, args
    return list((kept or {}).values())


def deep_merge(base: dict[str, Any], new: dict[str, Any]) -> dict[str, Any]:
    """``base`` with the (nested) keys of ``new`` replaced, as RobotParams.with_overrides merges."""
    out = dict(base)
    for key, value in new.items():
        both = isinstance(value, dict) and isinstance(out.get(key), dict)
        out[key] = deep_merge(out[key], value) if both else value
    return out


def is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)
