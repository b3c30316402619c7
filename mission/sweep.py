"""Monte-Carlo sweeps of a mission (docs/sweeps.md): many runs with drawn values, in a pool of local
worker processes or on a Ray cluster, resumable, every run recorded whatever happens to it.

A sweep is a mission file, a list of :class:`~aerohumanoid.mission.sweep_dist.Vary`, a seed and a
number of runs. Run ``i``'s values and simulation seed come from (seed, i) only
(:func:`~aerohumanoid.mission.sweep_dist.draw`), so any run can be redone alone and the results do
not depend on how many workers ran them. Each run is a :class:`Task` handed to :func:`execute` in a
worker; its result row is appended to ``DIR/runs.jsonl`` as soon as it arrives, which is what
resuming reads. The pools themselves are in :mod:`aerohumanoid.mission.sweep_pool`.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import shlex
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, overload

from aerohumanoid.mission.api import apply_values, compile_text, dump_document, read_document, set_path
from aerohumanoid.mission.errors import MissionInvalid, one_line, shown
from aerohumanoid.mission.language import Mission, Step
from aerohumanoid.mission.sweep_dist import SweepUsageError, Vary, draw

OUTCOMES = ("succeeded", "failed", "aborted", "error", "invalid")
"""A run's outcome: the mission's own three, ``error`` (it crashed, hung past its timeout, or its world
could not be built) and ``invalid`` (its drawn values were refused by the mission checker)."""
DEFAULT_STEP_BUDGET = 300.0
"""s of robot time counted for a step without a timeout, when working out the default run timeout."""
RUNS_FILE = "runs.jsonl"
CONFIG_FILE = "sweep.json"
WRITTEN = (RUNS_FILE, CONFIG_FILE, "results.csv", "results.parquet", "summary.json", "outcomes.png", "metrics.png",
           "varied.png")
"""Every file a sweep writes in its folder (mission/sweep_report.py writes the table, summary and plots)."""
FAILED_DIR = "failed"


@dataclass(frozen=True)
class Task:
    """One run, as sent to a worker (plain, picklable data)."""

    index: int
    seed: int
    values: dict[str, Any]
    text: str
    """The mission document with the values applied (what the run loads and checks)."""
    file: str
    """The sweep's mission file (names it in messages)."""
    keep: bool = False
    """Return the log and report even when the run succeeded."""
    timeout: float = 0.0
    """s of wall time after which the pool kills the run (0: none)."""


def execute(task: Task) -> dict[str, Any]:
    """Run one task in this process and return its result row; never raises.

    The row holds ``outcome``, ``message``, ``failed_step``, ``robot_time``, ``wall_time`` (s, the
    whole run: checking, building the world, running), ``metrics`` (the report's), and, for a run that
    did not succeed (or ``task.keep``), ``files``: the text of its ``log.csv``, ``report.json`` and
    ``console.txt``, for the sweep to keep (a Ray worker may be on another machine)."""
    import io

    from rich.console import Console

    from aerohumanoid.mission.api import run_compiled

    t0 = time.perf_counter()
    row: dict[str, Any] = {"run": task.index, "seed": task.seed, "values": task.values, "outcome": "error",
                           "message": "",
                           "failed_step": "", "robot_time": float("nan"), "metrics": {}}
    buf = io.StringIO()
    with tempfile.TemporaryDirectory(prefix="sweep-run-") as tmp:
        log, report = Path(tmp) / "log.csv", Path(tmp) / "report.json"
        try:
            compiled = compile_text(task.text, task.file)
        except MissionInvalid as e:
            row.update(outcome="invalid", message="; ".join(err.message for err in e.errors))
        else:
            try:
                console = Console(file=buf, highlight=False, soft_wrap=True, emoji=False, width=120)
                result = run_compiled(compiled, seed=task.seed, log=log, report=report, console=console)
                row.update(_from_report(result.report))
            except Exception as e:  # the world or the run broke: the run is an error, the sweep goes on
                row.update(outcome="error", message=f"{type(e).__name__}: {e}")
                buf.write(traceback.format_exc())
        row["wall_time"] = time.perf_counter() - t0
        if row["outcome"] != "succeeded" or task.keep:
            files = {"console.txt": buf.getvalue()}
            for p in (log, report):
                if p.is_file():
                    files[p.name] = p.read_text(encoding="utf-8")
            row["files"] = files
    return row


