"""Ground locomotion figures (paper IV-B) measured from the logs of the ground missions over seeds.

    python bench/bench_ground.py [--seeds 5] [--out DIR]

Runs missions/walk.yaml, missions/wheel_drive.yaml and missions/multimodal.yaml headless through
``mission run`` and reads each log: walking speed and total thrust while walking; wheel speed,
total thrust, maximum pitch and contact-force RMS error while driving; the real-time factor of each
mission. Prints mean ± std (min … max) over the seeds beside the paper's numbers.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import tempfile
from pathlib import Path

import numpy as np

from aerohumanoid.control.params import load_robot_params
from aerohumanoid.mission.cli import main
from aerohumanoid.mission.logs import columns as col
from aerohumanoid.mission.logs import in_state as state
from aerohumanoid.mission.logs import read_rows

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
WEIGHT = load_robot_params().weight


def run(name: str, seed: int, out: Path) -> tuple[int, dict, list[dict[str, str]]]:
    report, log = out / f"{name}-{seed}.json", out / f"{name}-{seed}.csv"
    said = io.StringIO()
    with contextlib.redirect_stdout(said), contextlib.redirect_stderr(said):
        rc = main(["run", str(MISSIONS / f"{name}.yaml"), "--seed", str(seed), "--report", str(report),
                   "--log", str(log)])
    if not report.is_file():  # the mission did not run (an invalid file, a world that cannot be built)
        last = said.getvalue().strip().splitlines()[-1:] or ["(it said nothing)"]
        raise SystemExit(f"bench_ground: {name} seed {seed}: mission run exited {rc} before running: {last[0]}")
    return rc, json.loads(report.read_text()), read_rows(log)


def walk_figures(rows: list[dict[str, str]]) -> dict[str, float]:
    w = state(rows, "walk/walk")
    t = col(w, "t")[:, 0]
    x = col(w, "x")[:, 0]
    thrust = col(w, "thrust_1", "thrust_2", "thrust_3").sum(axis=1)
    return {"walk_speed": (x[-1] - x[0]) / (t[-1] - t[0]), "walk_distance": x[-1] - x[0],
            "walk_mean_thrust": thrust.mean(), "walk_max_thrust": thrust.max()}


def drive_figures(rows: list[dict[str, str]], prefix: str = "drive") -> dict[str, float]:
    d = state(rows, prefix)
    t = col(d, "t")[:, 0]
    xy = col(d, "x", "y")
    speed = np.hypot(np.gradient(xy[:, 0], t), np.gradient(xy[:, 1], t))
    thrust = col(d, "thrust_1", "thrust_2", "thrust_3").sum(axis=1)
    err = col(d, "contact_left", "contact_right").sum(axis=1) - col(d, "contact_target")[:, 0]
    return {"wheel_max_speed": speed.max(), "wheel_mean_thrust": thrust.mean(),
            "wheel_max_pitch": np.abs(col(d, "pitch")[:, 0]).max(),
            "contact_rms_error": float(np.sqrt(np.mean(err**2)))}


PAPER = {"walk_speed": "0.003 m/s", "walk_mean_thrust": "≈15 N (of 34 N weight)", "wheel_max_speed": "0.4 m/s",
         "wheel_mean_thrust": "≈28 N", "wheel_max_pitch": "0.3 rad", "contact_rms_error": "0.80 N"}


def main_bench() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--out", type=Path, default=None, help="keep logs and reports here (default: a temp dir)")
    args = ap.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="bench_ground-"))
    out.mkdir(parents=True, exist_ok=True)
    figs: dict[str, list[float]] = {}
    outcomes: dict[str, list[str]] = {}
    for seed in range(args.seeds):
        for name in ("walk", "wheel_drive", "multimodal"):
            rc, report, rows = run(name, seed, out)
            outcomes.setdefault(name, []).append(report["outcome"])
            figs.setdefault(f"rtf_{name}", []).append(report["real_time_factor"])
            if rc != 0:
                continue
            got = walk_figures(rows) if name == "walk" else drive_figures(rows) if name == "wheel_drive" else {}
            for k, v in got.items():
                figs.setdefault(k, []).append(float(v))
    print(f"{args.seeds} seeds; logs in {out}")
    for name, oc in outcomes.items():
        print(f"  {name}: {oc.count('succeeded')}/{len(oc)} succeeded")
    print(f"{'figure':22s} {'mean':>9s} {'std':>8s} {'min':>9s} {'max':>9s}   paper")
    for k, v in figs.items():
        a = np.array(v)
        print(f"{k:22s} {a.mean():9.4f} {a.std():8.4f} {a.min():9.4f} {a.max():9.4f}   {PAPER.get(k, '')}")
    print(f"(weight {WEIGHT:.1f} N)")


if __name__ == "__main__":
    main_bench()
