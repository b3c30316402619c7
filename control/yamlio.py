"""YAML parsed by libyaml when PyYAML was built with it (about 15× faster on the robot and gains
files), with PyYAML's own messages for a file it refuses (docs/architecture.md, "Start-up")."""

from __future__ import annotations

import re
from typing import IO, Any

import yaml

_EXPONENT = re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$")
"""A number with an exponent, ``1e-1`` or ``1.5e3``: YAML 1.2's, and mission files' (mission/yamlnodes.py),
but text to YAML 1.1's resolver, whose floats need a dot and a signed exponent ('marker_size must
hold numbers, got 1e-1')."""


def _with_exponents(base: type[Any]) -> type[Any]:
    loader = type(f"{base.__name__}Numbers", (base,), {})
    loader.add_implicit_resolver("tag:yaml.org,2002:float", _EXPONENT, list("-+.0123456789"))
    return loader


_SAFE: type[yaml.SafeLoader] = _with_exponents(yaml.SafeLoader)
_FAST: type[yaml.SafeLoader] | None = (_with_exponents(yaml.CSafeLoader) if hasattr(yaml, "CSafeLoader")
                                       else None)


def safe_load(stream: str | bytes | IO[str]) -> Any:
    """``yaml.safe_load``, through libyaml where it is available. A document libyaml refuses is
    parsed again by the pure-Python loader, so the error raised (and its line and column) is the one
    ``yaml.safe_load`` gives."""
    if not isinstance(stream, (str, bytes)):
        stream = stream.read()
    if _FAST is not None:
        try:
            return yaml.load(stream, Loader=_FAST)  # noqa: S506 (CSafeLoader is the safe loader)
        except yaml.YAMLError:
            pass
    return yaml.load(stream, Loader=_SAFE)  # noqa: S506 (the safe loader, with YAML 1.2's exponents)


def compose(text: str) -> yaml.Node | None:
    """``yaml.compose`` with the safe loader (its nodes carry the marks), through libyaml where it
    is available, and PyYAML's own error for a document libyaml refuses."""
    if _FAST is not None:
        try:
            return yaml.compose(text, Loader=_FAST)
        except yaml.YAMLError:
            pass
    return yaml.compose(text, Loader=_SAFE)
