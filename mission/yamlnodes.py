"""Safe YAML loading that keeps the line and column of every node.

Only YAML's plain data (mappings with string keys, sequences, strings, numbers, booleans, null) is
built; any other tag (``!!python/object``, ``!!binary``, custom ``!tags``) is an error at its line,
so nothing in a mission file can construct a Python object or run code.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import yaml

from aerohumanoid.mission.errors import MissionError, MissionInvalid

_YAML = "tag:yaml.org,2002:"
_SCALAR_TAGS = {_YAML + t for t in ("str", "int", "float", "bool", "null")}
_TIMESTAMP = _YAML + "timestamp"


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


class _Builder:
    def __init__(self, file: str) -> None:
        self.file = file
        self.errors: list[MissionError] = []
        self.memo: dict[int, Node] = {}
        self.constructor = yaml.SafeLoader("")

    def error(self, node: yaml.Node, message: str) -> None:
        m = node.start_mark
        self.errors.append(MissionError(message, self.file, m.line + 1, m.column + 1))

    def build(self, node: yaml.Node) -> Node:
        if id(node) in self.memo:  # an alias: share the node (no exponential expansion)
            return self.memo[id(node)]
        line, col = node.start_mark.line + 1, node.start_mark.column + 1
        if isinstance(node, yaml.MappingNode):
            out = Node("map", {}, line, col)
            self.memo[id(node)] = out
            if node.tag != _YAML + "map":
                self.error(node, f"tag '{_short(node.tag)}' is not allowed in a mission file "
                                 "(mission files build no Python objects)")
            for knode, vnode in node.value:
                if knode.tag == _YAML + "merge":
                    self.error(knode, "merge keys ('<<') are not supported")
                    continue
                if not isinstance(knode, yaml.ScalarNode) or knode.tag not in _SCALAR_TAGS:
                    self.error(knode, "mapping keys must be plain strings")
                    continue
                # The key's source text, not its YAML 1.1 value: 'on' stays 'on', not True.
                key = str(knode.value)
                kpos = (knode.start_mark.line + 1, knode.start_mark.column + 1)
                if key in out.value:
                    first = out.keys[key]
                    self.error(knode, f"duplicate key '{key}' (first at line {first[0]})")
                    continue
                out.keys[key] = kpos
                out.value[key] = self.build(vnode)
            return out
        if isinstance(node, yaml.SequenceNode):
            out = Node("seq", [], line, col)
            self.memo[id(node)] = out
            if node.tag != _YAML + "seq":
                self.error(node, f"tag '{_short(node.tag)}' is not allowed in a mission file "
                                 "(mission files build no Python objects)")
            out.value.extend(self.build(v) for v in node.value)
            return out
        assert isinstance(node, yaml.ScalarNode)
        if node.tag == _TIMESTAMP:
            value: Any = str(node.value)
        elif node.tag in _SCALAR_TAGS:
            try:
                value = self.constructor.construct_object(node)
            except yaml.YAMLError as e:
                self.error(node, f"bad value: {e}")
                value = None
        else:
            self.error(node, f"tag '{_short(node.tag)}' is not allowed in a mission file "
                             "(mission files build no Python objects)")
            value = None
        out = scalar(value, line, col)
        self.memo[id(node)] = out
        return out


def load_nodes(text: str, file: str = "<mission>") -> Node:
    """Parse ``text`` into located nodes; raises :class:`MissionInvalid` with every problem found."""
    node, errors = load_nodes_lenient(text, file)
    if errors:
        raise MissionInvalid(errors)
    return node


def load_nodes_lenient(text: str, file: str = "<mission>") -> tuple[Node, list[MissionError]]:
    """Parse ``text`` into located nodes plus the problems of individual nodes (a refused tag
    becomes a null value there), so that the checks can go on and list the file's other errors.
    Raises :class:`MissionInvalid` only when the text cannot be parsed at all."""
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        line, col = (mark.line + 1, mark.column + 1) if mark else (0, 0)
        problem = e.problem or e.context or "bad YAML"
        raise MissionInvalid([MissionError(f"YAML syntax: {problem}", file, line, col)]) from None
    except yaml.YAMLError as e:
        raise MissionInvalid([MissionError(f"YAML: {e}", file)]) from None
    if root is None:
        raise MissionInvalid([MissionError("the file is empty", file, 1, 1)])
    builder = _Builder(file)
    node = builder.build(root)
    return node, list(builder.errors)
