"""``--vary KEY=DIST`` of ``mission sweep`` (docs/sweeps.md): mission paths and the distributions drawn
for them.

KEY is a path into the mission document: dot-separated names, each optionally followed by ``[i]``
list indices (``params.cruise``, ``world_params.marker.position``, ``steps[2].place.standoff``).
DIST is ``uniform(a, b)``, ``normal(m, s)``, ``choice([v, ...])``, a constant, or a list of these,
one per component of a vector (``[uniform(1.4, 1.6), normal(0, 0.1), 1.2]``). DIST is read with
:mod:`ast`, never evaluated: only these calls and literal values are accepted.
"""

from __future__ import annotations

import ast
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from aerohumanoid.mission.errors import shown

_SEGMENT = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")
DIST_NAMES = ("uniform", "normal", "choice")
MAX_DIST_CHARS = 10_000
"""Characters a DIST may have (a choice of a few hundred vectors fits)."""
MAX_DIST_DEPTH = 20
"""Levels a DIST's expression may nest (``choice([[0, -1, 2]])`` has 6): deeper is not a distribution, and
Python's own parser and ``ast`` functions recurse, so it must be refused before they meet it."""


class SweepUsageError(ValueError):
    """A bad ``mission sweep`` argument (the CLI prints it and exits 2)."""


PathPart = str | int


def parse_key(key: str) -> tuple[PathPart, ...]:
    """``"world_params.marker.position"`` → ``("world_params", "marker", "position")``;
    ``"steps[2].fly.to"`` → ``("steps", 2, "fly", "to")``."""
    parts: list[PathPart] = []
    for segment in key.split("."):
        m = _SEGMENT.fullmatch(segment)
        if not m:
            raise SweepUsageError(f"bad key {key!r}: a key is names separated by '.', each optionally "
                                  "followed by [index] (e.g. params.cruise, world_params.marker.position)")
        parts.append(m.group(1))
        parts.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return tuple(parts)


@dataclass(frozen=True)
class Dist:
    """One scalar distribution (``kind`` in uniform, normal, choice, const)."""

    kind: str
    args: tuple[Any, ...]

    def sample(self, rng: np.random.Generator) -> Any:
        if self.kind == "uniform":
            return float(rng.uniform(self.args[0], self.args[1]))
        if self.kind == "normal":
            return float(rng.normal(self.args[0], self.args[1]))
        if self.kind == "choice":
            return self.args[int(rng.integers(len(self.args)))]
        return self.args[0]

    def __str__(self) -> str:
        if self.kind == "const":
            return repr(self.args[0])
        if self.kind == "choice":
            return f"choice({list(self.args)!r})"
        return f"{self.kind}({', '.join(f'{a:g}' for a in self.args)})"


@dataclass(frozen=True)
class Vary:
    """One ``--vary``: the key, its path and a distribution (or one per component)."""

    key: str
    path: tuple[PathPart, ...]
    dist: Dist | tuple[Dist, ...]
    text: str

    def sample(self, rng: np.random.Generator) -> Any:
        if isinstance(self.dist, Dist):
            return self.dist.sample(rng)
        return [d.sample(rng) for d in self.dist]

    def columns(self, value: Any) -> dict[str, Any]:
        """The table columns of a drawn value: ``KEY``, or ``KEY[i]`` per component of a list."""
        if isinstance(value, list):
            return {f"{self.key}[{i}]": v for i, v in enumerate(value)}
        return {self.key: value}


def _number(node: ast.expr, what: str) -> float:
    try:
        value = ast.literal_eval(node)
    except (ValueError, SyntaxError):
        raise SweepUsageError(f"{what} must be a number") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SweepUsageError(f"{what} must be a finite number (got {value!r})")
    return float(value)


