"""The flight missions end to end in PyBullet (headless), judged on what the robot physically did."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scenario import MISSIONS, assert_stance_held, assert_standing, col, run_mission

PAPER_HOVER_RMS_POS = np.array([0.0208, 0.0262, 0.0125])
PAPER_HOVER_RMS_ATT = np.array([0.0147, 0.0278, 0.0557])

pytestmark = pytest.mark.scenario


def _run(name: str, tmp_path: Path, *extra: str) -> tuple[int, dict, list[dict[str, str]]]:
    return run_mission(MISSIONS / f"{name}.yaml", tmp_path, *extra)


def test_hover_mission_beats_the_paper(tmp_path: Path) -> None:
    rc, report, rows = _run("hover", tmp_path, "--seed", "3")
    assert rc == 0, report
    assert report["outcome"] == "succeeded"
    assert [s["name"] for s in report["steps"]] == ["transform_0", "hover", "land"]
    hover = [r for r in rows if r["state"].startswith("hover") and r["state"].endswith("hover")]
    assert len(hover) >= 2990  # 30 s at 100 Hz
    pos = col(hover, "x_des", "y_des", "z_des") - col(hover, "x", "y", "z")
    att = col(hover, "roll_des", "pitch_des", "yaw_des") - col(hover, "roll", "pitch", "yaw")
    rms_pos = np.sqrt((pos**2).mean(axis=0))
    rms_att = np.sqrt((att**2).mean(axis=0))
    # the log's own errors and the report's metric agree; position beats half the paper's figures,
    # attitude the paper's (the IMU's per-run bias alone is ~3 mrad, half the paper's roll is 7 mrad)
    np.testing.assert_allclose(report["metrics"]["hover_rms_position"], rms_pos, atol=2e-4)
    np.testing.assert_allclose(report["metrics"]["hover_rms_attitude"], rms_att, atol=2e-4)
    assert np.all(rms_pos < PAPER_HOVER_RMS_POS / 2), rms_pos
    assert np.all(rms_att < PAPER_HOVER_RMS_ATT), rms_att
    # it really flew: feet off the floor at 1 m the whole hover
    assert np.all(col(hover, "true_contact_left", "true_contact_right") == 0)
    assert np.all(np.abs(col(hover, "z")[:, 0] - 1.0) < 0.05)
    assert_standing(rows, min_share=0.2)
    assert_stance_held(rows, "land")


def test_waypoints_mission_reaches_every_corner(tmp_path: Path) -> None:
    rc, report, rows = _run("waypoints", tmp_path, "--seed", "5")
    assert rc == 0, report
    corners = {"corner_1": (1, 0, 0), "corner_2": (1, 1, 90), "corner_3": (0, 1, 180), "corner_4": (0, 0, 0)}
    for name, (x, y, yaw) in corners.items():
        at = [r for r in rows if name in r["state"] and r["state"].endswith("hover")]
        assert at, f"never hovered at {name}"
        xyz = col(at, "x", "y", "z")
        assert np.abs(xyz - [x, y, 1.2]).max() < 0.05, (name, xyz.mean(axis=0))
        yaw_err = np.angle(np.exp(1j * (col(at, "yaw")[:, 0] - np.radians(yaw))))
        assert np.abs(yaw_err).max() < np.radians(8), name
    assert_standing(rows, min_share=0.2)
