"""Shared fixtures."""

from __future__ import annotations

import os
import signal
import warnings
from pathlib import Path
from typing import Any

import pytest

from aerohumanoid.behaviors.base import Args, Behavior
from aerohumanoid.behaviors.registry import BEHAVIORS


class HopArgs(Args):
    height: float = 0.1


class Hop(Behavior):
    """A behaviour the language knows but the version does not run (the state every new one starts in)."""

    name = "hop"
    Args = HopArgs
    summary = "Jump on both feet."
    implemented = False
    issue = "a future issue"


@pytest.fixture
def pending_behavior(monkeypatch: pytest.MonkeyPatch) -> type[Behavior]:
    """Registers ``hop``, a known but not implemented behaviour, for the test's duration."""
    monkeypatch.setitem(BEHAVIORS, "hop", Hop)
    return Hop


@pytest.fixture(autouse=True, scope="session")
def _design_cache(tmp_path_factory: pytest.TempPathFactory) -> object:
    """The clutch design's disk cache (control/design_cache.py) in a folder of the session, never the
    user's (also for the `mission` processes tests start); tests of the cache use their own."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("AEROHUMANOID_CACHE_DIR", str(tmp_path_factory.mktemp("design-cache")))
        yield


# ---- running the suite in parallel (pytest-xdist; docs/testing.md, "Running the suite") -------------

REALTIME_GROUPS = {"realtime-missions": ("test_sitl_missions", "test_sweep_ray"), "realtime-link": ()}
"""The xdist groups of the tests marked ``sitl`` or ``realtime`` (they run in real time, or start many
processes of their own), by test module; a module not listed goes in the group listed with none. Each
group's worker runs it one test after another, at the machine's normal priority; every other test runs
below them (:func:`lower_priority`, :func:`pytest_runtest_setup`), in the workers beside. The long
missions over the wire and the Ray sweep (87 s on a quiet machine) in one, the link's and the
failsafes' tests (71 s) in the other."""

NICE = 19
"""Where the OS has no SCHED_IDLE: the niceness of a worker once it runs a test that is not real-time."""


def lower_priority() -> str:
    """Put this process (and what it starts) below every normal one: Linux's SCHED_IDLE policy, whose
    weight is a fifth of niceness 19's, and which a normal task that wakes (a SITL's tick, a runner's)
    preempts at once; elsewhere niceness NICE. Returns which. For good: an unprivileged process cannot
    go back."""
    if hasattr(os, "sched_setscheduler") and hasattr(os, "SCHED_IDLE"):
        try:
            os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
            return "SCHED_IDLE"
        except OSError:
            pass
    os.nice(NICE)
    return f"niceness {NICE}"


_DEFAULT_REALTIME_GROUP = next(g for g, modules in REALTIME_GROUPS.items() if not modules)


def realtime_group(item: pytest.Item) -> str | None:
    """The real-time group of a test, None for one that is not marked ``sitl`` or ``realtime``."""
    if not any(item.get_closest_marker(m) is not None for m in ("sitl", "realtime")):
        return None
    module = item.path.stem
    return next((g for g, modules in REALTIME_GROUPS.items() if module in modules), _DEFAULT_REALTIME_GROUP)


@pytest.hookimpl(tryfirst=True)  # before xdist reads the groups
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if (group := realtime_group(item)) is not None:
            assert item.get_closest_marker("xdist_group") is None, f"{item.nodeid}: in two xdist groups"
            item.add_marker(pytest.mark.xdist_group(group))


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int | None:
    """``-n auto``: a worker per core for the CPU-bound tests, and one more for each real-time group, whose
    tests mostly wait on the wall clock (PYTEST_XDIST_AUTO_NUM_WORKERS still overrides it)."""
    if os.environ.get("PYTEST_XDIST_AUTO_NUM_WORKERS"):
        return None  # xdist's own reading of it
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return cores + len(REALTIME_GROUPS)


