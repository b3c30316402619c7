"""What the MCAP record costs: file size per minute of mission, with and without camera images, and
the run-time overhead of recording (real-time factor with and without the recorder).

    python bench/bench_record.py [--repeats N]

Hover (missions/hover.yaml) is run alternately without the recorder, with the record written by a
process of its own (RecordProcess, what ``mission run`` does) and with it written in the run's own
process (McapRecorder, what ``--live`` does), ``--repeats`` times each, the CSV log on in all;
place_on_wall (the mission that takes stereo pairs) is run with the record's process, with and then
without images. Sizes are MB (10^6 bytes) per minute of robot time.

Real-time factors are given on the wall clock (with the wait at the end for the record's process to
finish the file) and on CPU time (robot s per CPU s: every thread of this process and the record's
process): on a shared machine the wall clock measures the neighbours too. "in the observer" is the
run's thread's CPU time inside the recorder's calls.
"""

from __future__ import annotations

import argparse
import io
import resource
import statistics
import tempfile
import time
from pathlib import Path

from rich.console import Console

from aerohumanoid.mission import Runner, compile_mission, load_mission
from aerohumanoid.mission.record import McapRecorder
from aerohumanoid.mission.record_process import RecordProcess
from aerohumanoid.perception import load_calibration
from aerohumanoid.worlds import create

ROOT = Path(__file__).resolve().parents[1]


class Timed:
    """Forwards the observer calls, adding up the main thread's CPU time spent in them."""

    def __init__(self, inner: McapRecorder) -> None:
        self.inner, self.cpu = inner, 0.0

    def __getattr__(self, name: str):
        fn = getattr(self.inner, name)

        def call(*args):
            t = time.thread_time()
            try:
                return fn(*args)
            finally:
                self.cpu += time.thread_time() - t

        return call


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_once(path: Path, tmp: Path, record: str | None, images: bool = True, own_process: bool = True) -> dict:
    """One run; ``record``: MCAP file name in ``tmp`` (None: no recorder), written by a process of its own
    as ``mission run`` does (RecordProcess) or in this one (McapRecorder). Wall and CPU time take in the
    wait at the end for the record's process, and the CPU time its process used."""
    compiled = compile_mission(load_mission(path))
    m = compiled.mission
    backend = create(m.world, m.world_params, m.robot, 0, False, camera=load_calibration())
    t0, c0, k0 = time.perf_counter(), time.process_time(), _children_cpu()
    recorder = (RecordProcess if own_process else McapRecorder)(tmp / record, images=images) if record else None
    timed = Timed(recorder) if recorder else None
    result = Runner(compiled, backend, log_path=tmp / "log.csv", console=Console(file=io.StringIO()),
                    observers=[timed] if timed else []).run()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0 + _children_cpu() - k0
    backend.close()
    robot = result.report["robot_time"]
    out = {"outcome": result.outcome, "robot": robot, "wall": wall, "cpu": cpu, "rtf": robot / wall,
           "rtf_cpu": robot / cpu, "ticks": round(robot / m.robot.control.dt)}
    if timed is not None:
        out["bytes"] = (tmp / record).stat().st_size
        out["counts"] = dict(timed.inner.counts)
        out["observer_cpu"] = timed.cpu
    return out


def _runs(values: list[float]) -> str:
    return f"×{statistics.median(values):.2f} (runs: " + ", ".join(f"{v:.2f}" for v in values) + ")"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="hover runs without and with the recorder (each)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        hover = ROOT / "missions" / "hover.yaml"
        plain, recorded, here = [], [], []
        for _ in range(args.repeats):  # alternate, so drift in the machine's speed hits all alike
            plain.append(run_once(hover, tmp, None))
            recorded.append(run_once(hover, tmp, "hover.mcap"))
            here.append(run_once(hover, tmp, "here.mcap", own_process=False))
        ticks = plain[0]["ticks"]
        print(f"hover ({plain[0]['robot']:.1f} s robot, {ticks} ticks), {args.repeats} runs each, median; the "
              "record's own process (as mission run writes it) and, for comparison, one in the run's process:")
        for clock, key, rtf in (("wall clock", "wall", "rtf"), ("CPU time", "cpu", "rtf_cpu")):
            a = statistics.median(r[key] for r in plain)
            print(f"  {clock:10}  real-time factor without recorder        {_runs([r[rtf] for r in plain])}")
            for name, runs in (("own process", recorded), ("run's process", here)):
                b = statistics.median(r[key] for r in runs)
                print(f"  {clock:10}  real-time factor, record in {name:13} {_runs([r[rtf] for r in runs])}: "
                      f"{100 * (b / a - 1):+.1f} %, {1e6 * (b - a) / ticks:.0f} µs per control tick")
        for name, runs in (("own process", recorded), ("run's process", here)):
            inside = statistics.median(r["observer_cpu"] for r in runs)
            print(f"  in the observer, record in {name}: {1e6 * inside / ticks:.0f} µs CPU per control tick "
                  "(the run's thread)")
        h = recorded[-1]
        per_min = h["bytes"] / 1e6 / (h["robot"] / 60)
        print(f"  MCAP: {h['bytes'] / 1e6:.2f} MB = {per_min:.2f} MB per minute (no images: hover takes none)")
        print("  messages: " + ", ".join(f"{k} {v}" for k, v in sorted(h["counts"].items())))
        wall = ROOT / "missions" / "place_on_wall.yaml"
        for images in (True, False):
            r = run_once(wall, tmp, "wall.mcap", images=images)
            per_min = r["bytes"] / 1e6 / (r["robot"] / 60)
            frames = r["counts"].get("/camera/left/image", 0)
            print(f"place_on_wall {'with' if images else 'without'} images ({r['outcome']}, {r['robot']:.1f} s robot, "
                  f"CPU ×{r['rtf_cpu']:.2f}): {r['bytes'] / 1e6:.2f} MB = {per_min:.2f} MB per minute"
                  + (f", {frames} stereo pairs" if images else "")
                  + f"; in the observer {1e6 * r['observer_cpu'] / r['ticks']:.0f} µs CPU per tick")


if __name__ == "__main__":
    main()
