"""Under pytest-xdist the real-time tests run at the machine's normal priority and every other test below
it (tests/conftest.py; docs/testing.md, "Running the suite"): a real-time test handed to a lowered
worker, or a CPU-bound one left at the normal priority, fails here."""

from __future__ import annotations

import os

import pytest
from conftest import NICE, REALTIME_GROUPS, realtime_group

WORKER = os.environ.get("PYTEST_XDIST_WORKER")
needs_worker = pytest.mark.skipif(WORKER is None, reason="one process (-n 0): no worker to lower")


def lowered() -> bool:
    """Whether this process runs below the normal priority: SCHED_IDLE, or (without it) niceness NICE."""
    if hasattr(os, "sched_getscheduler") and hasattr(os, "SCHED_IDLE"):
        if os.sched_getscheduler(0) == os.SCHED_IDLE:
            return True
    return os.nice(0) >= NICE


@needs_worker
def test_a_cpu_bound_test_runs_below_the_real_time_ones():
    assert lowered()


@needs_worker
@pytest.mark.realtime
def test_a_real_time_test_runs_at_the_normal_priority(request):
    assert realtime_group(request.node) in REALTIME_GROUPS
    assert not lowered()
    if hasattr(os, "sched_getscheduler"):
        assert os.sched_getscheduler(0) == os.SCHED_OTHER
