"""Where ``mission test`` runs its scenarios: in this process, or with ``-j N`` in N worker processes
(docs/testing.md, "Fault scenarios").

A stop signal ends the command after the runs it stopped. With workers, the command alone receives
it: each worker has a process group of its own, so a terminal's Ctrl-C or a group's SIGTERM reaches
only the command, which passes exactly one signal on to each worker (two would skip a run's
fallback). A worker takes it as its run's abort (fallback, log, report), or, idle, as its end: it
runs no other scenario. A worker still there ``WORKER_GRACE`` s later is killed; a worker that dies
(killed, out of memory, a crash) costs the scenarios not yet done an error each, not the table.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from types import TracebackType
from typing import Any

from aerohumanoid.mission.signals import held, raise_as_interrupt, stop_message
from aerohumanoid.mission.takeover import signal_numbers

WORKER_GRACE = 10.0
"""s a stopped command's workers have to end their runs (abort, fallback, report) and exit."""

Todo = list[tuple[Any, Any]]
"""(scenario file, scenario) in the order they run and are reported."""


def stopped_by(r: Any) -> str | None:
    """What stopped a scenario's run (the runner's message on the step a stop signal aborted), if one did."""
    return next((m for st in r.report.get("steps", []) if stop_message(m := st.get("message", ""))), None)


class InProcess:
    """The scenarios run one after another in this process (``-j 1``)."""

    def __init__(self, todo: Todo, log_dir: Path | None) -> None:
        self.todo, self.log_dir = todo, log_dir

    def __enter__(self) -> InProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def __iter__(self) -> Iterator[tuple[Any, Any, Any]]:
        from aerohumanoid.mission.scenarios import run_scenario

        for sf, s in self.todo:
            yield sf, s, run_scenario(sf, s, log_dir=self.log_dir, keep_rows=False)


class Workers:
    """The scenarios run in ``jobs`` worker processes; results come in the order of ``todo``."""

    def __init__(self, todo: Todo, log_dir: Path | None, jobs: int) -> None:
        self.todo, self.log_dir, self.jobs = todo, log_dir, jobs
        self.pool: ProcessPoolExecutor | None = None
        self.futures: list[Future[Any]] = []
        self.taken = 0

    def __enter__(self) -> Workers:
        _start_resource_tracker()
        self.pool = ProcessPoolExecutor(self.jobs, mp_context=multiprocessing.get_context("spawn"),
                                        initializer=_worker_start, initargs=(os.getpid(),))
        self.futures = [self.pool.submit(_run_one, sf.file, s.name, self.log_dir) for sf, s in self.todo]
        return self

    def __iter__(self) -> Iterator[tuple[Any, Any, Any]]:
        for (sf, s), fut in zip(self.todo, self.futures, strict=True):
            try:
                r = fut.result()
            except BrokenProcessPool as e:  # a worker died, and the pool with it
                r = _died(sf, s, e)
            r.scenario = s
            self.taken += 1
            yield sf, s, r

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        assert self.pool is not None
        with held():  # a second stop signal does not cut the clean-up short (it is raised after it)
            workers = [p for p in dict(getattr(self.pool, "_processes", None) or {}).values() if p.is_alive()]
            if self.taken < len(self.futures):  # stopped: one signal to each worker, busy or idle
                sig = _signal_of(exc)
                for proc in workers:
                    _kill(proc.pid, sig)
            self.pool.shutdown(wait=False, cancel_futures=True)
            deadline = time.monotonic() + WORKER_GRACE
            for proc in workers:
                proc.join(max(0.0, deadline - time.monotonic()))
                if proc.is_alive():
                    proc.kill()
            self.pool.shutdown(wait=True)


def _start_resource_tracker() -> None:
    """multiprocessing's resource tracker, started with SIGHUP blocked: it stays in the command's process
    group, and a terminal's hangup killed it (and then it printed tracebacks); it blocks SIGINT and
    SIGTERM itself. Blocked here, a hangup to the command waits for the unblock, not lost."""
    from multiprocessing import resource_tracker

    hup = {signal.SIGHUP} if hasattr(signal, "SIGHUP") else set()
    signal.pthread_sigmask(signal.SIG_BLOCK, hup)
    try:
        resource_tracker.ensure_running()
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, hup)


def _signal_of(exc: BaseException | None) -> int:
    """The signal to pass on for what stopped the command: the one it got, or SIGTERM (a run a signal
    stopped, or the command broken off)."""
    if isinstance(exc, KeyboardInterrupt):
        return getattr(signal, str(exc.args[0]), signal.SIGTERM) if exc.args else signal.SIGINT
    return signal.SIGTERM


def _kill(pid: int, sig: int) -> None:
    try:
        os.kill(pid, sig)
    except ProcessLookupError:  # it has ended meanwhile
        pass


def _died(sf: Any, s: Any, e: BaseException) -> Any:
    """The result of a scenario a worker's death took with it: an error, with the others' results kept."""
    from aerohumanoid.mission.scenarios import ScenarioResult

    r = ScenarioResult(sf.file, sf.compiled.mission.name, s)
    r.error = f"not run to its end: a worker process died, and the pool with it ({e})"
    return r


# ---- in a worker -------------------------------------------------------------------------------------

class NotRun(Exception):
    """A worker a stop signal reached runs no other scenario (the pool queues it one in advance)."""


_STOPPED = False
"""A stop signal reached this worker."""

_BUSY = False
"""This worker is in a scenario's run (between runs a stop signal only marks it :data:`_STOPPED`)."""


def _worker_start(parent: int) -> None:
    """Pool initializer: a process group of its own (signals come from the command alone), its end with
    the command's (Linux), and a stop signal that, idle, marks it stopped rather than killing it (which
    would break the pool). The runner installs its own handlers over this one for each run."""
    os.setpgrp()
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None).prctl(1, signal.SIGTERM, 0, 0, 0)  # PR_SET_PDEATHSIG: SIGTERM when the command dies
        if os.getppid() != parent:  # it had died already
            os.kill(os.getpid(), signal.SIGTERM)
    for sig in signal_numbers():
        signal.signal(sig, _on_stop)


def _on_stop(signum: int, frame: Any) -> None:
    global _STOPPED
    _STOPPED = True
    if _BUSY:  # building its world, or judging its run: the scenario ends here
        raise_as_interrupt(signum, frame)


def _run_one(file: str, name: str, log_dir: Path | None) -> Any:
    """Worker: load ``file`` and run its scenario ``name`` (the result without its per-tick rows)."""
    from aerohumanoid.mission import signals
    from aerohumanoid.mission.scenarios import load_scenarios, run_scenario

    global _BUSY, _STOPPED
    if _STOPPED:
        raise NotRun(name)
    before = signals.received
    _BUSY = True
    try:
        sf = load_scenarios(file)
        r = run_scenario(sf, next(s for s in sf.scenarios if s.name == name), log_dir=log_dir, keep_rows=False)
    except KeyboardInterrupt:  # outside the runner's own handling: the parent is told
        _STOPPED = True
        raise
    finally:
        _BUSY = False
    _STOPPED = _STOPPED or signals.received != before or stopped_by(r) is not None
    return r
