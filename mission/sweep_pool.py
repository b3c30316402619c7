"""Where a sweep's runs execute (docs/sweeps.md): a pool of local worker processes, or Ray tasks.

Both hand each :class:`~aerohumanoid.mission.sweep.Task` to ``execute_fn`` (normally
:func:`~aerohumanoid.mission.sweep.execute`) and report every run exactly once through ``got``: with
its own row, or with an ``error`` row when its worker died or ran past ``task.timeout`` seconds of
wall time — then the worker is killed (local: the process; Ray: ``ray.cancel(force=True)``) and the
sweep goes on with a fresh one.
"""

from __future__ import annotations

import importlib
import logging
import multiprocessing as mp
import os
import shutil
import signal
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

from aerohumanoid.mission.signals import check
from aerohumanoid.mission.sweep import Task, error_row

Got = Callable[[dict[str, Any]], None]
Execute = Callable[[Task], dict[str, Any]]
SUBPACKAGES = ("mission", "behaviors", "control", "perception", "worlds")
"""The project's packages, shipped to Ray workers (``runtime_env.py_modules``)."""
PRELOAD = ["aerohumanoid.mission.sweep", "aerohumanoid.mission.runner", "aerohumanoid.behaviors.registry",
           "aerohumanoid.perception"]
"""Imported once by the fork server, so a new worker starts fast (not the worlds: PyBullet prints a
banner on import, which a worker sends to /dev/null instead)."""
WAKE = 0.2
"""s, the longest the parent waits for a result before it looks again: at runs past their timeout, and
at a stop signal the interpreter lost."""


