"""The flight missions end to end in PyBullet (headless), judged on what the robot physically did."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from aerohumanoid.mission.cli import main

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
PAPER_HOVER_RMS_POS = np.array([0.0208, 0.0262, 0.0125])
PAPER_HOVER_RMS_ATT = np.array([0.0147, 0.0278, 0.0557])

pytestmark = pytest.mark.scenario


def _run(name: str, tmp_path: Path, *extra: str) -> tuple[int, dict, list[dict[str, str]]]:
    report, log = tmp_path / f"{name}.json", tmp_path / f"{name}.csv"
    rc = main(["run", str(MISSIONS / f"{name}.yaml"), "--report", str(report), "--log", str(log), *extra])
    with open(log, newline="") as f:
        rows = list(csv.DictReader(f))
    return rc, json.loads(report.read_text()), rows


def _col(rows: list[dict[str, str]], *names: str) -> np.ndarray:
    return np.array([[float(r[n]) for n in names] for r in rows])


def _assert_standing(rows: list[dict[str, str]], weight: float) -> None:
    """The last second: rotors off, both feet carry weight, upright, at standing height."""
    last = rows[-100:]
    assert all(r["flight_mode"] == "off" for r in last)
    feet = _col(last, "true_contact_left", "true_contact_right")
    assert feet.min() > 0.2 * weight, feet.min(axis=0)
    assert feet.sum(axis=1).mean() == pytest.approx(weight, rel=0.05)
    att = _col(last, "roll", "pitch")
    assert np.abs(att).max() < 0.1
    z = _col(last, "z")
    assert np.all(np.abs(z - 0.279) < 0.01)


def test_hover_mission_beats_the_paper(tmp_path: Path) -> None:
    rc, report, rows = _run("hover", tmp_path, "--seed", "3")
    assert rc == 0, report
    assert report["outcome"] == "succeeded"
    assert [s["name"] for s in report["steps"]] == ["transform_0", "hover", "land"]
    hover = [r for r in rows if r["state"].startswith("hover") and r["state"].endswith("hover")]
    assert len(hover) >= 2990  # 30 s at 100 Hz
    pos = _col(hover, "x_des", "y_des", "z_des") - _col(hover, "x", "y", "z")
    att = _col(hover, "roll_des", "pitch_des", "yaw_des") - _col(hover, "roll", "pitch", "yaw")
    rms_pos = np.sqrt((pos**2).mean(axis=0))
    rms_att = np.sqrt((att**2).mean(axis=0))
    # the log's own errors and the report's metric agree; position beats half the paper's figures,
    # attitude the paper's (the IMU's per-run bias alone is ~3 mrad, half the paper's roll is 7 mrad)
    np.testing.assert_allclose(report["metrics"]["hover_rms_position"], rms_pos, atol=2e-4)
    np.testing.assert_allclose(report["metrics"]["hover_rms_attitude"], rms_att, atol=2e-4)
    assert np.all(rms_pos < PAPER_HOVER_RMS_POS / 2), rms_pos
    assert np.all(rms_att < PAPER_HOVER_RMS_ATT), rms_att
    # it really flew: feet off the floor at 1 m the whole hover
    assert np.all(_col(hover, "true_contact_left", "true_contact_right") == 0)
    assert np.all(np.abs(_col(hover, "z")[:, 0] - 1.0) < 0.05)
    _assert_standing(rows, weight=3.343 * 9.80665)


def test_waypoints_mission_reaches_every_corner(tmp_path: Path) -> None:
    rc, report, rows = _run("waypoints", tmp_path, "--seed", "5")
    assert rc == 0, report
    corners = {"corner_1": (1, 0, 0), "corner_2": (1, 1, 90), "corner_3": (0, 1, 180), "corner_4": (0, 0, 0)}
    for name, (x, y, yaw) in corners.items():
        at = [r for r in rows if name in r["state"] and r["state"].endswith("hover")]
        assert at, f"never hovered at {name}"
        xyz = _col(at, "x", "y", "z")
        assert np.abs(xyz - [x, y, 1.2]).max() < 0.05, (name, xyz.mean(axis=0))
        yaw_err = np.angle(np.exp(1j * (_col(at, "yaw")[:, 0] - np.radians(yaw))))
        assert np.abs(yaw_err).max() < np.radians(8), name
    _assert_standing(rows, weight=3.343 * 9.80665)