def _from_report(report: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {"outcome": report["outcome"], "robot_time": report["robot_time"],
                           "metrics": report.get("metrics", {}), "message": report.get("error", "")}
    for s in report.get("steps", []):
        if s["outcome"] in ("failed", "timeout", "aborted") and not s["name"].startswith("fallback"):
            out["failed_step"] = s["name"]
            text = f"{s['name']} {s['outcome']}" + (f": {s['message']}" if s["message"] else "")
            out["message"] = f"{out['message']}; {text}" if out["message"] else text
            break
    return out


def error_row(task: Task, message: str, wall: float) -> dict[str, Any]:
    """The row of a run whose worker died or was killed."""
    return {"run": task.index, "seed": task.seed, "values": task.values, "outcome": "error", "message": message,
            "failed_step": "",
            "robot_time": float("nan"), "wall_time": wall, "metrics": {}}


# ---- the sweep ------------------------------------------------------------------------------------


def robot_time_budget(mission: Mission) -> float:
    """s of robot time the mission may take at most: its steps' timeouts, times their attempts, plus the
    fallback's (a step without a timeout counts :data:`DEFAULT_STEP_BUDGET`, or its children's sum)."""
    def budget(step: Step) -> float:
        if step.timeout is not None:
            each = step.timeout
        elif step.children:
            each = sum(budget(c) for c in step.children)
        else:
            each = DEFAULT_STEP_BUDGET
        return each * (step.retry + 1)

    return sum(budget(s) for s in [*mission.steps, *mission.fallback])


def default_run_timeout(mission: Mission) -> float:
    """s of wall time after which a run counts as hung: 60 s plus twice the robot-time budget (a run
    slower than half real time is not a healthy simulation on any machine this project targets)."""
    return 60.0 + 2.0 * robot_time_budget(mission)


@dataclass
class Sweep:
    """A sweep's definition, its output folder and its progress (see the module doc)."""

    file: str
    varies: list[Vary]
    runs: int
    seed: int = 0
    out: Path = Path("sweep")
    run_timeout: float | None = None
    """s of wall time per run (None: :func:`default_run_timeout`)."""
    keep_logs: bool = False
    text: str = ""
    doc: dict[str, Any] = field(default_factory=dict)
    mission: Mission | None = None
    notes: list[str] = field(default_factory=list)
    """What :meth:`open` did to the folder that the user should hear of (a cut-off last line dropped)."""

    @classmethod
    def prepare(cls, file: str, varies: Sequence[Vary], runs: int, *, seed: int = 0, out: str | Path = "sweep",
                run_timeout: float | None = None, keep_logs: bool = False) -> Sweep:
        """Check the file and the ``--vary`` keys before anything runs.

        Raises :class:`MissionInvalid` (the file) or :class:`SweepUsageError` (a key the mission does not
        have, or values the checker refuses for run 0) — the CLI exits 2 on either."""
        if runs < 1:
            raise SweepUsageError(f"--runs must be at least 1 (got {runs})")
        text, doc = read_document(file)
        compile_text(text, file)  # the file as it is, with its own lines (also refuses unimplemented behaviours)
        s = cls(file, list(varies), runs, seed, Path(out), run_timeout, keep_logs, text, doc)
        first = s.task(0)
        try:
            compiled = compile_text(first.text, file)
        except MissionInvalid as e:
            keys = ", ".join(v.key for v in s.varies)
            raise SweepUsageError(f"with the values of run 0 ({_short(first.values)}) for --vary {keys}, the "
                                  "mission is invalid: " + "; ".join(err.message for err in e.errors)) from None
        s.mission = compiled.mission
        return s

    def task(self, index: int) -> Task:
        """Run ``index``'s task; raises :class:`SweepUsageError` for a key the document cannot take."""
        seed, values = draw(self.seed, index, self.varies)
        doc = apply_values(self.doc, {})
        for v in self.varies:
            try:
                set_path(doc, v.key, values[v.key])
            except KeyError as e:
                raise SweepUsageError(f"--vary {v.key}: {e.args[0]}") from None
        timeout = self.run_timeout if self.run_timeout is not None else (
            default_run_timeout(self.mission) if self.mission else 0.0)
        return Task(index, seed, values, dump_document(doc), self.file, self.keep_logs, timeout)

    def tasks(self, indices: Sequence[int]) -> Iterator[Task]:
        for i in indices:
            yield self.task(i)

    # ---- the output folder ------------------------------------------------------------------------

    def fingerprint(self) -> dict[str, Any]:
        """What makes two sweeps the same (the number of runs may grow; the run timeout may change)."""
        return {"mission_sha256": hashlib.sha256(self.text.encode()).hexdigest(), "seed": self.seed,
                "vary": [[v.key, v.text] for v in self.varies]}

    def open(self) -> list[dict[str, Any]]:
        """Create the output folder, or check that it holds this same sweep; the rows already done.

        Raises :class:`SweepUsageError`, before anything in the folder is changed, for a folder of
        another sweep, an unreadable ``sweep.json``, runs without a ``sweep.json``, or a line of
        ``runs.jsonl`` that is not one of this sweep's runs (``FILE:LINE: ...``). A cut-off last line
        (what a kill or a power loss in the middle of a write leaves) is dropped from the file, and
        said in :attr:`notes`: its run counts as not done."""
        if self.out.exists() and not self.out.is_dir():
            raise SweepUsageError(f"-o {self.out}: it is a file, not a folder")
        for name in WRITTEN:  # a FIFO there hung the sweep; a folder failed it after all its runs
            if (p := self.out / name).exists() and not p.is_file():
                raise SweepUsageError(f"-o {self.out}: {name} there is not a regular file (a folder, a pipe or a "
                                      "device), and the sweep writes it")
        self.out.mkdir(parents=True, exist_ok=True)
        config = self.out / CONFIG_FILE
        runs = self.out / RUNS_FILE
        mine = {"file": self.file, **self.fingerprint()}
        if config.exists():
            self._check_config(config, mine)
        elif runs.exists() and (not runs.is_file() or runs.stat().st_size):
            raise SweepUsageError(f"-o {self.out} holds runs ({RUNS_FILE}) but no {CONFIG_FILE}, so nothing says "
                                  f"which sweep they are of; give another folder to start a new sweep (or put "
                                  f"its {CONFIG_FILE} back)")
        rows, cut = _load_rows(runs, self)
        if not config.exists():
            tmp = config.with_name(CONFIG_FILE + ".tmp")
            tmp.write_text(json.dumps(mine, indent=2) + "\n", encoding="utf-8")
            os.replace(tmp, config)  # whole or not at all: a kill here leaves no half sweep.json
        if cut is not None:
            line, offset, what = cut
            with open(runs, "r+b") as f:
                f.truncate(offset)
                os.fsync(f.fileno())
            self.notes.append(f"{one_line(str(runs))}:{line}: dropped its cut-off last line, left by an interrupted "
                              f"write{what}")
        return rows

    def _check_config(self, config: Path, mine: Mapping[str, Any]) -> None:
        try:
            theirs = json.loads(config.read_text(encoding="utf-8"))
        except OSError as e:
            raise SweepUsageError(f"{one_line(str(config))}: cannot read: {e.strerror or e}") from None
        except (ValueError, RecursionError) as e:  # not JSON, not UTF-8, nested past the parser's depth
            raise SweepUsageError(f"{one_line(str(config))}: not a sweep's {CONFIG_FILE}: "
                                  f"{one_line(str(e) or type(e).__name__, 200)}") from None
        keys = ("mission_sha256", "seed", "vary")
        if not isinstance(theirs, dict) or any(k not in theirs for k in keys):
            raise SweepUsageError(f"{one_line(str(config))}: not a sweep's {CONFIG_FILE} (a JSON object with "
                                  f"{', '.join(keys)}); give another folder to start a new sweep")
        differ = [k for k in keys if theirs.get(k) != mine[k]]
        if differ:
            what = ", ".join("the mission file" if k == "mission_sha256" else k for k in differ)
            raise SweepUsageError(f"-o {self.out} holds another sweep (it differs in {what}); "
                                  "give another folder to start a new sweep")

    def record(self, row: dict[str, Any]) -> None:
        """Keep a finished run: its files under ``failed/run-NNNNN/`` (or ``runs/`` when kept by choice),
        then its row (without the files) appended to ``runs.jsonl`` (flushed: a crash loses no run)."""
        files = row.pop("files", None)
        task_text = row.pop("_text", None)
        if files is not None or row["outcome"] != "succeeded":
            folder = self.out / (FAILED_DIR if row["outcome"] != "succeeded" else "runs") / f"run-{row['run']:05d}"
            folder.mkdir(parents=True, exist_ok=True)
            for name, content in (files or {}).items():
                (folder / name).write_text(content, encoding="utf-8")
            if task_text is not None:
                (folder / "mission.yaml").write_text(task_text, encoding="utf-8")
                command = (f"mission run {shlex.quote(str(folder / 'mission.yaml'))} --seed {row['seed']} "
                           f"--log {shlex.quote(str(folder / 'rerun.csv'))} "
                           f"--report {shlex.quote(str(folder / 'rerun.json'))}")
                (folder / "command.txt").write_text(command + "\n", encoding="utf-8")
        row = {"run": row["run"], **row}  # first, as RECORD_START says
        line = (json.dumps(row, default=_json_default, allow_nan=True) + "\n").encode("ascii")
        with open(self.out / RUNS_FILE, "a+b") as f:  # appends whatever the position; reads to look
            if f.seek(0, os.SEEK_END) > 0:
                f.seek(-1, os.SEEK_END)
                if f.read(1) != b"\n":  # a last line cut short: never glue this one onto it
                    line = b"\n" + line
            f.write(line)
            f.flush()
            os.fsync(f.fileno())

    def run(self, *, workers: int | None = None, ray_address: str | None = None,
            ray_pip: bool = True, on_start: Callable[[int, int], None] | None = None,
            on_result: Callable[[dict[str, Any]], None] | None = None,
            execute_fn: Callable[[Task], dict[str, Any]] = execute) -> dict[str, Any]:
        """Run every run not done yet, locally (``workers`` processes, default one per core) or on Ray
        (``ray_address``); returns the summary (also written with the table and plots). KeyboardInterrupt
        stops the workers and propagates, after writing what is done."""
        from aerohumanoid.mission import sweep_pool
        from aerohumanoid.mission.sweep_report import write_outputs

        done = {r["run"] for r in self.open()}
        todo = [i for i in range(self.runs) if i not in done]
        if on_start:
            on_start(self.runs, len(todo))
        tasks = _Tasks(self, todo)
        if todo:
            tasks[0]  # a key the document cannot take: said now (SweepUsageError), before any run

        def got(row: dict[str, Any]) -> None:
            row["_text"] = self.task(row["run"]).text
            self.record(row)
            if on_result:
                on_result(row)

        t0 = time.monotonic()
        info: dict[str, Any] = {}
        try:
            if ray_address:
                info = sweep_pool.run_ray(tasks, got, address=ray_address, pip=ray_pip, execute_fn=execute_fn)
            else:
                info = sweep_pool.run_local(tasks, got, workers=workers or os.cpu_count() or 1,
                                            execute_fn=execute_fn)
        finally:
            info["session_wall"] = time.monotonic() - t0
            rows = [r for r in read_rows(self.out, self) if r["run"] < self.runs]
            info["session_runs"] = len(rows) - len(done & set(range(self.runs)))
            self.summary = write_outputs(self, rows, info)
        return self.summary


class _Tasks(Sequence[Task]):
    """The tasks of runs ``indices`` of ``sweep``, each made when asked for (a mission text per run:
    made all at once, 100 000 runs took a minute and their texts' memory before the first started)."""

    def __init__(self, sweep: Sweep, indices: Sequence[int]) -> None:
        self.sweep, self.indices = sweep, indices

    def __len__(self) -> int:
        return len(self.indices)

    @overload
    def __getitem__(self, i: int) -> Task: ...
    @overload
    def __getitem__(self, i: slice) -> Sequence[Task]: ...

    def __getitem__(self, i: int | slice) -> Task | Sequence[Task]:
        if isinstance(i, slice):
            return _Tasks(self.sweep, self.indices[i])
        return self.sweep.task(self.indices[i])


RECORD_START = b'{"run": '
"""How every line of ``runs.jsonl`` starts (``json.dumps`` of a row, ``run`` its first key, ASCII only):
a last line that is a start of this and not JSON is one cut short."""


ROW_TYPES: dict[str, tuple[type, ...]] = {
    "seed": (int,), "values": (dict,), "outcome": (str,), "message": (str,), "failed_step": (str,),
    "robot_time": (int, float, type(None)), "wall_time": (int, float, type(None)), "metrics": (dict,)}
"""The types of a row's fields (seed, values and outcome required; a bool is no number)."""


def read_rows(out: Path, sweep: Sweep | None = None) -> list[dict[str, Any]]:
    """The rows of ``out/runs.jsonl``, one per run (the last one written of a run), by run; a cut-off last
    line is left out. Raises :class:`SweepUsageError` (``FILE:LINE: ...``) for a line that is not a run
    record (of ``sweep``, when given: its seed is the one the sweep draws for the run)."""
    return _load_rows(out / RUNS_FILE, sweep)[0]


def _load_rows(path: Path, sweep: Sweep | None) -> tuple[list[dict[str, Any]], tuple[int, int, str] | None]:
    """(the rows, by run; where the cut-off last line is: (line number, byte offset, what to say) or None)."""
    try:
        data = path.read_bytes() if path.exists() else b""
    except OSError as e:
        raise SweepUsageError(f"{one_line(str(path))}: cannot read: {e.strerror or e}") from None
    rows: dict[int, dict[str, Any]] = {}
    cut: tuple[int, int, str] | None = None
    lines = data.split(b"\n")
    offset = 0
    for n, raw in enumerate(lines, 1):
        last = n == len(lines)  # after the file's last newline: b"" in a whole file
        if raw.strip():
            row, problem, json_ok = _parse_row(raw, sweep)
            if problem is None:
                rows[row["run"]] = row
            elif last and not json_ok and raw.isascii() and (raw.startswith(RECORD_START)
                                                              or RECORD_START.startswith(raw)):
                run = re.match(rb'\{"run": (\d+),', raw)
                cut = (n, offset, f" (run {int(run.group(1))}, which counts as not done)" if run else "")
            else:
                raise SweepUsageError(f"{one_line(str(path))}:{n}: not a run record of this sweep: {problem}; remove "
                                      "or fix the line, or give another folder to start a new sweep")
        offset += len(raw) + 1
    return [rows[i] for i in sorted(rows)], cut


def _parse_row(raw: bytes, sweep: Sweep | None) -> tuple[dict[str, Any], str | None, bool]:
    """(the row, None, True), or ({}, why the line is not a run record, whether it is JSON at all)."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        return {}, f"not UTF-8 text ({e.reason} at byte {e.start + 1})", False
    try:
        row = json.loads(text)
    except json.JSONDecodeError as e:
        return {}, f"not JSON ({e.msg} at column {e.colno})", False
    except (ValueError, RecursionError) as e:  # a number too long to convert, nested past the parser's depth
        return {}, f"not JSON ({type(e).__name__})", False
    if not isinstance(row, dict):
        return {}, f"{shown(row)} is not a run record (a JSON object)", True
    run = row.get("run")
    if isinstance(run, bool) or not isinstance(run, int) or run < 0:
        return {}, f"'run' must be a run index (a whole number, 0 or more), got {shown(run)}", True
    for key, kinds in ROW_TYPES.items():
        if key not in row:
            if key in ("seed", "values", "outcome"):
                return {}, f"run {run} has no '{key}'", True
        elif isinstance(row[key], bool) or not isinstance(row[key], kinds):
            return {}, f"run {run}: '{key}' cannot be {shown(row[key])}", True
    if sweep is not None:
        keys = sorted(v.key for v in sweep.varies)
        if sorted(row["values"]) != keys:
            return {}, f"run {run} has values for {shown(sorted(row['values']))}, this sweep varies {shown(keys)}", True
        if row["seed"] != draw(sweep.seed, run, [])[0]:
            return {}, f"run {run} has seed {row['seed']}, not the one this sweep draws for it", True
    return row, None, True


def _short(values: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={_fmt(v)}" for k, v in values.items())


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return repr(v)


def _json_default(o: Any) -> Any:
    if hasattr(o, "tolist"):
        return o.tolist()
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return str(o)
