"""Safe, bounded YAML loading that keeps the line and column of every node (docs/missions.md, "Numbers
and text" and "Limits").

Only YAML's plain data (mappings with string keys, sequences, strings, numbers, booleans, null) is
built; any other tag (``!!python/object``, ``!!binary``, custom ``!tags``) is an error at its line,
so nothing in a mission file can construct a Python object or run code.

Plain scalars are read with the YAML 1.2 core schema, decimal only: ``5``, ``-2.5``, ``1e3`` are
numbers; ``true``/``false`` booleans; ``null``/``~``/nothing null; everything else, including YAML
1.1's ``1:30``, ``0b101``, ``0x1f``, ``010``, ``1_000``, ``yes``/``on`` and quoted text, is a string.
Numbers are finite and smaller than :data:`LIMIT` (1e18) in magnitude.

The tree is built from the parser's events without recursion, and its size is bounded *as if every
alias were expanded* (:data:`MAX_NODES`, :data:`MAX_DEPTH`), so an alias bomb or deep nesting is an
error at its place instead of gigabytes or a ``RecursionError``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any, Literal

import yaml

from aerohumanoid.mission.errors import MissionError, MissionInvalid

MAX_DEPTH = 64
"""Deepest nesting of mappings and sequences (aliases expanded); a mission needs about 3 a sequence."""
MAX_NODES = 20_000
"""Most values in one file, counting every alias as the copy it stands for."""
MAX_SCALAR = 64 * 1024
"""Longest string (characters), also after ``${param}`` interpolation."""
MAX_INT_DIGITS = 18
"""Longest whole number (digits); larger ones are refused, not rounded."""
LIMIT = 1e18
"""Numbers are smaller than this in magnitude (a JSON Schema can say so: mission.schema)."""

_YAML = "tag:yaml.org,2002:"
_STR, _INT, _FLOAT, _BOOL, _NULL = (_YAML + t for t in ("str", "int", "float", "bool", "null"))
_MERGE = _YAML + "merge"
_NULLS = {"", "~", "null", "Null", "NULL"}
_BOOLS = {"true": True, "True": True, "TRUE": True, "false": False, "False": False, "FALSE": False}
_INT_RE = re.compile(r"[-+]?[0-9]+")
_FLOAT_RE = re.compile(r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?")
_SPECIAL_FLOAT = re.compile(r"[-+]?\.(inf|Inf|INF)|\.(nan|NaN|NAN)")
_YAML11_NUMBER = re.compile(r"[-+]?(0b[01_]+|0x[0-9a-fA-F_]+|0o?[0-7_]+|[0-9][0-9_]*(:[0-5]?[0-9])+(\.[0-9_]*)?"
                            r"|[0-9][0-9_]*_[0-9_]*(\.[0-9_]*)?)")
# YAML's printable characters (YAML 1.2 §5.1): tab, newlines and everything from space up, less
# DEL, C1 controls (but NEL), surrogates and the two non-characters U+FFFE/U+FFFF.
_NON_PRINTABLE = re.compile("[^\t\n\r\x20-\x7e\x85\xa0-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")


@dataclass(eq=False)
class Node:
    """A YAML value and where it starts (1-based line and column)."""

    kind: Literal["map", "seq", "scalar"]
    value: Any
    """dict[str, Node] (map), list[Node] (seq) or a plain scalar."""
    line: int
    col: int
    keys: dict[str, tuple[int, int]] = field(default_factory=dict)
    """map only: (line, col) of each key."""
    size: int = 1
    """Values in this node with aliases expanded (itself included)."""
    height: int = 0
    """Nesting below this node with aliases expanded (0 for a scalar)."""

    def key_pos(self, key: str) -> tuple[int, int]:
        """(line, col) of ``key`` in this mapping, or of the mapping itself."""
        return self.keys.get(key, (self.line, self.col))

    def get(self, key: str) -> Node | None:
        return self.value.get(key) if self.kind == "map" else None


def plain(node: Node | None) -> Any:
    """The node as plain Python data (dicts, lists, scalars)."""
    if node is None:
        return None
    if node.kind == "map":
        return {k: plain(v) for k, v in node.value.items()}
    if node.kind == "seq":
        return [plain(v) for v in node.value]
    return node.value


def scalar(value: Any, line: int, col: int) -> Node:
    return Node("scalar", value, line, col)


def _short(tag: str) -> str:
    return "!!" + tag[len(_YAML):] if tag.startswith(_YAML) else tag


def looks_like_yaml11_number(text: str) -> bool:
    """``1:30``, ``0b101``, ``0x1f``, ``010``, ``1_000``: numbers in YAML 1.1, text here."""
    return bool(_YAML11_NUMBER.fullmatch(text))


def number_of(text: str, tag: str) -> tuple[Any, str | None]:
    """The value of scalar ``text`` under ``tag`` (YAML 1.2 core, decimal), or (None, why not)."""
    if tag == _STR:
        return text, None
    if tag == _NULL:
        return (None, None) if text in _NULLS else (None, f"'!!null' of {text!r}")
    if tag == _BOOL:
        return (_BOOLS[text], None) if text in _BOOLS else (None, f"'!!bool' of {text!r} (true or false)")
    if tag == _INT or tag == _FLOAT:
        if _SPECIAL_FLOAT.fullmatch(text):
            return None, f"{text} is not a finite number"
        if _INT_RE.fullmatch(text) or (tag == _FLOAT and _FLOAT_RE.fullmatch(text)):
            digits = len(text.lstrip("+-").split(".")[0].split("e")[0].split("E")[0].lstrip("0"))
            if digits > MAX_INT_DIGITS:
                return None, f"the number {text[:24]}{'…' if len(text) > 24 else ''} is too large"
            value: Any = float(text) if tag == _FLOAT or not _INT_RE.fullmatch(text) else int(text)
            if not math.isfinite(value) or abs(value) >= LIMIT:
                return None, f"the number {text[:24]}{'…' if len(text) > 24 else ''} is too large"
            return value, None
        kind = "whole number" if tag == _INT else "number"
        return None, f"'{_short(tag)}' of {text[:40]!r} (a decimal {kind})"
    return None, f"tag '{_short(tag)}'"


def _resolve_plain(text: str) -> str:
    """The tag of an untagged plain scalar (YAML 1.2 core schema, decimal numbers only)."""
    if text in _NULLS:
        return _NULL
    if text in _BOOLS:
        return _BOOL
    if re.fullmatch(r"[-+]?0[0-9]+", text):  # 010: 8 in YAML 1.1, 10 in 1.2: text here
        return _STR
    if _INT_RE.fullmatch(text):
        return _INT
    if _FLOAT_RE.fullmatch(text) or _SPECIAL_FLOAT.fullmatch(text):
        return _FLOAT
    if text == "<<":
        return _MERGE
    return _STR


def position(text: str, index: int) -> tuple[int, int]:
    """1-based (line, column) of character ``index`` of ``text``."""
    line = text.count("\n", 0, index) + 1
    return line, index - (text.rfind("\n", 0, index) + 1) + 1


def check_characters(text: str, file: str) -> None:
    """Refuse control characters (NUL, ESC, …) at their place: YAML does not allow them."""
    m = _NON_PRINTABLE.search(text)
    if m:
        line, col = position(text, m.start())
        raise MissionInvalid([MissionError(f"control character U+{ord(m.group()):04X} is not allowed in a "
                                           "mission file", file, line, col)])


class _Loader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # type: ignore[misc]
    """libyaml's parser when PyYAML has it (fast, iterative), else PyYAML's."""


class _Builder:
    """Builds :class:`Node` trees from parser events with an explicit stack (no recursion)."""

    def __init__(self, file: str) -> None:
        self.file = file
        self.errors: list[MissionError] = []
        self.anchors: dict[str, Node] = {}
        self.open_anchors: set[str] = set()
        self.total = 0
        # Each open collection: [node, anchor, pending key (text, line, col) | None, key event].
        self.stack: list[list[Any]] = []
        self.root: Node | None = None

    def error(self, line: int, col: int, message: str) -> None:
        self.errors.append(MissionError(message, self.file, line, col))

    def fatal(self, line: int, col: int, message: str) -> MissionInvalid:
        return MissionInvalid([*self.errors, MissionError(message, self.file, line, col)])

    def count(self, size: int, height: int, line: int, col: int) -> None:
        """Add ``size`` values of ``height`` at the current depth; refuse past the bounds."""
        self.total += size
        if self.total > MAX_NODES:
            raise self.fatal(line, col, f"the file has more than {MAX_NODES} values (aliases counted as "
                                        "the copies they stand for): not a mission")
        if height + len(self.stack) > MAX_DEPTH:
            raise self.fatal(line, col, f"nested deeper than {MAX_DEPTH} levels (aliases expanded): "
                                        "not a mission")

    def event(self, ev: yaml.Event) -> None:
        line, col = ev.start_mark.line + 1, ev.start_mark.column + 1
        if isinstance(ev, yaml.ScalarEvent):
            self.count(1, 0, line, col)
            self.add(self.scalar(ev, line, col), ev.anchor, ev)
        elif isinstance(ev, yaml.AliasEvent):
            if ev.anchor in self.open_anchors:
                raise self.fatal(line, col, f"alias '*{ev.anchor}' refers to a value that contains it")
            target = self.anchors.get(ev.anchor)
            if target is None:  # the parser refuses undefined aliases; kept for safety
                raise self.fatal(line, col, f"undefined alias '*{ev.anchor}'")
            self.count(target.size, target.height, line, col)
            self.add(target, None, ev)
        elif isinstance(ev, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            is_map = isinstance(ev, yaml.MappingStartEvent)
            node = Node("map" if is_map else "seq", {} if is_map else [], line, col)
            self.count(1, 1, line, col)
            if ev.tag not in (None, "!", _YAML + ("map" if is_map else "seq")):
                self.error(line, col, f"tag '{_short(ev.tag)}' is not allowed in a mission file "
                                      "(mission files build no Python objects)")
            if ev.anchor:
                self.open_anchors.add(ev.anchor)
            self.stack.append([node, ev.anchor, None, ev])
        elif isinstance(ev, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            node, anchor, _key, start = self.stack.pop()
            children = node.value.values() if node.kind == "map" else node.value
            node.height = 1 + max((c.height for c in children), default=0)
            self.count(0, node.height, node.line, node.col)
            self.add(node, anchor, start)

    def scalar(self, ev: yaml.ScalarEvent, line: int, col: int) -> Node:
        text = ev.value
        if len(text) > MAX_SCALAR:
            raise self.fatal(line, col, f"a value longer than {MAX_SCALAR // 1024} Ki characters: not a mission")
        tag = ev.tag
        if tag in (None, "!"):
            tag = _resolve_plain(text) if ev.implicit[0] and tag is None else _STR
        if tag == _MERGE:
            return Node("scalar", _MERGE, line, col)
        value, problem = number_of(text, tag)
        if problem is not None:
            if problem.startswith("tag "):
                self.error(line, col, f"{problem} is not allowed in a mission file "
                                      "(mission files build no Python objects)")
            elif problem.startswith("'!!"):
                self.error(line, col, f"bad value: {problem}")
            else:
                self.error(line, col, problem)
        return Node("scalar", value, line, col)

    def add(self, node: Node, anchor: str | None, ev: yaml.Event) -> None:
        if anchor:
            self.anchors[anchor] = node
            self.open_anchors.discard(anchor)
        if not self.stack:
            self.root = node
            return
        parent = self.stack[-1]
        pnode: Node = parent[0]
        if pnode.kind == "seq":
            pnode.value.append(node)
            pnode.size += node.size
            return
        if parent[2] is None:  # a key
            if node.kind != "scalar" or (node.value is not None and not isinstance(node.value, (str, int, float))):
                self.error(node.line, node.col, "mapping keys must be plain strings")
                parent[2] = ("", node.line, node.col, False)
            elif node.value == _MERGE and isinstance(ev, yaml.ScalarEvent) and ev.value == "<<":
                self.error(node.line, node.col, "merge keys ('<<') are not supported")
                parent[2] = ("", node.line, node.col, False)
            else:
                # The key's source text, not its value: 'on' stays 'on', '1.0' stays '1.0'.
                key = ev.value if isinstance(ev, yaml.ScalarEvent) else str(node.value)
                parent[2] = (key, node.line, node.col, True)
            return
        key, kline, kcol, ok = parent[2]
        parent[2] = None
        if not ok:
            return
        if key in pnode.value:
            self.error(kline, kcol, f"duplicate key '{key}' (first at line {pnode.keys[key][0]})")
            return
        pnode.keys[key] = (kline, kcol)
        pnode.value[key] = node
        pnode.size += node.size


def load_nodes(text: str, file: str = "<mission>") -> Node:
    """Parse ``text`` into located nodes; raises :class:`MissionInvalid` with every problem found."""
    node, errors = load_nodes_lenient(text, file)
    if errors:
        raise MissionInvalid(errors)
    return node


def load_nodes_lenient(text: str, file: str = "<mission>") -> tuple[Node, list[MissionError]]:
    """Parse ``text`` into located nodes plus the problems of individual nodes (a refused tag
    becomes a null value there), so that the checks can go on and list the file's other errors.
    Raises :class:`MissionInvalid` when the text cannot be parsed at all or exceeds the bounds."""
    check_characters(text, file)
    builder = _Builder(file)
    documents = 0
    try:
        for ev in yaml.parse(text, Loader=_Loader):
            if isinstance(ev, yaml.DocumentStartEvent):
                documents += 1
                if documents > 1:
                    m = ev.start_mark
                    raise builder.fatal(m.line + 1, m.column + 1, "a mission file holds one YAML document")
            else:
                builder.event(ev)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
        problem = " ".join(str(e.problem or e.context or "bad YAML").split())
        raise MissionInvalid([MissionError(f"YAML syntax: {problem}", file, line, col)]) from None
    except yaml.YAMLError as e:  # e.g. a reader error: it knows the character's index
        index = getattr(e, "position", None)
        line, col = position(text, index) if isinstance(index, int) else (1, 1)
        reason = getattr(e, "reason", None) or " ".join(str(e).split())
        raise MissionInvalid([MissionError(f"YAML: {reason}", file, line, col)]) from None
    if builder.root is None:
        raise MissionInvalid([MissionError("the file is empty", file, 1, 1)])
    return builder.root, list(builder.errors)


def value_of(text: str, file: str, line: int, col: int) -> tuple[Any, str | None]:
    """A ``--set`` value: ``text`` read as one YAML value with the same rules as a file's, or
    (None, why not) in one line."""
    if not text.strip():
        return "", None
    try:
        node = load_nodes(text, file)
    except MissionInvalid as e:
        return None, "; ".join(err.message for err in e.errors)
    if node.kind == "map":
        return None, "give a scalar or a list, not a mapping"
    return plain(node), None
