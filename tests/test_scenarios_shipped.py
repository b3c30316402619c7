"""Every shipped fault scenario (missions/*.test.yaml) runs and meets its expectations; and for each
fault kind, the fault physically happened in the run (docs/testing.md). Each scenario runs once per
session (the evidence tests reuse its result): a scenario's test and the evidence tests that read it
share one ``xdist_group``, so under pytest-xdist they run in the same worker (docs/testing.md,
"Running the suite")."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from aerohumanoid.control.params import GRAVITY, load_robot_params
from aerohumanoid.mission.scenarios import ScenarioResult, load_scenarios, run_scenario

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
FILES = sorted(MISSIONS.glob("*.test.yaml"))
CASES = [(f.name.removesuffix(".test.yaml"), s.name) for f in FILES for s in load_scenarios(f).scenarios]
PARAMS = load_robot_params()
pytestmark = pytest.mark.scenario


def group(mission: str, name: str) -> pytest.MarkDecorator:
    """The xdist group of scenario ``mission::name``: every test that reads its result."""
    return pytest.mark.xdist_group(f"scenario-{mission}-{name}")


_CURRENT_GROUP: list[str | None] = [None]


@pytest.fixture(autouse=True)
def _current_group(request: pytest.FixtureRequest):
    mark = request.node.get_closest_marker("xdist_group")
    _CURRENT_GROUP[0] = mark.args[0] if mark else None
    yield
    _CURRENT_GROUP[0] = None


def result(mission: str, name: str) -> ScenarioResult:
    """The run of scenario ``mission::name`` (once per session): only from a test in its group, so that
    a worker never runs a scenario that another worker runs too."""
    want = group(mission, name).args[0]
    assert _CURRENT_GROUP[0] == want, f"a test reading {mission}::{name} must be marked @group({mission!r}, {name!r})"
    return _result(mission, name)


@functools.cache
def _result(mission: str, name: str) -> ScenarioResult:
    sf = load_scenarios(MISSIONS / f"{mission}.test.yaml")
    (scenario,) = [s for s in sf.scenarios if s.name == name]
    return run_scenario(sf, scenario)


def evidence(r: ScenarioResult, i: int = 0) -> dict:
    f = r.faults[i]
    assert f["started"] is not None, "the fault never started"
    return f["evidence"]


def rows_between(r: ScenarioResult, t0: float, t1: float) -> list[dict]:
    return [row for row in r.rows if t0 <= row["t"] < t1]


def col(rows: list[dict], key: str) -> np.ndarray:
    return np.array([float(row[key]) for row in rows])


@pytest.mark.parametrize(("mission", "name"), [pytest.param(m, n, id=f"{m}::{n}", marks=group(m, n))
                                              for m, n in CASES])
def test_shipped_scenario(mission: str, name: str):
    r = result(mission, name)
    assert r.error is None, r.error
    assert r.passed, "; ".join(r.failures) + "\n" + r.output[-3000:]
    assert all(f["started"] is not None for f in r.faults), r.faults  # every fault acted


@group("hover", "rotor_3_weak")
def test_thrust_loss_the_rotor_made_less_than_commanded():
    r = result("hover", "rotor_3_weak")
    assert evidence(r)["thrust_made_over_commanded"] == pytest.approx(0.7, abs=0.02)
    t = r.faults[0]["started"]
    before, after = rows_between(r, t - 5, t), rows_between(r, t + 5, t + 15)
    assert np.abs(col(after, "pitch")).mean() > 3 * np.abs(col(before, "pitch")).mean()  # traded pitch for it
    assert {row["faults"] for row in after} == {"thrust_loss"}


@group("multimodal", "rotor_2_weak_over_barrier")
def test_thrust_loss_over_the_barrier_the_rotor_made_less_than_commanded():
    assert evidence(result("multimodal", "rotor_2_weak_over_barrier"))["thrust_made_over_commanded"] \
        == pytest.approx(0.75, abs=0.02)


@group("hover", "side_gust")
def test_gust_pushed_the_robot_along_the_force():
    r = result("hover", "side_gust")
    assert evidence(r)["impulse"] == pytest.approx([3.0, 0.0, 0.0], abs=0.02)
    t = r.faults[0]["started"]
    x = col(rows_between(r, t, t + 1), "x") - col(rows_between(r, t - 1, t), "x").mean()  # while it blew
    assert x.max() > 0.03 and x.min() > -0.005  # pushed +x, not -x


@group("waypoints", "downdraft_at_takeoff")
def test_downdraft_pushed_the_robot_below_its_takeoff_height():
    r = result("waypoints", "downdraft_at_takeoff")
    t = r.faults[0]["started"]
    assert col(rows_between(r, t + 2, t + 8), "z").max() < 1.2 - 0.1  # never reached the 1.2 m takeoff height


@group("walk", "updraft_at_spin_up")
def test_updraft_lifted_the_feet_off_the_floor():
    r = result("walk", "updraft_at_spin_up")
    t = r.faults[0]["started"]
    feet = col(rows_between(r, t, t + 0.25), "true_contact_left") + col(rows_between(r, t, t + 0.25),
                                                                      "true_contact_right")
    assert feet.min() < 0.5


@group("hover", "mocap_jump")
def test_mocap_jump_the_reading_jumped_and_the_robot_moved_the_other_way():
    r = result("hover", "mocap_jump")
    assert evidence(r)["reading_minus_truth"] == pytest.approx([0.2, 0.0, 0.0], abs=0.01)
    t = r.faults[0]["started"]
    hover = [row for row in rows_between(r, t + 5, t + 20) if row["state"] == "hover/hover"]
    assert col(hover, "x").mean() == pytest.approx(-0.2, abs=0.02)  # the true position, not the reading


@group("wheel_drive", "mocap_jump")
def test_mocap_jump_while_driving_the_robot_stopped_short_in_truth():
    wd = result("wheel_drive", "mocap_jump")
    assert wd.final["x"] == pytest.approx(2.0 - 0.3, abs=0.05)  # stopped 0.3 m short in truth


@group("waypoints", "mocap_dropout")
def test_mocap_dropout_the_reading_stood_still():
    r = result("waypoints", "mocap_dropout")
    e = evidence(r)
    assert e["stale_ticks"] == 50  # 0.5 s at 100 Hz
    assert e["max_reading_error"] > 0.05  # the robot flew on at ~0.4 m/s while the reading stood still


@group("waypoints", "imu_roll_bias")
def test_imu_bias_the_estimate_stepped_and_the_robot_tilted_the_other_way():
    r = result("waypoints", "imu_roll_bias")
    assert evidence(r)["attitude_reading_minus_truth"] == pytest.approx([0.05, 0.0, 0.0], abs=0.005)
    hover = [row for row in r.rows if row["state"].startswith("square/") and row["state"].endswith("/hover")]
    assert col(hover, "roll").mean() == pytest.approx(-0.05, abs=0.01)


@group("waypoints", "heavy_payload")
def test_payload_mass_the_rotors_carried_the_extra_kilogram():
    r = result("waypoints", "heavy_payload")
    before, after = evidence(r)["flight_unit_mass"]
    assert after - before == pytest.approx(1.0)
    fly = r.report["metrics"]["mean_total_thrust"]["fly"]
    assert fly == pytest.approx((PARAMS.mass + 1.0) * GRAVITY, rel=0.03)


@group("walk", "limp_left_elbow")
def test_limp_joint_hung_away_from_its_command():
    e = evidence(result("walk", "limp_left_elbow"))
    assert e["max_off_command"] > 0.1


@group("wheel_drive", "clutch_jammed")
def test_stalled_joint_stayed_where_it_jammed():
    e = evidence(result("wheel_drive", "clutch_jammed"))  # the clutch
    assert e["final_angle"] == pytest.approx(e["held_angle"], abs=0.01)
    assert e["max_off_command"] > 0.1  # commanded towards the wheel angle, it did not move
    r = result("wheel_drive", "clutch_jammed")
    assert np.ptp(col(r.rows, "clutch")) < 0.02


@group("transport", "right_shoulder_stalled")
def test_stalled_shoulder_stayed_where_it_jammed():
    e = evidence(result("transport", "right_shoulder_stalled"))
    assert e["final_angle"] == pytest.approx(e["held_angle"], abs=0.01) and e["max_off_command"] > 0.1


@group("place_on_wall", "marker_moved")
def test_moved_marker_the_plate_went_where_the_marker_is():
    r = result("place_on_wall", "marker_moved")
    (moved,) = evidence(r)["marker_positions"]
    assert np.subtract(moved["to"], moved["from"]) == pytest.approx([0.0, 0.3, 0.0])
    last = r.rows[-1]
    assert last["plate_y"] == pytest.approx(moved["to"][1], abs=0.03)
    assert last["plate_z"] == pytest.approx(moved["to"][2], abs=0.03)


@group("place_on_wall", "marker_occluded")
def test_occluded_marker_the_camera_saw_nothing():
    e = evidence(result("place_on_wall", "marker_occluded"))
    assert e["covers"] == 1 and e["frames_while_covered"] > 10


@group("place_on_wall", "camera_blackout")
def test_camera_blackout_the_camera_saw_nothing():
    e = evidence(result("place_on_wall", "camera_blackout"))
    assert e["black_frames"] > 10


@group("place_on_wall", "adhesive_weak")
def test_weak_adhesive_the_plate_bonded_then_fell_to_the_floor():
    r = result("place_on_wall", "adhesive_weak")
    e = evidence(r)
    start, end = e["plate_height"]
    assert e["bonded"] and start > 1.0 and end < 0.1  # pressed on face-first, it bonded, and did not hold
    held = [row for row in r.rows if row["state"].startswith("place/hold")]
    assert held and min(float(row["plate_z"]) for row in held) > 1.1  # it fell after the release, not before
    assert float(r.rows[-1]["plate_z"]) < 0.1
