"""``mission test FILE...``: run the fault scenarios of missions (docs/testing.md).

Exit codes: 0 every scenario passed; 1 one failed (or could not run); 2 a scenario file is invalid
(its errors as ``FILE:LINE:COL: error: ...``, nothing runs).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from aerohumanoid.mission.argtypes import path_text
from aerohumanoid.mission.errors import MissionInvalid


def _describe(spec: Any) -> str:
    """A fault in a few words: 'thrust_loss r2 30% @10s'."""
    d = spec.model_dump(exclude_none=True)
    kind = d.pop("kind")
    trigger = f"@{d.pop('at'):g}s" if "at" in d else f"on {d.pop('on_enter')}" if "on_enter" in d else "@0s"
    after = d.pop("after", 0.0)
    if after:
        trigger += f"+{after:g}s"
    dur = d.pop("duration", None)
    parts = [kind]
    if kind == "thrust_loss":
        parts.append(f"r{d['rotor']} {d['fraction'] * 100:.0f}%")
    else:
        parts += [f"{k}={_short(v)}" for k, v in d.items()]
    return " ".join(parts + [trigger] + ([f"for {dur:g}s"] if dur else []))


def _short(v: Any) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(f"{x:g}" for x in v) + "]"
    return f"{v:g}" if isinstance(v, float) else str(v)


def results_table(results: Sequence[Any], title: str = "") -> Any:
    """A rich Table of scenario results: faults, expected and actual outcome, standing, times, verdict."""
    from rich.markup import escape
    from rich.table import Table

    table = Table(title=title or None, show_lines=False)
    for col, kw in (("mission", {}), ("scenario", {}), ("faults", {"overflow": "fold"}), ("expected", {}),
                    ("outcome", {}), ("standing", {}), ("robot s", {"justify": "right"}),
                    ("wall s", {"justify": "right"}), ("result", {"overflow": "fold"})):
        table.add_column(col, **kw)
    for r in results:
        verdict = "[green]pass[/green]" if r.passed else "[red]FAIL[/red] " + escape(r.error or r.failures[0])
        stand = r.final.get("standing")
        table.add_row(r.mission, r.scenario.name, "; ".join(_describe(f) for f in r.scenario.faults) or "(none)",
                      r.scenario.expect.outcome, r.outcome, "-" if stand is None else ("yes" if stand else "no"),
                      f"{r.robot_time:.1f}", f"{r.wall_time:.1f}", verdict)
    return table


def validate_scenarios(file: str) -> bool:
    """``mission validate`` of a scenario file: 'ok' or its errors; False if it is invalid."""
    from aerohumanoid.mission.scenarios import load_scenarios

    try:
        sf = load_scenarios(file)
    except MissionInvalid as e:
        for error in e.errors:
            print(error, file=sys.stderr)
        return False
    n = len(sf.scenarios)
    print(f"{file}: ok ({n} scenario{'' if n == 1 else 's'} of mission '{sf.compiled.mission.name}')")
    return True


def _outputs_problem(args: argparse.Namespace, files: Sequence[Any], todo: Sequence[tuple[Any, Any]]) -> str | None:
    """Why --junit or a scenario's --out log or report cannot be written, or None.

    Every output is checked against every input (each scenario file and the mission it tests) and
    against the others, also through symlinks and hard links, and probed, before anything runs: the
    checks of ``mission run`` (mission.outputs)."""
    from aerohumanoid.mission.outputs import check_outputs
    from aerohumanoid.mission.scenarios import output_paths

    if args.out:
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            return f"--out {out}: not a directory"
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            return f"--out {out}: {e.strerror or e}"
    inputs: dict[str, str | Path] = {}
    for i, sf in enumerate(files):
        inputs[f"scenario file {i + 1}"] = sf.file
        inputs[f"the mission file of {sf.file}"] = sf.mission_file
    outputs: dict[str, str | Path] = {"--junit": args.junit} if args.junit else {}
    if args.out:
        for sf, s in todo:
            paths = output_paths(sf, s, Path(args.out))
            for kind, key in (("log", "log_path"), ("report", "report_path")):
                what = f"--out {kind} ({sf.file}::{s.name})"
                n = 1
                while what in outputs:  # the same file given twice: its outputs collide, say so
                    n += 1
                    what = f"--out {kind} ({sf.file}::{s.name}, given {n} times)"
                outputs[what] = paths[key]
    return check_outputs(inputs, outputs)


def cmd_test(args: argparse.Namespace) -> int:
    from rich.markup import escape

    from aerohumanoid.mission.console import RunConsole as Console
    from aerohumanoid.mission.scenario_pool import InProcess, Workers, stopped_by
    from aerohumanoid.mission.scenarios import load_scenarios
    from aerohumanoid.mission.signals import held, what_stopped

    files, bad = [], False
    for file in args.files:
        try:
            files.append(load_scenarios(file))
        except MissionInvalid as e:
            bad = True
            for error in e.errors:
                print(error, file=sys.stderr)
    if bad:
        return 2
    todo = [(sf, s) for sf in files for s in sf.scenarios if not args.k or args.k in s.name]
    if not todo:
        print(f"mission: error: no scenario matches -k {args.k!r}", file=sys.stderr)
        return 2
    problem = _outputs_problem(args, files, todo)
    if problem:
        print(f"mission: error: {problem}", file=sys.stderr)
        return 2
    console = Console(highlight=False, soft_wrap=True, emoji=False)
    log_dir = Path(args.out) if args.out else None
    results = []
    wall0 = time.monotonic()
    stopped: str | None = None
    runs = InProcess(todo, log_dir) if args.jobs <= 1 else Workers(todo, log_dir, args.jobs)
    try:
        with runs:
            for sf, s, r in runs:
                results.append(r)
                mark = "[green]pass[/green]" if r.passed else "[red]FAIL[/red]"
                console.print(f"{mark} {escape(sf.file)}::{s.name}  {r.outcome} after {r.robot_time:.1f} s "
                              f"({r.wall_time:.1f} s wall)")
                if not r.passed and args.verbose:
                    console.print(escape(r.output))
                if (stopped := stopped_by(r)) is not None:  # the signal aborted this one's run: no more
                    break
    except KeyboardInterrupt as e:  # between two runs, or while the workers ran them
        stopped = what_stopped(e)
    with held():  # the table and the JUnit of what ran are written whole, whatever signal comes now
        return _report(args, console, results, todo, stopped, time.monotonic() - wall0)


def _report(args: argparse.Namespace, console: Any, results: list[Any], todo: list[Any], stopped: str | None,
            wall: float) -> int:
    from rich.markup import escape

    from aerohumanoid.mission.console import RunConsole as Console

    if stopped is not None:
        console.print(f"[bold red]{escape(stopped)} after {len(results)} of {len(todo)} scenarios; the rest do "
                      "not run[/bold red]")
    wide = console if console.is_terminal else Console(highlight=False, width=200, emoji=False)  # a log stays readable
    wide.print(results_table(results))
    failed = sum(not r.passed for r in results)
    style = "red" if failed else "green"
    console.print(f"[bold {style}]{len(results) - failed} passed, {failed} failed[/bold {style}] "
                  f"in {wall:.1f} s wall")
    if args.junit:
        from aerohumanoid.mission.junit import write_junit

        try:
            write_junit(results, args.junit)
        except OSError as e:  # probed before the run, but the disk can fill up or vanish since
            print(f"mission: error: cannot write --junit {args.junit}: {e.strerror or e}", file=sys.stderr)
            return 1
        console.print(f"junit: {escape(args.junit)}")
    return 1 if failed or stopped is not None else 0


def _jobs(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if not 1 <= value <= 64:
        raise argparse.ArgumentTypeError(f"must be from 1 to 64, got {value}")
    return value


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``test`` subcommand to the ``mission`` parser."""
    p = sub.add_parser("test", help="run missions' fault scenarios (FILE.test.yaml) in PyBullet")
    p.add_argument("files", nargs="+", metavar="FILE", help="scenario files (missions/<name>.test.yaml)")
    p.add_argument("--junit", type=path_text, metavar="PATH", help="write the results as JUnit XML")
    p.add_argument("-k", metavar="TEXT", help="run only the scenarios whose name contains TEXT")
    p.add_argument("--out", type=path_text, metavar="DIR", help="write each scenario's log CSV and report JSON here")
    p.add_argument("-j", "--jobs", type=_jobs, default=1, metavar="N",
                   help="run N scenarios at a time, each in its own process (default 1)")
    p.add_argument("-v", "--verbose", action="store_true", help="print a failed scenario's run")
    p.set_defaults(func=cmd_test, takes_ctrl_c=True)  # stops after the run a stop signal aborted, with its table


add_parser = register
