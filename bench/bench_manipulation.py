"""The manipulation missions' figures: placement error and the plate's pitch at contact over several
marker placements, mission times and real-time factors (camera included).

    python bench/bench_manipulation.py [--jobs 2] [--seed 10] [--json out.json]

Placement error and pitch are ground truth from the simulation (the plate's adhesive face centre to
the marker centre; the face's pitch when the stall detector declared contact), not the robot's own
estimate, which the report also carries (``metrics.placement_error``).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
PLACEMENTS = [(1.5, 0.0, 1.2), (1.9, 0.3, 0.9), (1.2, -0.3, 1.5), (2.2, 0.0, 1.0), (1.6, 0.4, 1.3),
              (1.4, -0.2, 0.8)]


def run(name: str, seed: int, sets: dict[str, Any]) -> dict[str, Any]:
    from aerohumanoid.mission.compiler import compile_mission
    from aerohumanoid.mission.language import load_mission
    from aerohumanoid.mission.runner import Runner
    from aerohumanoid.perception import load_calibration
    from aerohumanoid.worlds.world import create

    mission = load_mission(MISSIONS / f"{name}.yaml", {k: str(v) for k, v in sets.items()})
    robot = create(mission.world, mission.world_params, mission.robot, seed=seed, camera=load_calibration())
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "log.csv"
        wall0 = time.perf_counter()
        result = Runner(compile_mission(mission), robot, log_path=log, console=Console(quiet=True)).run()
        wall = time.perf_counter() - wall0
        out: dict[str, Any] = {"mission": name, "seed": seed, "sets": sets, "outcome": result.outcome,
                               "robot_time": result.report["robot_time"], "wall_time": wall,
                               "real_time_factor": result.report["robot_time"] / wall,
                               "steps": {s["name"]: round(s["end"] - s["start"], 2) for s in result.report["steps"]},
                               "metrics": result.report["metrics"]}
        adhesive = robot.scene.get("adhesive")
        if adhesive is not None:
            centre, normal = adhesive.face()
            marker = np.array([sets.get("marker_x", 1.5), sets.get("marker_y", 0.0), sets.get("marker_z", 1.2)])
            out["placement_error"] = float(np.linalg.norm(centre - marker))
            out["face_angle_deg"] = math.degrees(math.acos(min(1.0, float(normal[0]))))
            with open(log, newline="") as f:
                hold = next((r for r in csv.DictReader(f) if r["state"] == "place/hold"), None)
            out["pitch_at_contact_deg"] = math.degrees(float(hold["plate_pitch"])) if hold else None
            frames = [s for s in result.report["steps"] if s["name"] == "place"]
            out["place_time"] = frames[0]["end"] - frames[0]["start"] if frames else None
    robot.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--seed", type=int, default=10, help="the first placement's seed (the next ones count up)")
    args = ap.parse_args()
    jobs = [("place_on_wall", args.seed + i, {"marker_x": x, "marker_y": y, "marker_z": z, "cruise": round(z + 0.1, 2)})
            for i, (x, y, z) in enumerate(PLACEMENTS)]
    jobs += [("transport", 1, {}), ("transport", 2, {"box_x": 0.18, "box_y": -0.02, "turn": -60, "distance": 1.5})]
    with ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(run, *zip(*jobs, strict=True)))
    c = Console()
    for r in results:
        if r["mission"] == "place_on_wall":
            s = r["sets"]
            c.print(f"place_on_wall marker ({s['marker_x']}, {s['marker_y']}, {s['marker_z']}) seed {r['seed']}: "
                    f"{r['outcome']}, placement error {r.get('placement_error', float('nan')) * 1000:.1f} mm "
                    f"(robot's own {r['metrics'].get('placement_error', float('nan')) * 1000:.1f} mm), "
                    f"pitch at contact {r.get('pitch_at_contact_deg') or float('nan'):.2f}°, face "
                    f"{r.get('face_angle_deg', float('nan')):.2f}° off the wall; mission {r['robot_time']:.1f} s "
                    f"(place {r.get('place_time') or float('nan'):.1f} s), wall {r['wall_time']:.1f} s, "
                    f"×{r['real_time_factor']:.2f}")
        else:
            c.print(f"transport {r['sets'] or 'default'} seed {r['seed']}: {r['outcome']}, mission "
                    f"{r['robot_time']:.1f} s, wall {r['wall_time']:.1f} s, ×{r['real_time_factor']:.2f}")
    ok = [r for r in results if r["mission"] == "place_on_wall" and r["outcome"] == "succeeded"]
    if ok:
        errs = np.array([r["placement_error"] for r in ok])
        pitch = np.array([abs(r["pitch_at_contact_deg"]) for r in ok])
        c.print(f"placement error over {len(ok)} placements: mean {errs.mean() * 1000:.1f} mm, "
                f"max {errs.max() * 1000:.1f} mm (paper < 150 mm); |pitch at contact| mean {pitch.mean():.2f}°, "
                f"max {pitch.max():.2f}°")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1, default=float))


if __name__ == "__main__":
    main()