@pytest.hookimpl(tryfirst=True)  # before xdist's own
def pytest_xdist_make_scheduler(config: pytest.Config, log: Any) -> Any:
    """``--dist loadgroup`` (pyproject's addopts), with the real-time groups handed out before any other
    test, so that their workers run them at the normal priority (:func:`pytest_runtest_setup`)."""
    if config.getvalue("dist") != "loadgroup":
        return None
    from xdist.scheduler import LoadGroupScheduling

    class RealtimeFirst(LoadGroupScheduling):
        def _assign_work_unit(self, node: Any) -> None:
            for group in REALTIME_GROUPS:
                if group in self.workqueue:
                    self.workqueue.move_to_end(group, last=False)
            super()._assign_work_unit(node)

    return RealtimeFirst(config, log)


_LOWERED: list[str] = []


def pytest_runtest_setup(item: pytest.Item) -> None:
    """An xdist worker lowers its priority (:func:`lower_priority`) before its first test that is not
    real-time, for good. xdist hands out the real-time groups first (:func:`pytest_xdist_make_scheduler`),
    so their workers run them before anything else; a real-time test that comes to a worker already
    lowered is warned about, for its deadlines are then at risk."""
    if os.environ.get("PYTEST_XDIST_WORKER") is None or not hasattr(os, "nice"):
        return  # one process (-n 0): nothing beside it to make way for
    if realtime_group(item) is None:
        if not _LOWERED:
            _LOWERED.append(lower_priority())
    elif _LOWERED:
        warnings.warn(f"{item.nodeid}: a real-time test ran at {_LOWERED[0]}, after a CPU-bound test in the "
                      "same worker (tests/conftest.py, REALTIME_GROUPS)", stacklevel=1)


_FUZZ_CASES: list[int] = []


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    """Sums the fuzzers' case counts (tests/test_fuzz_missions.py), which a worker sends in its reports."""
    if report.when == "teardown":
        _FUZZ_CASES.extend(int(v) for k, v in report.user_properties if k == "fuzz_cases")


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    if _FUZZ_CASES:
        terminalreporter.write_line(f"fuzzer: {sum(_FUZZ_CASES)} cases checked")


def _bytecode_for_subprocesses() -> None:
    """With ``PYTHONDONTWRITEBYTECODE`` set (a clean clone on a machine that sets it), every ``mission``
    process a test starts compiled the whole package again. The test processes' children write their
    bytecode as Python does by default (``__pycache__``, ignored by git), so that the next one reads
    it. (A ``PYTHONPYCACHEPREFIX`` of their own was slower: it hides the installed libraries' bytecode,
    and numpy, scipy and matplotlib were compiled again.)"""
    os.environ.pop("PYTHONDONTWRITEBYTECODE", None)


def _hear_ctrl_c() -> None:
    """A suite started in a script's background (``pytest &``) inherits an ignored Ctrl-C, and the runner
    keeps a stop signal the process ignores ignored (``nohup``): the tests that stop a run of their own
    with SIGINT then waited for ever. The test processes hear it as usual (the product's keeping of an
    ignored one is tested in processes of their own, tests/test_stop_before_run.py)."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.hookimpl(tryfirst=True)  # before the tmp_path plugin reads the option
def pytest_configure(config: pytest.Config) -> None:
    """An xdist worker's temporary folders go in ``<basetemp>/gwN``, not ``<basetemp>/popen-gwN``: a Unix
    socket path has at most 107 bytes, and a run's control socket lives under its test's tmp_path
    (tests/test_control.py); xdist's longer name took it past the limit."""
    _hear_ctrl_c()
    _bytecode_for_subprocesses()
    worker = getattr(config, "workerinput", {}).get("workerid")
    basetemp = config.option.basetemp
    if worker and basetemp and Path(basetemp).name == f"popen-{worker}":
        config.option.basetemp = str(Path(basetemp).with_name(worker))
