"""The trail the fallback reads (behaviors/trail.py): the ground stood on, the way flown since."""

from __future__ import annotations

import pytest

from aerohumanoid.behaviors import trail
from aerohumanoid.behaviors.trail import SPACING, Trail
from aerohumanoid.control.types import Mode


def test_the_ground_track_keeps_a_point_per_spacing_and_the_flight_starts_where_it_left_the_ground():
    t = Trail()
    for i in range(101):  # walks 1 m along x in 1 cm ticks
        t.add(Mode.LEG, (0.01 * i, 0.0, 0.28))
    assert len(t.ground) == pytest.approx(1.0 / SPACING + 1, abs=1)
    assert t.flight == [] and t.way_back() == []
    for i in range(1, 61):  # rises 0.6 m, then flies 0.5 m along y
        t.add(Mode.AIR, (1.0, 0.0, 0.28 + 0.01 * i))
    for i in range(1, 51):
        t.add(Mode.AIR, (1.0, 0.01 * i, 0.88))
    assert t.flight[0] == (1.0, 0.0, 0.28)  # the last ground position
    back = t.way_back()
    assert back[0] == t.flight[-1] and back[-1] == (1.0, 0.0, t.flight[1][2])  # above where it left the ground
    assert all(z > 0.28 for _, _, z in back)
    assert t.stood_near(1.0, 0.05, 0.1) and not t.stood_near(1.0, 0.5, 0.1)
    t.add(Mode.LEG, (1.0, 0.5, 0.28))  # landed: a new ground point, no flight to go back along
    assert t.flight == [] and t.way_back() == [] and t.stood_near(1.0, 0.5, 0.01)


def test_a_long_trail_is_thinned_not_grown(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setattr(trail, "MAX_POINTS", 50)
    t = Trail()
    for i in range(200):
        t.add(Mode.WHEEL, (0.1 * i, 0.0, 0.3))
    assert len(t.ground) <= 50 and t.ground[-1] == (0.1 * 199, 0.0)  # the newest kept
    for i in range(1, 200):
        t.add(Mode.AIR, (19.9, 0.1 * i, 1.0))
    assert len(t.flight) <= 51 and t.flight[0] == (0.1 * 199, 0.0, 0.3)  # where it left the ground kept
