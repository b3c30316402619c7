"""What the runner drives: the robot interface behaviours use, plus the simulation's clock and log.

``aerohumanoid.worlds.create(...)`` returns one for PyBullet; a driver returns one on the robot;
``tests/stub_robot.py`` is a scripted one. A backend may also have ``begin() -> str``, which the
runner calls once, after every behaviour's ``setup`` and before the first tick, and says what it
returns; the robot arms there (``robot/backend.py``), so no setup runs with it armed.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

from aerohumanoid.behaviors.base import Robot

LOG_COLUMNS: tuple[str, ...] = (
    "t", "state", "mode", "x", "y", "z", "roll", "pitch", "yaw", "x_des", "y_des", "z_des",
    "roll_des", "pitch_des", "yaw_des", "thrust_1", "thrust_2", "thrust_3", "alpha_1", "alpha_2",
    "alpha_3", "contact_left", "contact_right", "contact_target",
)
"""The log's first columns (docs/missions.md, "What a run leaves"); SI units (m, rad, N, s)."""


@runtime_checkable
class Backend(Robot, Protocol):
    """A :class:`~aerohumanoid.behaviors.base.Robot` the runner can also step, time and log."""

    @property
    def time(self) -> float:
        """s, robot time now (0 at the start of the mission)."""
        ...

    @property
    def world_objects(self) -> Mapping[str, Any]:
        """Object name → pose etc., as the world gives them (handed to behaviours as ``ctx.world_objects``)."""
        ...

    def step(self) -> None:
        """Advance one control tick (1 / params.control.rate s of robot time)."""
        ...

    def telemetry(self) -> dict[str, float | str]:
        """The log columns other than ``t`` and ``state`` (may add extra keys, logged after them)."""
        ...

    def close(self) -> None:
        """Release the simulation or the link to the robot."""
        ...
