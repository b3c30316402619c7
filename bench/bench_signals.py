"""Stop signals at random moments of a real `mission run`: what each run left (docs/missions.md,
"Operator control").

    python bench/bench_signals.py [--runs 40] [--signal SIGTERM] [--seed 1] [--latest 1.8]

Starts `mission run` (the console script's module) on a 14 s hover (PyBullet, headless) in a
process of its own, sends it the signal after a uniform random delay in [0.05, --latest] s (its
start-up, its ticks and its end all fall in that span), and sorts each run by what it left:

- ``aborted``: the signal landed in the run: aborted, fallback, report written;
- ``ended first``: the run ended before the signal was sent (no signal sent);
- ``after its report``: the signal came as the run ended: the report says how it ended, exit 1;
- ``before the run``: the command ended before the runner started, with its one line and 128 + the
  signal's number: nothing ran, no outputs;
- ``killed before``: the signal's default action killed the process before the command took the
  signals (the interpreter's own start-up): nothing ran, no outputs;
- ``killed after``: the process died of the signal after the run, its outputs complete;
- ``BAD``: a traceback, or a run that started (its log has rows) and left no report.

Prints the counts per kind; ``BAD`` must be 0. One core; about a second a run.
"""

from __future__ import annotations

import argparse
import json
import random
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

MISSION = """mission: short_hover
steps:
  - transform: {to: air, height: 0.6}
  - fly: {to: [0, 0, 0.6], hover: 6}
  - transform: {to: leg}
"""


def one(folder: Path, i: int, signum: int, delay: float) -> tuple[str, str]:
    """(kind, detail) of one run signalled after ``delay`` s."""
    report, log = folder / f"r{i}.json", folder / f"l{i}.csv"
    cmd = [sys.executable, "-m", "aerohumanoid.mission.entry", "run", str(folder / "m.yaml"), "--report", str(report),
           "--log", str(log), "--no-record"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=folder)
    time.sleep(delay)
    sent = proc.poll() is None
    if sent:
        proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    outcome = json.loads(report.read_text())["outcome"] if report.exists() else None
    started = log.exists() and log.stat().st_size > 0
    detail = f"run {i}: delay {delay:.3f} s, exit {proc.returncode}, outcome {outcome}: {err.strip()[-300:]}"
    if "Traceback" in err or (started and outcome is None):
        return "BAD", detail
    if not sent:
        return "ended first", detail
    if outcome == "aborted":
        return "aborted", detail
    if outcome is None and proc.returncode < 0:
        return "killed before", detail
    if outcome is None:
        said = err.strip().endswith("before the run started; nothing ran")
        return ("before the run" if said and proc.returncode == 128 + signum else "BAD"), detail
    return ("killed after" if proc.returncode < 0 else "after its report"), detail


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--signal", default="SIGTERM", choices=["SIGINT", "SIGTERM", "SIGHUP"])
    ap.add_argument("--seed", type=int, default=1, help="seed of the delays")
    ap.add_argument("--latest", type=float, default=1.8, help="latest delay, s")
    args = ap.parse_args()
    rng = random.Random(args.seed)
    kinds: Counter[str] = Counter()
    with tempfile.TemporaryDirectory(prefix="bench-signals-") as d:
        folder = Path(d)
        (folder / "m.yaml").write_text(MISSION)
        for i in range(args.runs):
            kind, detail = one(folder, i, getattr(signal, args.signal), rng.uniform(0.05, args.latest))
            kinds[kind] += 1
            if kind == "BAD":
                print(detail, flush=True)
            print(f"\r{i + 1}/{args.runs}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    order = ("aborted", "ended first", "after its report", "before the run", "killed before", "killed after", "BAD")
    print(f"{args.signal}, {args.runs} runs: " + ", ".join(f"{k} {kinds[k]}" for k in order))


if __name__ == "__main__":
    main()
