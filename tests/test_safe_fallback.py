"""The fallback when its first way fails: a robot driven into the plate's stand loses wheel contact,
standing on the feet from the wheels cannot start (the heel sensors flicker between 0 and ~1 N), and
``safe_stop`` must still end with the robot on its feet and the rotors off — never with thrust
commanded. End to end in PyBullet, judged on what the robot physically did."""

from __future__ import annotations

from pathlib import Path

import pytest
from scenario import WEIGHT, assert_standing, col, run_mission

from aerohumanoid.behaviors import safe, transform_wheel
from aerohumanoid.behaviors.base import Outcome

pytestmark = pytest.mark.scenario

INTO_THE_STAND = """\
mission: into_the_stand
world: wall
steps:
  - pick: {object: plate}
    timeout: 30
  - transform: {to: wheel}
    timeout: 20
  - drive: {distance: 0.5}
    timeout: 30
"""


def _run(tmp_path: Path) -> tuple[dict, list[dict[str, str]]]:
    file = tmp_path / "into_the_stand.yaml"
    file.write_text(INTO_THE_STAND)
    rc, report, rows = run_mission(file, tmp_path)
    assert rc == 1 and report["outcome"] == "failed"
    steps = {s["name"]: s for s in report["steps"]}
    assert steps["drive_2"]["outcome"] == "failed"
    assert "lost wheel contact" in steps["drive_2"]["message"]  # the right failure
    return report, rows


def _assert_safe(report: dict, rows: list[dict[str, str]]) -> None:
    """Ended on the feet, upright, rotors off and no thrust left, still holding the plate."""
    safe_stop = next(s for s in report["steps"] if s["name"] == "fallback/safe_stop")
    assert safe_stop["outcome"] == "succeeded", safe_stop["message"]
    assert_standing(rows, WEIGHT, min_share=0.15, weight_tol=0.1, z_tol=0.015)
    assert col(rows[-50:], "thrust_1", "thrust_2", "thrust_3").max() < 1e-3  # N: the rotors have spun down
    assert rows[-1]["holding"] == "plate"


def test_fallback_after_losing_wheel_contact_ends_standing_with_rotors_off(tmp_path: Path) -> None:
    """The mission as reported. Whether the first way to the feet starts depends on a single reading of
    the flickering heel sensors; if it does not, the fallback waits out the flicker (or goes on up the
    ladder). Either way it must end the same: on the feet, rotors off."""
    report, rows = _run(tmp_path)
    _assert_safe(report, rows)


def test_fallback_stands_up_and_lands_when_contact_never_settles(tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """With no wheel contact to be had (the heel readings that wheel → leg and the wait go by are made
    unreachable), it flies clear, takes the leg posture in the air and lands on the feet."""
    monkeypatch.setattr(transform_wheel, "LIFTOFF_FORCE", 1e9)
    monkeypatch.setattr(safe, "CONTACT_STEADY", 1e9)
    report, rows = _run(tmp_path)
    message = next(s for s in report["steps"] if s["name"] == "fallback/safe_stop")["message"]
    assert "not on the ground" in message and "no steady wheel contact" in message
    states = [r["state"] for r in rows]
    order = [s for i, s in enumerate(states) if s.startswith("fallback/safe_stop/") and s != states[i - 1]]
    ladder = ("wait_contact", "stand_up", "land", "touchdown", "settle")
    assert order[-5:] == [f"fallback/safe_stop/{p}" for p in ladder]
    flying = [r for r in rows if r["state"] == "fallback/safe_stop/stand_up"]
    assert max(float(r["z"]) for r in flying) > float(flying[0]["z"]) + 0.03  # it rose clear of the stand
    _assert_safe(report, rows)


OVER_THE_BARRIER = """\
mission: over_the_barrier
world: barrier
world_params: {position: [1.0, 0.0], height: 0.4}
steps:
  - transform: {to: air, height: 0.9}
    timeout: 20
  - fly: {to: [1.0, 0.0, 0.9], speed: 0.4}
    timeout: 20
  - wait: {seconds: 5.0}
    timeout: 0.5
"""


def test_a_failure_above_the_barrier_flies_back_the_way_it_came_and_lands_where_it_took_off(tmp_path: Path) -> None:
    """A step fails with the robot 0.5 m above a 0.4 m barrier 0.1 m thick, ground it never stood on. The
    fallback must not land there (it came down on the barrier's top and stopped its rotors perched on
    it): it flies back along its path and lands on the feet where it took off."""
    file = tmp_path / "over_the_barrier.yaml"
    file.write_text(OVER_THE_BARRIER)
    rc, report, rows = run_mission(file, tmp_path)
    assert rc == 1 and report["steps"][2]["outcome"] == "timeout"
    safe_stop = next(s for s in report["steps"] if s["name"] == "fallback/safe_stop")
    assert safe_stop["outcome"] == "succeeded", safe_stop["message"]
    back = [r for r in rows if r["state"] == "fallback/safe_stop/return"]
    assert float(back[0]["x"]) > 0.95  # it failed above the barrier
    over = [r for r in back if 0.8 < float(r["x"]) < 1.2]  # the way back stays at the height it came by
    assert min(float(r["z"]) for r in over) > 0.85
    landing = rows[rows.index(back[-1]) + 1:]
    assert max(abs(float(r["x"])) for r in landing) < 0.1  # landed where it took off, not on the barrier
    assert_standing(rows, WEIGHT, min_share=0.15, weight_tol=0.1, z_tol=0.015)
    assert col(rows[-50:], "thrust_1", "thrust_2", "thrust_3").max() < 1e-3


def test_a_change_onto_the_feet_is_done_only_once_the_stance_has_held_tick_after_tick() -> None:
    """One good tick amid rocking is not standing: the stance must hold STAND_HOLD s on end."""
    from aerohumanoid.behaviors.transform_common import CHECK_WINDOW, STAND_HOLD
    from aerohumanoid.behaviors.transform_wheel import WheelToLeg

    b = WheelToLeg(WheelToLeg.Args(to="leg"))
    b._good_since = None
    dt, bad = 0.01, {0.05, 0.3, 0.55}  # s of the check: ticks where a foot is unloaded
    outcome, t = None, 0.0
    while outcome is None:
        t = round(t + dt, 6)
        b.phase_elapsed = t
        outcome = b.judge(None, 0.0, lambda _ctx: "rocking" if t in bad else None, "not standing",  # noqa: B023
                          hold=STAND_HOLD)
    assert outcome is Outcome.SUCCEEDED and t == pytest.approx(0.55 + dt + STAND_HOLD)
    b._good_since, t, outcome = None, 0.0, None
    while outcome is None:  # never holding long enough: failed at the window's end, saying so
        t = round(t + dt, 6)
        b.phase_elapsed = t
        outcome = b.judge(None, 0.0, lambda _ctx: "rocking" if round(t * 100) % 50 == 0 else None,  # noqa: B023
                          "not standing", hold=STAND_HOLD)
    assert outcome is Outcome.FAILED and t > CHECK_WINDOW
