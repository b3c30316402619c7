"""Every behaviour the mission language knows, by its YAML key.

A behaviour's module is imported the first time its class is asked for, not when the registry is:
a mission that only flies never imports the arm's inverse kinematics, the marker detector or the
head camera's calibration (docs/architecture.md, "Start-up"). Iterating the keys imports nothing;
``values()`` and ``items()`` import every behaviour.

Each behaviour class declares the metrics it can put in the run report (``Behavior.metrics``);
:meth:`BehaviorRegistry.metrics` and :meth:`BehaviorRegistry.putters` read them (docs/missions.md,
"Metrics").
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, MutableMapping

from aerohumanoid.behaviors.base import Behavior, Metric

_SHIPPED: dict[str, str] = {  # key -> "module:class"; a test checks each class's ``name`` is its key
    "transform": "aerohumanoid.behaviors.transform:Transform",
    "fly": "aerohumanoid.behaviors.fly:Fly",
    "walk": "aerohumanoid.behaviors.walk:Walk",
    "drive": "aerohumanoid.behaviors.drive:Drive",
    "pick": "aerohumanoid.behaviors.pick:Pick",
    "place_on_wall": "aerohumanoid.behaviors.place_on_wall:PlaceOnWall",
    "wait": "aerohumanoid.behaviors.wait:Wait",
}


class BehaviorRegistry(MutableMapping[str, type[Behavior]]):
    """YAML key -> behaviour class, importing each class's module when it is first looked up.

    Entries added with ``registry[key] = cls`` (a test's behaviour, a plugin) are classes already."""

    def __init__(self, where: dict[str, str]) -> None:
        self._where: dict[str, str | type[Behavior]] = dict(where)

    def __getitem__(self, key: str) -> type[Behavior]:
        entry = self._where[key]
        if isinstance(entry, str):
            module, _, name = entry.partition(":")
            entry = getattr(importlib.import_module(module), name)
            if entry.name != key:
                raise TypeError(f"{module}.{name} is registered as '{key}' but is named '{entry.name}'")
            self._where[key] = entry
        return entry

    def __setitem__(self, key: str, cls: type[Behavior]) -> None:
        self._where[key] = cls

    def __delitem__(self, key: str) -> None:
        del self._where[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._where)

    def __len__(self) -> int:
        return len(self._where)

    def __contains__(self, key: object) -> bool:
        return key in self._where

    def metrics(self) -> dict[str, tuple[Metric, ...]]:
        """Behaviour key → the metrics it declares (imports every behaviour)."""
        return {key: cls.metrics for key, cls in self.items()}

    def putters(self, name: str) -> list[str]:
        """The keys of the behaviours that declare metric ``name`` (imports every behaviour)."""
        return [key for key, declared in self.metrics().items() if any(m.name == name for m in declared)]


BEHAVIORS: BehaviorRegistry = BehaviorRegistry(_SHIPPED)