def _worker_main(conn: Connection, execute_fn: Execute) -> None:
    """A local worker: run tasks from ``conn`` until it closes. Ctrl-C is the parent's business (it kills
    the workers); ignoring it here keeps the runner from turning it into an 'aborted' run."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    devnull = os.open(os.devnull, os.O_WRONLY)
    for fd in (1, 2):  # C-level prints (PyBullet's banner on stderr) would break the parent's progress bar;
        os.dup2(devnull, fd)  # what a run says is kept in its row and its console.txt
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        conn.send(execute_fn(task))


@dataclass(eq=False)
class _Worker:
    proc: Any
    conn: Connection
    task: Task | None = None
    started: float = 0.0

    def stop(self) -> None:
        if self.proc.is_alive():
            self.proc.kill()
        self.proc.join(5)
        self.conn.close()


def _context() -> Any:
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(PRELOAD)
    return ctx


class _Lazy:
    """The tasks still to send, taken one at a time as they are sent: a ``Sequence`` that makes each
    task when asked for it (``Sweep.run``'s) is never made whole, so a sweep of many runs starts at once."""

    def __init__(self, tasks: Sequence[Task]) -> None:
        self._tasks = tasks
        self._next = 0

    def __len__(self) -> int:
        return len(self._tasks) - self._next

    def popleft(self) -> Task:
        task = self._tasks[self._next]
        self._next += 1
        return task


def run_local(tasks: Sequence[Task], got: Got, *, workers: int, execute_fn: Execute) -> dict[str, Any]:
    """Run ``tasks`` in ``workers`` local processes (one task at a time each); see the module doc."""
    ctx = _context()
    queue = _Lazy(tasks)
    pool: list[_Worker] = []
    info: dict[str, Any] = {"backend": "local", "workers": workers, "restarts": 0}

    def spawn() -> _Worker:
        parent, child = ctx.Pipe()
        proc = ctx.Process(target=_worker_main, args=(child, execute_fn), daemon=True)
        proc.start()
        child.close()
        return _Worker(proc, parent)

    try:
        pool.extend(spawn() for _ in range(min(workers, len(queue))))
        while queue or any(w.task for w in pool):
            for w in pool:
                if w.task is None and queue:
                    w.task, w.started = queue.popleft(), time.monotonic()
                    w.conn.send(w.task)
            busy = [w for w in pool if w.task is not None]
            wait([x for w in busy for x in (w.conn, w.proc.sentinel)], timeout=WAKE)
            check()  # a stop signal Python lost (mission/signals.py): at once, not after the next run
            now = time.monotonic()
            for i, w in enumerate(pool):
                if w.task is None:
                    continue
                row, broken = _collect(w, now)
                if row is None:
                    continue
                w.task = None
                got(row)
                if broken:
                    w.stop()
                    info["restarts"] += 1
                    pool[i] = spawn()
    finally:
        for w in pool:
            try:
                w.conn.send(None)
            except (OSError, ValueError):
                pass
            w.stop()
    return info


def _collect(w: _Worker, now: float) -> tuple[dict[str, Any] | None, bool]:
    """(the row, whether the worker must be replaced), or (None, False) while the run goes on."""
    assert w.task is not None
    wall = now - w.started
    if w.conn.poll():
        try:
            return w.conn.recv(), False
        except (EOFError, OSError):
            pass  # it died while sending or before: say how below
    if not w.proc.is_alive() or w.conn.closed:
        w.proc.join(1)
        code = w.proc.exitcode
        how = f"killed by signal {-code}" if code is not None and code < 0 else f"exit code {code}"
        return error_row(w.task, f"the worker process died ({how}) during the run", wall), True
    if w.task.timeout and wall > w.task.timeout:
        return error_row(w.task, f"hung: no result after {w.task.timeout:g} s of wall time (run timeout); "
                                 "its worker was killed", wall), True
    return None, False


# ---- Ray ------------------------------------------------------------------------------------------


def package_dir(dest: Path) -> Path:
    """A copy of the installed project as one ``aerohumanoid`` package folder under ``dest`` (source and
    data files, no caches), for ``runtime_env.py_modules``: Ray zips it and every worker imports it."""
    root = dest / "aerohumanoid"
    for sub in SUBPACKAGES:
        src = Path(importlib.import_module(f"aerohumanoid.{sub}").__file__ or "").parent
        shutil.copytree(src, root / sub, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info"))
    return root


def requirements() -> list[str]:
    """The project's base dependencies, as installed (``runtime_env.pip``)."""
    from importlib.metadata import PackageNotFoundError, requires

    try:
        reqs = requires("aerohumanoid") or []
    except PackageNotFoundError:
        return []
    return [r.split(";")[0].strip() for r in reqs if "extra ==" not in r]


def runtime_env(dest: Path, pip: bool) -> dict[str, Any]:
    """What Ray workers need to run a mission: the project's code, and (``pip``) its dependencies."""
    env: dict[str, Any] = {"py_modules": [str(package_dir(dest))]}
    if pip:
        env["pip"] = requirements()
    return env


def _where_imported() -> str:
    import aerohumanoid.mission

    return str(Path(aerohumanoid.mission.__file__ or "").parent)


def run_ray(tasks: Sequence[Task], got: Got, *, address: str, pip: bool, execute_fn: Execute,
            warmup_timeout: float = 900.0) -> dict[str, Any]:
    """Run ``tasks`` as Ray tasks on the cluster at ``address`` (what ``ray.init(address=...)`` takes).

    As many tasks are in flight as the cluster has CPUs, so a task starts when it is submitted and its
    deadline counts from then. One warm-up task per CPU first makes every worker set up the runtime
    environment (timed: ``info['setup_s']``) outside any run's timeout."""
    import ray

    info: dict[str, Any] = {"backend": "ray", "address": address}
    with tempfile.TemporaryDirectory(prefix="sweep-ray-env-") as tmp:
        t0 = time.monotonic()
        ray.init(address=address, runtime_env=runtime_env(Path(tmp), pip), log_to_driver=False,
                 logging_level=logging.WARNING)
        try:
            cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
            info["workers"] = cpus
            probe = ray.remote(num_cpus=1)(_where_imported)
            refs = [probe.remote() for _ in range(cpus)]
            ready, _ = ray.wait(refs, num_returns=len(refs), timeout=warmup_timeout)
            if len(ready) < len(refs):
                raise RuntimeError(f"Ray workers did not start within {warmup_timeout:g} s "
                                   "(runtime environment setup?)")
            info["worker_code"] = sorted(set(ray.get(ready)))
            info["setup_s"] = time.monotonic() - t0
            remote = ray.remote(num_cpus=1, max_retries=0)(execute_fn)
            _ray_loop(ray, remote, tasks, got, cpus)
        finally:
            ray.shutdown()
    return info


def _ray_loop(ray: Any, remote: Any, tasks: Sequence[Task], got: Got, cpus: int) -> None:
    queue = _Lazy(tasks)
    flying: dict[Any, tuple[Task, float]] = {}
    try:
        while queue or flying:
            while queue and len(flying) < cpus:
                t = queue.popleft()
                flying[remote.remote(t)] = (t, time.monotonic())
            ready, _ = ray.wait(list(flying), num_returns=1, timeout=WAKE)
            check()
            now = time.monotonic()
            for ref in ready:
                task, start = flying.pop(ref)
                try:
                    row = ray.get(ref)
                except Exception as e:  # the task raised or its worker died
                    row = error_row(task, f"Ray task failed: {type(e).__name__}: {str(e)[:500]}", now - start)
                got(row)
            for ref, (task, start) in list(flying.items()):
                if task.timeout and now - start > task.timeout:
                    ray.cancel(ref, force=True)
                    del flying[ref]
                    got(error_row(task, f"hung: no result after {task.timeout:g} s of wall time (run timeout); "
                                        "its Ray task was cancelled", now - start))
    finally:
        for ref in flying:
            ray.cancel(ref, force=True)
