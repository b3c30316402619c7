"""World names and their parameters, checked without importing pybullet (the compiler uses this)."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError


class WorldParams(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class FlatParams(WorldParams):
    """A floor and nothing else."""


WORLD_PARAMS: dict[str, type[WorldParams]] = {"flat": FlatParams}


def check_world(world: str, params: dict[str, Any] | None) -> WorldParams:
    """The validated parameters of ``world``; raises KeyError (unknown world) or ValidationError."""
    if world not in WORLD_PARAMS:
        raise KeyError(world)
    return WORLD_PARAMS[world].model_validate(params or {})


__all__ = ["WORLD_PARAMS", "WorldParams", "check_world", "ValidationError"]
