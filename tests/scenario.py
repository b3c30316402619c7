"""Helpers for the end-to-end mission tests: run a mission through the CLI and read its log."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from aerohumanoid.control.model import build_model
from aerohumanoid.control.params import load_robot_params
from aerohumanoid.mission.cli import main
from aerohumanoid.mission.logs import Rows, in_state, read_rows
from aerohumanoid.mission.logs import columns as col

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
_PARAMS = load_robot_params()
_MODEL = build_model(_PARAMS)
WEIGHT = _PARAMS.weight
"""N, the robot's weight without payload."""
STAND_Z = float(-_MODEL.sole_corners(_MODEL.postures["leg"])[:, 2].min())
"""m, the CoG frame's height when standing level on the feet (from the model)."""

__all__ = ["MISSIONS", "STAND_Z", "WEIGHT", "assert_stance_held", "assert_standing", "col", "in_state",
           "run_mission"]


def run_mission(file: Path, tmp_path: Path, *extra: str) -> tuple[int, dict, Rows]:
    """(exit code, report, log rows) of ``mission run FILE`` with the log and report in tmp_path."""
    report, log = tmp_path / f"{file.stem}.json", tmp_path / f"{file.stem}.csv"
    rc = main(["run", str(file), "--report", str(report), "--log", str(log), *extra])
    return rc, json.loads(report.read_text()), read_rows(log)


def assert_standing(rows: Rows, weight: float = WEIGHT, min_share: float = 0.15, weight_tol: float = 0.05,
                    z_tol: float = 0.01) -> None:
    """The last second: rotors off, each foot carries at least ``min_share`` of ``weight`` (N) and both
    together all of it (within ``weight_tol``), upright, within ``z_tol`` m of standing height."""
    last = rows[-100:]
    assert all(r["flight_mode"] == "off" for r in last)
    feet = col(last, "true_contact_left", "true_contact_right")
    assert feet.min() > min_share * weight, feet.min(axis=0)
    assert feet.sum(axis=1).mean() == pytest.approx(weight, rel=weight_tol)
    assert np.abs(col(last, "roll", "pitch")).max() < 0.1
    assert np.all(np.abs(col(last, "z") - STAND_Z) < z_tol)


def assert_stance_held(rows: Rows, step: str, weight: float = WEIGHT) -> None:
    """The step ``step`` (a state path: it and the states inside it) ended on a stance that held tick after
    tick, not on one good tick: at least STAND_CHECK + STAND_HOLD s after its rotors stopped (or after it
    began, with them off already), and over its last STAND_HOLD s the heel sensors read each foot
    carrying STANDING_SHARE of the weight on every tick (behaviors/transform_common.py, HeldJudge)."""
    from aerohumanoid.behaviors.contact import STANDING_SHARE
    from aerohumanoid.behaviors.transform_common import STAND_CHECK, STAND_HOLD

    mine = [r for r in rows if r["state"] == step or r["state"].startswith(step + "/")]
    assert mine, f"no tick in {step}"
    t = col(mine, "t")[:, 0]
    off = next(i for i, r in enumerate(mine) if r["flight_mode"] == "off")
    assert t[-1] - t[off] >= STAND_CHECK + STAND_HOLD - 0.015, (t[off], t[-1])
    last = [r for r, ti in zip(mine, t, strict=True) if ti > t[-1] - STAND_HOLD + 0.005]
    assert col(last, "contact_left", "contact_right").min() >= STANDING_SHARE * weight
