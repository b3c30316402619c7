"""``mission sweep FILE --runs N --vary KEY=DIST ... -o DIR``: Monte-Carlo sweeps (docs/sweeps.md).

Exit codes: 0 the sweep completed (whatever its runs' outcomes); 1 interrupted (rerun the same
command to resume) or the Ray cluster failed; 2 invalid input, before anything runs.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

from aerohumanoid.mission.argtypes import path_text, whole_number
from aerohumanoid.mission.errors import MissionInvalid
from aerohumanoid.mission.sweep_dist import SweepUsageError, parse_varies


def _err(message: str) -> None:
    print(f"mission: error: {message}", file=sys.stderr)


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive, finite number of seconds, got {text}")
    return value


MAX_RUNS = 1_000_000
"""--runs at most: each run is a row of the run table built before the first starts (99 999 999 999
took memory at 1.4 GB/s and never started one); a million runs of a 10 s mission are months of CPU."""

MAX_WORKERS = 1024
"""--workers at most: each is a process with its own PyBullet world."""

_runs = whole_number(1, MAX_RUNS)
_workers = whole_number(1, MAX_WORKERS)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``sweep`` subcommand to the ``mission`` parser."""
    from aerohumanoid.mission.argtypes import seed

    p = sub.add_parser("sweep", help="Monte-Carlo sweep: many runs with varied values, locally or on Ray",
                       description="Run FILE N times with values drawn for each --vary; writes a table of "
                       "runs, summary.json, plots and the log and report of every failed run into DIR. "
                       "Rerunning the same command resumes. See docs/sweeps.md.")
    p.add_argument("file", metavar="FILE")
    p.add_argument("--runs", type=_runs, required=True, metavar="N", help=f"number of runs (at most {MAX_RUNS:,})")
    p.add_argument("--vary", action="append", default=[], metavar="KEY=DIST",
                   help="mission path and distribution: uniform(a, b), normal(m, s), choice([...]), a constant, "
                        "or a list of these per vector component (repeatable)")
    p.add_argument("--seed", type=seed, default=0, help="seed of the whole sweep (default 0)")
    p.add_argument("--workers", type=_workers, metavar="K",
                   help=f"local worker processes (default: one per core; at most {MAX_WORKERS})")
    p.add_argument("--ray", metavar="ADDRESS", help="run on Ray: auto, HOST:PORT of a head, ray://HOST:10001")
    p.add_argument("--ray-no-pip", action="store_true",
                   help="ship only the project's code to Ray workers, not its dependencies (nodes have them)")
    p.add_argument("--run-timeout", type=_positive, metavar="S",
                   help="s of wall time after which a run counts as hung (default: from the mission's timeouts)")
    p.add_argument("--keep-logs", action="store_true", help="keep the log and report of every run, not only failed")
    p.add_argument("-o", "--output", type=path_text, required=True, metavar="DIR",
                   help="output folder (resumed if it exists)")
    p.set_defaults(func=cmd_sweep, takes_ctrl_c=True)  # keeps the finished runs and says how to resume


add_parser = register


def cmd_sweep(args: argparse.Namespace) -> int:
    from aerohumanoid.mission.sweep import Sweep

    if args.ray and args.workers:
        _err("--workers is for the local pool; with --ray the cluster's CPUs set the parallelism")
        return 2
    if args.ray:
        try:
            import ray  # noqa: F401
        except ImportError:
            _err('--ray needs Ray: pip install -e ".[cluster]"')
            return 2
    try:
        varies = parse_varies(args.vary)
        sweep = Sweep.prepare(args.file, varies, args.runs, seed=args.seed, out=args.output,
                              run_timeout=args.run_timeout, keep_logs=args.keep_logs)
        sweep.open()
    except MissionInvalid as e:
        for error in e.errors:
            print(error, file=sys.stderr)
        return 2
    except SweepUsageError as e:
        _err(str(e))
        return 2
    except OSError as e:
        _err(f"-o {args.output}: {e.strerror or e}")
        return 2
    for note in sweep.notes:  # a cut-off last line of runs.jsonl dropped: its run is done again
        print(f"mission: warning: {note}", file=sys.stderr)
    return _run(sweep, args)


def _run(sweep: Any, args: argparse.Namespace) -> int:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from aerohumanoid.mission.console import RunConsole as Console
    from aerohumanoid.mission.signals import stop_signals, taken

    console = Console(stderr=True, highlight=False, soft_wrap=True, emoji=False)
    where = f"Ray at {args.ray}" if args.ray else f"{args.workers or os.cpu_count() or 1} local workers"
    timeout = sweep.task(0).timeout
    console.print(f"[bold]{sweep.mission.name}[/bold]: {sweep.runs} runs, seed {sweep.seed}, {where}, "
                  f"run timeout {timeout:g} s → {sweep.out}")
    progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                        TextColumn("[red]{task.fields[failed]} not succeeded"), TimeElapsedColumn(),
                        TextColumn("ETA"), TimeRemainingColumn(), console=console, transient=False)
    bar: dict[str, Any] = {}

    def on_start(total: int, todo: int) -> None:
        if todo < total:
            console.print(f"resuming: {total - todo} of {total} runs already done")
        bar["id"] = progress.add_task("runs", total=todo, failed=0)

    def on_result(row: dict[str, Any]) -> None:
        bar["failed"] = bar.get("failed", 0) + (row["outcome"] != "succeeded")
        progress.update(bar["id"], advance=1, failed=bar["failed"])
        if row["outcome"] in ("error", "invalid"):
            progress.console.print(f"[yellow]run {row['run']}: {row['outcome']}: {row['message'][:200]}")

    try:  # Ctrl-C, SIGTERM (a cluster's scheduler) and SIGHUP stop the sweep alike
        with progress, stop_signals():
            summary = sweep.run(workers=args.workers, ray_address=args.ray, ray_pip=not args.ray_no_pip,
                                on_start=on_start, on_result=on_result)
    except KeyboardInterrupt as e:
        from aerohumanoid.mission.sweep import read_rows

        try:
            done = f"{len(read_rows(sweep.out))} of {sweep.runs} runs are done and"
        except SweepUsageError:  # runs.jsonl was changed under the sweep
            done = "the runs finished are"
        _err(f"{taken(e)}: {done} kept in {sweep.out}; rerun the same command to resume")
        return 1
    except Exception as e:  # Ray could not start or connect, a worker pool could not start, ...
        _err(f"the sweep stopped: {type(e).__name__}: {e}")
        return 1
    rate = summary["session"].get("runs_per_minute")
    lo, hi = summary["success_rate_95ci"]
    console.print(f"{summary['done']}/{summary['runs']} runs: " + ", ".join(
        f"{k} {v}" for k, v in summary["outcomes"].items()) + f"; success {summary['success_rate']:.1%} "
        f"(95 % CI {lo:.1%}–{hi:.1%})" + (f"; {rate:.1f} runs/min" if rate else ""))
    for f in summary["failures"][:5]:
        console.print(f"  {f['runs']} × {f['outcome']}" + (f" at {f['step']}" if f["step"] else ""))
    console.print(f"wrote {sweep.out}/: " + ", ".join(summary["files"]))
    return 0
