"""Where the robot has been: the ground it stood, walked or rolled on, and the way it has flown since it
last left the ground. The runner adds the sensed state every tick (``Context.trail``); the fallback
reads it to land only on ground the robot has stood on (behaviors/safe.py, docs/behaviors.md).

Positions are the CoG frame's, world frame, as sensed (motion capture). Points are kept
:data:`SPACING` apart, so a trail costs a comparison per tick and a point per 0.1 m.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from aerohumanoid.control.types import Mode

SPACING = 0.1
"""m between the points kept."""
MAX_POINTS = 10_000
"""points kept of each (1 km at SPACING); beyond, the ground keeps its newest half and the flight every
other point but its first."""


class Trail:
    """The ground track (x, y) of every tick off ``air`` mode, and the flight since (x, y, z), whose first
    point is where the robot last was off ``air`` mode."""

    def __init__(self) -> None:
        self.ground: list[tuple[float, float]] = []
        """(x, y) m, where the robot stood, walked or rolled, :data:`SPACING` apart."""
        self.flight: list[tuple[float, float, float]] = []
        """(x, y, z) m, the path flown since it last left the ground, from the last ground position."""
        self._last_ground: tuple[float, float, float] | None = None

    def add(self, mode: Mode, position: Sequence[float]) -> None:
        """One tick: the mode and the sensed position (3,) m."""
        x, y, z = float(position[0]), float(position[1]), float(position[2])
        if mode is not Mode.AIR:
            self._last_ground = (x, y, z)
            if self.flight:
                self.flight = []
            g = self.ground
            if not g or math.hypot(x - g[-1][0], y - g[-1][1]) >= SPACING:
                g.append((x, y))
                if len(g) > MAX_POINTS:
                    del g[: len(g) // 2]
            return
        f = self.flight
        if not f:
            f.append(self._last_ground or (x, y, z))
        last = f[-1]
        if math.dist((x, y, z), last) >= SPACING:
            f.append((x, y, z))
            if len(f) > MAX_POINTS:
                f[1:] = f[1::2]

    def stood_near(self, x: float, y: float, radius: float) -> bool:
        """Whether the robot has stood, walked or rolled within ``radius`` m of (x, y) (horizontally)."""
        return any(math.hypot(x - gx, y - gy) <= radius for gx, gy in self.ground)

    def way_back(self) -> list[tuple[float, float, float]]:
        """The flight reversed, newest point first, to the point above where it left the ground (at the
        height of the flight's first point off it); empty if it has not flown :data:`SPACING` yet."""
        f = self.flight
        if len(f) < 2:
            return []
        hx, hy, _ = f[0]
        return [*reversed(f[2:]), (hx, hy, f[1][2])]


__all__ = ["MAX_POINTS", "SPACING", "Trail"]
