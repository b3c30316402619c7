"""Real-time factor of every mission, headless on one core, with its outcome and hover figures.

    python bench/bench_missions.py [missions/NAME.yaml ...] [--seeds N] [--contact-rate-always]
    python bench/bench_missions.py missions/transport.yaml --baseline REV [--rounds 3]
    python bench/bench_missions.py --record [--baseline REV]    # with the MCAP record, as mission run writes it

Runs each mission through the same runner as ``mission run`` (PyBullet p.DIRECT, camera on) and
prints robot time, wall time, real-time factor and the report's hover metrics; then the start-up
(``Runner.run`` to the first tick: the behaviours' setup), the CPU time of the process over the
run (``time.process_time``: a loaded machine inflates it less than wall time) and the real-time
factor of the ticks alone in CPU time. The machine's load average is printed first and last.

``--baseline REV`` compares with git revision REV in the same run: each round runs every mission once
on REV's tree and once on this one, each in a process of its own (REV unpacked as bench/bench_startup.py
does it, and this working tree copied likewise, each first on PYTHONPATH), the order flipped from
round to round, and prints each run, then the medians and their ratio. On a shared machine only such
a comparison says what a change did: the machine's own speed drifts by more than most changes.

``--record`` adds the MCAP record that ``mission run`` writes (each tree's own ``build_observers``:
this tree's record is a process of its own, docs/recording.md), into a temporary folder. The wall
time then takes in the wait at the end for the file; the CPU figures are this process's alone.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.console import Console

from aerohumanoid.mission import Runner, compile_mission, load_mission
from aerohumanoid.perception import load_calibration
from aerohumanoid.worlds import create

ROOT = Path(__file__).resolve().parents[1]


def run_once(path: Path, seed: int, contact_rate_always: bool = False, record: bool = False) -> dict:
    compiled = compile_mission(load_mission(path))
    m = compiled.mission
    backend = create(m.world, m.world_params, m.robot, seed, False, camera=load_calibration())
    if contact_rate_always:
        backend.air_substeps = backend.wheel_substeps = backend.substeps
    first: list[float] = []

    class FirstTick:
        def on_start(self, runner: object) -> None:
            first.extend((time.perf_counter(), time.process_time()))

    with tempfile.TemporaryDirectory() as tmp:
        t0, c0 = time.perf_counter(), time.process_time()
        observers: list[object] = [FirstTick()]
        if record:  # the record mission run writes, as this tree writes it
            from aerohumanoid.mission.record_options import build_observers

            opts = argparse.Namespace(no_record=False, record=None, no_images=False, live=False, live_port=0)
            recorders, problem = build_observers(opts, Path(tmp) / "log.csv")
            if problem:
                raise RuntimeError(problem)
            observers += recorders
        result = Runner(compiled, backend, log_path=Path(tmp) / "log.csv", report_path=Path(tmp) / "r.json",
                        console=Console(file=io.StringIO()), observers=observers).run()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    backend.close()
    r = result.report
    startup, startup_cpu = (first[0] - t0, first[1] - c0) if first else (wall, cpu)
    return {"outcome": result.outcome, "robot_time": r["robot_time"], "wall": wall, "cpu": cpu,
            "startup": startup, "ticks_cpu": cpu - startup_cpu, "metrics": r["metrics"]}


def _child(path: Path, seed: int, tree: Path | None, record: bool = False) -> dict:
    """:func:`run_once` in a process of its own, on ``tree``'s package (None: this tree's)."""
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(tree), *filter(None, [env.get("PYTHONPATH")])])
    r = subprocess.run([sys.executable, __file__, str(path), "--json", "--seed", str(seed),
                        *(["--record"] if record else [])], env=env, capture_output=True, text=True)
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
    if r.returncode or not lines:
        raise RuntimeError(f"{path.stem} on {'the baseline' if tree else 'this tree'}: exit {r.returncode}: "
                           + (r.stderr.strip().splitlines() or ["no output"])[-1])
    return json.loads(lines[-1])


def snapshot(where: Path) -> Path:
    """This working tree's files (tracked, and untracked but not ignored) copied into ``where``, so that
    this tree runs from a plain folder first on PYTHONPATH as the baseline does. Run from the editable
    install instead, each run took ~30 ms more CPU time than the same commit unpacked (in another
    thread, not in wall time), which read as a 3 % slower tick."""
    out = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-co", "--exclude-standard", "-z"], check=True,
                         capture_output=True).stdout.decode()
    for name in filter(None, out.split("\0")):
        src = ROOT / name
        if src.is_file():
            (where / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, where / name)
    return where


def compare(paths: list[Path], baseline: str, rounds: int, record: bool = False) -> None:
    """Each round, every mission on ``baseline``'s tree and on this one, order flipped each round."""
    from bench_startup import shim, unpack

    with tempfile.TemporaryDirectory(prefix="bench-missions-") as d:
        tree = shim(unpack(baseline, Path(d) / "tree"), Path(d) / "shim")
        this = shim(snapshot(Path(d) / "this"), Path(d) / "this-shim")
        print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; baseline {baseline}")
        print(f"{'mission':16} {'round':>5} {'tree':10} {'outcome':10} {'RTF':>6} {'tick RTF':>8}")
        got: dict[tuple[str, str], list[tuple[float, float]]] = {}
        for k in range(rounds):
            for path in paths:
                order = [("baseline", tree), ("this tree", this)]
                for name, where in order if k % 2 == 0 else order[::-1]:
                    res = _child(path, 0, where, record)
                    rtf = res["robot_time"] / res["wall"]
                    tick = res["robot_time"] / res["ticks_cpu"] if res["ticks_cpu"] > 0 else float("nan")
                    got.setdefault((path.stem, name), []).append((rtf, tick))
                    print(f"{path.stem:16} {k + 1:>5} {name:10} {res['outcome']:10} {rtf:6.2f} {tick:8.2f}", flush=True)
        for label, of in (("medians", statistics.median), ("best", max)):  # a busy machine only slows a run
            print(f"\n{label} of {rounds} rounds: RTF (wall, with setup) / tick RTF (CPU time)")
            for path in paths:
                (b_rtf, b_tick), (n_rtf, n_tick) = ([of(x[i] for x in got[path.stem, n]) for i in (0, 1)]
                                                    for n in ("baseline", "this tree"))
                print(f"{path.stem:16} baseline {b_rtf:6.2f} / {b_tick:6.2f}   this tree {n_rtf:6.2f} / {n_tick:6.2f}"
                      f"   ratio {n_rtf / b_rtf:5.3f} / {n_tick / b_tick:5.3f}")
        print(f"load average {os.getloadavg()[0]:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("missions", nargs="*", type=Path)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--contact-rate-always", action="store_true",
                    help="step physics at the contact rate in free flight and on the wheels too (to compare)")
    ap.add_argument("--baseline", metavar="REV", help="compare with this git revision, run by run (see above)")
    ap.add_argument("--rounds", type=int, default=3, help="rounds of the comparison (default 3)")
    ap.add_argument("--record", action="store_true", help="with the MCAP record mission run writes (see above)")
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)  # one run, as JSON (compare's child)
    ap.add_argument("--seed", type=int, default=0, help=argparse.SUPPRESS)
    args = ap.parse_args()
    paths = args.missions or sorted(p for p in (ROOT / "missions").glob("*.yaml") if not p.name.endswith(".test.yaml"))
    if args.json:
        res = run_once(paths[0], args.seed, args.contact_rate_always, args.record)
        res["outcome"] = str(getattr(res["outcome"], "value", res["outcome"]))
        print(json.dumps({k: v for k, v in res.items() if k != "metrics"}))
        return
    if args.baseline:
        compare(paths, args.baseline, args.rounds, args.record)
        return
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    print(f"{'mission':16} {'seed':>4} {'outcome':10} {'robot s':>8} {'wall s':>7} {'RTF':>6} {'start s':>7} "
          f"{'CPU s':>6} {'tick RTF':>8}  hover RMS pos [m] / att [rad]")
    for path in paths:
        rtfs = []
        for seed in range(args.seeds):
            try:
                res = run_once(path, seed, args.contact_rate_always, args.record)
            except Exception as e:  # a mission that cannot run yet is reported, not fatal to the bench
                print(f"{path.stem:16} {seed:>4} cannot run: {type(e).__name__}: {e}")
                break
            rtf = res["robot_time"] / res["wall"]
            rtfs.append(rtf)
            m = res["metrics"]
            hover = ""
            if "hover_rms_position" in m:
                hover = (f"{np.round(m['hover_rms_position'], 4).tolist()} / "
                         f"{np.round(m['hover_rms_attitude'], 4).tolist()}")
            tick_rtf = res["robot_time"] / res["ticks_cpu"] if res["ticks_cpu"] > 0 else float("nan")
            print(f"{path.stem:16} {seed:>4} {res['outcome']:10} {res['robot_time']:8.1f} {res['wall']:7.2f} "
                  f"{rtf:6.1f} {res['startup']:7.2f} {res['cpu']:6.2f} {tick_rtf:8.1f}  {hover}")
        if len(rtfs) > 1:
            print(f"{path.stem:16}      mean RTF {np.mean(rtfs):.1f}")
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