def _scalar(node: ast.expr) -> Dist:
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in DIST_NAMES:
            name = ast.unparse(node.func)
            raise SweepUsageError(f"unknown distribution {name!r} (use {', '.join(DIST_NAMES)})")
        name = node.func.id
        if node.keywords:
            raise SweepUsageError(f"{name}() takes positional arguments only")
        if name == "choice":
            if len(node.args) != 1 or not isinstance(node.args[0], (ast.List, ast.Tuple)):
                raise SweepUsageError("choice takes one list: choice([a, b, ...])")
            try:
                options = [ast.literal_eval(e) for e in node.args[0].elts]
            except (ValueError, SyntaxError):
                raise SweepUsageError("choice([...]) takes literal values (numbers, text, booleans, lists)") from None
            if not options:
                raise SweepUsageError("choice([...]) needs at least one value")
            return Dist("choice", tuple(options))
        if len(node.args) != 2:
            raise SweepUsageError(f"{name} takes two numbers: {name}({'a, b' if name == 'uniform' else 'm, s'})")
        a, b = (_number(x, f"{name}'s arguments") for x in node.args)
        if name == "uniform" and not a <= b:
            raise SweepUsageError(f"uniform(a, b) needs a <= b (got {a:g}, {b:g})")
        if name == "normal" and not b >= 0:
            raise SweepUsageError(f"normal(m, s) needs s >= 0 (got s = {b:g})")
        return Dist(name, (a, b))
    try:
        value = ast.literal_eval(node)
    except (ValueError, SyntaxError):
        raise SweepUsageError(f"{ast.unparse(node)!r} is neither a distribution ({', '.join(DIST_NAMES)}) "
                              "nor a constant") from None
    return Dist("const", (value,))


def parse_dist(text: str) -> Dist | tuple[Dist, ...]:
    """A DIST string → one :class:`Dist`, or a tuple of them for a per-component list."""
    text = text.strip()
    if len(text) > MAX_DIST_CHARS:
        raise SweepUsageError(f"a distribution of {len(text)} characters (at most {MAX_DIST_CHARS})")
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as e:
        raise SweepUsageError(f"cannot read {shown(text)}: {e.msg}") from None
    except (RecursionError, MemoryError):  # the parser's stack, before any limit of ours can look
        raise SweepUsageError(f"cannot read {shown(text)}: nested more than {MAX_DIST_DEPTH} levels deep") from None
    if _depth(tree) > MAX_DIST_DEPTH:
        raise SweepUsageError(f"cannot read {shown(text)}: nested more than {MAX_DIST_DEPTH} levels deep")
    body = tree.body
    if isinstance(body, (ast.List, ast.Tuple)) and any(isinstance(e, ast.Call) for e in body.elts):
        if not body.elts:
            raise SweepUsageError("an empty list of distributions")
        return tuple(_scalar(e) for e in body.elts)
    return _scalar(body)


def _depth(tree: ast.AST) -> int:
    """How many levels ``tree`` nests (without recursing: it may be deeper than Python's stack)."""
    deepest, stack = 0, [(tree, 1)]
    while stack:
        node, depth = stack.pop()
        deepest = max(deepest, depth)
        if deepest > MAX_DIST_DEPTH:
            break
        stack.extend((child, depth + 1) for child in ast.iter_child_nodes(node))
    return deepest


def parse_vary(text: str) -> Vary:
    """``"KEY=DIST"`` → :class:`Vary`; raises :class:`SweepUsageError` with the reason."""
    key, sep, dist = text.partition("=")
    key = key.strip()
    if not sep or not key or not dist.strip():
        raise SweepUsageError(f"--vary takes KEY=DIST, e.g. params.cruise='uniform(1.0, 1.5)' (got {text!r})")
    try:
        return Vary(key, parse_key(key), parse_dist(dist), dist.strip())
    except SweepUsageError as e:
        raise SweepUsageError(f"--vary {key}: {e}") from None


def parse_varies(texts: Sequence[str]) -> list[Vary]:
    """Every ``--vary``; a key given twice is an error."""
    out: list[Vary] = []
    seen: set[str] = set()
    for text in texts:
        v = parse_vary(text)
        if v.key in seen:
            raise SweepUsageError(f"--vary {v.key} is given twice")
        seen.add(v.key)
        out.append(v)
    return out


def draw(seed: int, index: int, varies: Sequence[Vary]) -> tuple[int, dict[str, Any]]:
    """Run ``index``'s simulation seed and values. They depend only on (``seed``, ``index``) and the
    ``--vary`` list, not on the number of runs or workers: run i of a sweep is the same run every time."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, index]))
    run_seed = int(rng.integers(0, 2**32 - 1))
    return run_seed, {v.key: v.sample(rng) for v in varies}
