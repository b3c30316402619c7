"""The ground missions end to end in PyBullet (headless), judged on what the robot physically did.

The log's own columns give pose, thrust and the heel sensors; a thin wrapper around the simulated
robot adds, for these tests only, which links really touch: the soles, the wheels, anything else on
the floor, and the barrier.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as p
import pytest
from scenario import MISSIONS, STAND_Z, WEIGHT, assert_stance_held, assert_standing, run_mission
from scenario import col as _col
from scenario import in_state as _in

import aerohumanoid.worlds as worlds
from aerohumanoid.control.clutch import cached_clutch_choice
from aerohumanoid.control.model import build_model
from aerohumanoid.control.params import load_robot_params


def wheel_clutch() -> float:
    """The wheel mode's clutch angle as the clutch design (eq. 13) chose it; computed when a test asks
    (not at import: collecting the suite, in every xdist worker, would pay for the design)."""
    return cached_clutch_choice(build_model(load_robot_params()), "wheel").chosen


PAPER_WALK_SPEED = 0.003
PAPER_WHEEL_SPEED = 0.4
PAPER_CONTACT_RMS = 0.80  # N (81.9 gf)

pytestmark = pytest.mark.scenario


class ContactProbe:
    """The simulated robot, with ground-truth contact columns added to its telemetry."""

    def __init__(self, sim: Any) -> None:
        self._sim = sim

    def __getattr__(self, name: str) -> Any:
        return getattr(self._sim, name)

    def telemetry(self) -> dict[str, Any]:
        row = self._sim.telemetry()
        sole = wheel = other = 0.0
        for link, force in self._sim.contacts():
            if link.endswith("_foot"):
                sole += force
            elif "_wheel_" in link:
                wheel += force
            else:
                other += force
        barrier = self._sim.world_objects.get("barrier")
        touch = 0.0
        if barrier is not None:
            touch = sum(c[9] for c in p.getContactPoints(bodyA=self._sim.body.id, bodyB=barrier["id"],
                                                         physicsClientId=self._sim.client))
        row.update(sole_force=sole, wheel_force=wheel, other_force=other, barrier_force=touch)
        return row


@pytest.fixture
def probe(monkeypatch: pytest.MonkeyPatch) -> None:
    real = worlds.create
    monkeypatch.setattr(worlds, "create", lambda *a, **k: ContactProbe(real(*a, **k)))


_run = run_mission


def _assert_standing(rows: list[dict[str, str]]) -> None:
    """The last second: standing on the feet (see scenario.assert_standing), the soles carrying weight."""
    assert_standing(rows, min_share=0.15)
    assert _col(rows[-100:], "sole_force").min() > 0.3 * WEIGHT


def _assert_on_wheels(rows: list[dict[str, str]]) -> None:
    """Only the wheels touch the floor, always loaded (never airborne), upright."""
    assert rows
    assert _col(rows, "sole_force").max() == 0.0
    assert _col(rows, "other_force").max() == 0.0
    assert _col(rows, "wheel_force").min() > 0.0
    heels = _col(rows, "true_contact_left", "true_contact_right")
    assert heels.sum(axis=1).min() > 0.0
    # the four wheels sit on one line: a heel's pair may unload for a moment (a roll wobble), rarely
    assert np.mean(heels.min(axis=1) > 0.0) > 0.97
    assert np.abs(_col(rows, "roll", "pitch")).max() < 0.15


def test_wheel_drive_mission(tmp_path: Path, probe: None) -> None:
    rc, report, rows = _run(MISSIONS / "wheel_drive.yaml", tmp_path, "--seed", "4")
    assert rc == 0, report
    assert [s["name"] for s in report["steps"]] == ["to_wheels", "drive", "to_feet"]
    # transform to wheels: thrust support came on before the posture changed, feet flat until then
    prep = _in(rows, "to_wheels/prepare")
    assert prep and all(r["flight_mode"] == "pose" for r in prep[10:])
    assert _col(prep, "sole_force").min() > 0.0
    # from the end of the posture change to the start of the way back: wheel mode, on the wheels only
    wheel = _in(rows, "to_wheels/settle") + _in(rows, "drive") + _in(rows, "to_feet/prepare")
    assert all(r["mode"] == "wheel" for r in wheel)
    _assert_on_wheels(wheel)
    # the wheel mode's clutch angle, as the clutch design (eq. 13) chose it
    assert np.abs(_col(wheel, "clutch") - wheel_clutch()).max() < 0.05
    drive = _in(rows, "drive")
    xy = _col(drive, "x", "y")
    assert xy[-1, 0] - xy[0, 0] == pytest.approx(2.0, abs=0.05)
    assert np.abs(xy[:, 1]).max() < 0.05
    t = _col(drive, "t")[:, 0]
    speed = np.hypot(np.gradient(xy[:, 0], t), np.gradient(xy[:, 1], t))
    assert speed.max() > PAPER_WHEEL_SPEED
    assert report["metrics"]["drive_max_speed"] == pytest.approx(speed.max(), abs=0.05)
    err = _col(drive, "contact_left", "contact_right").sum(axis=1) - _col(drive, "contact_target")[:, 0]
    rms = float(np.sqrt(np.mean(err**2)))
    assert report["metrics"]["contact_rms_error"] == pytest.approx(rms, rel=0.01)
    assert rms < PAPER_CONTACT_RMS
    assert np.abs(_col(drive, "pitch")).max() < 0.3  # the paper's robot pitched up to 0.3 rad
    _assert_standing(rows)


def test_walk_mission(tmp_path: Path, probe: None) -> None:
    rc, report, rows = _run(MISSIONS / "walk.yaml", tmp_path, "--seed", "2")
    assert rc == 0, report
    walking = _in(rows, "walk/walk")
    x = _col(walking, "x")[:, 0]
    assert x[-1] - x[0] > 0.25  # of 0.3 m: the stance foot slips a little (the heel wheels roll)
    assert np.abs(_col(walking, "y")).max() < 0.03
    feet = _col(walking, "true_contact_left", "true_contact_right")
    assert feet.sum(axis=1).min() > 0.0  # never airborne
    assert _col(walking, "sole_force").min() > 0.0  # on the soles, not the wheels alone
    assert (feet[:, 0] == 0).sum() > 50 and (feet[:, 1] == 0).sum() > 50  # each foot swung, clear of the floor
    thrust = _col(walking, "thrust_1", "thrust_2", "thrust_3").sum(axis=1)
    assert thrust.max() < WEIGHT  # helps, never lifts
    assert 0.3 * WEIGHT < thrust.mean() < 0.7 * WEIGHT
    assert np.abs(_col(walking, "roll", "pitch")).max() < 0.15
    speed = report["metrics"]["walk_speed"]
    assert speed > 10 * PAPER_WALK_SPEED
    assert report["metrics"]["mean_total_thrust"]["walk"] < WEIGHT
    _assert_standing(rows)
    assert_stance_held(rows, "walk")


def test_walking_without_thrust_falls(tmp_path: Path, probe: None) -> None:
    """The paper: "Without thrust control, the walking motion was unstable and the robot fell down."
    Ours does too: the outcome is recorded in the report and the log shows the fall continuing."""
    file = tmp_path / "walk_no_thrust.yaml"
    file.write_text(
        "mission: walk_no_thrust\nworld: flat\non_failure:\n  - wait: {seconds: 2}\n"
        "steps:\n  - walk: {distance: 0.3, step_length: 0.03, thrust: false}\n    name: walk\n    timeout: 40\n"
    )
    rc, report, rows = _run(file, tmp_path, "--seed", "2")
    assert rc == 1
    step = report["steps"][0]
    assert step["outcome"] == "failed" and step["message"].startswith("fell")
    assert all(r["flight_mode"] == "off" for r in rows)
    tilt = np.abs(_col(rows[-50:], "roll", "pitch")).max(axis=1)
    assert tilt.min() > 0.5  # lying over, not a false alarm
    (tmp_path / "outcome.json").write_text(json.dumps({"outcome": step["outcome"], "message": step["message"]}))


def test_multimodal_mission(tmp_path: Path, probe: None) -> None:
    rc, report, rows = _run(MISSIONS / "multimodal.yaml", tmp_path, "--seed", "3")
    assert rc == 0, report
    assert all(s["outcome"] == "succeeded" for s in report["steps"])
    walking = _in(rows, "walk_0/walk")
    assert _col(walking, "x")[-1, 0] - _col(walking, "x")[0, 0] > 0.08
    assert _col(walking, "true_contact_left", "true_contact_right").sum(axis=1).min() > 0.0
    wheel = _in(rows, "to_wheels/settle") + _in(rows, "drive_2")
    assert all(r["mode"] == "wheel" for r in wheel)
    _assert_on_wheels(wheel)
    drive = _in(rows, "drive_2")
    assert _col(drive, "x")[-1, 0] == pytest.approx(1.2, abs=0.05)
    # over the barrier: airborne, the robot's lowest point (feet, ~0.28 m below the CoG frame) well above it
    over = [r for r in rows if 1.7 < float(r["x"]) < 2.3]
    assert over and all(r["mode"] == "air" for r in over)
    assert _col(over, "z").min() - STAND_Z > 0.4 + 0.1
    assert _col(over, "true_contact_left", "true_contact_right").max() == 0.0
    assert _col(rows, "barrier_force").max() == 0.0
    assert _col(rows[-100:], "x").min() > 2.5  # landed beyond the barrier
    _assert_standing(rows)


def test_landing_on_the_wheels_and_standing_up(tmp_path: Path, probe: None) -> None:
    """air → wheel lands on the wheels only (contact feedback on at touchdown), then wheel → leg."""
    file = tmp_path / "wheel_landing.yaml"
    file.write_text(
        "mission: wheel_landing\nworld: flat\nsteps:\n"
        "  - transform: {to: air, height: 0.6}\n    name: takeoff\n    timeout: 20\n"
        "  - transform: {to: wheel}\n    name: land_on_wheels\n    timeout: 20\n"
        "  - drive: {distance: 0.3, speed: 0.3}\n    timeout: 15\n"
        "  - transform: {to: leg}\n    name: stand\n    timeout: 15\n"
    )
    rc, report, rows = _run(file, tmp_path, "--seed", "6")
    assert rc == 0, report
    settle = _in(rows, "land_on_wheels/settle")
    wheel = settle[20:] + _in(rows, "drive_2")  # 0.2 s after touchdown on
    assert all(r["mode"] == "wheel" for r in wheel)
    _assert_on_wheels(wheel)
    assert np.abs(_col(wheel, "clutch") - wheel_clutch()).max() < 0.05
    target = _col(wheel, "contact_target")[:, 0]
    assert np.all(target > 0)
    assert np.mean(_col(wheel, "contact_left", "contact_right").sum(axis=1)) == pytest.approx(target[0], rel=0.2)
    _assert_standing(rows)
