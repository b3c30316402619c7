"""Slow work a behaviour starts and keeps ticking past: an arm plan of tens to hundreds of ms that the
100 Hz control tick must not wait on (docs/behaviors.md, "Slow work").

The work runs on a thread of its own. The behaviour gives its own robot-time clock (``self.elapsed``)
when it starts the work and each tick it asks whether it is ready; it is ready no sooner than
``allowance`` s of that clock after it started, and then once it is done:

- on a wall-clock backend (the robot: ``ctx.wall_clock``) the tick never waits for it; work done
  past its allowance is taken at the first tick after it is done, and :attr:`Background.overrun`
  says by how much;
- in simulation, which runs faster than real time, the tick at the allowance waits for the work if
  it is not done yet. The result is then taken at the same tick whatever the machine's speed, so
  a seed's run is the same every time, and the robot standing still meanwhile is what it does on
  the robot (which the allowance is chosen to cover).

Python runs one thread at a time: a simulation's loop, busy in PyBullet, leaves the work little of
the CPU until the tick at the allowance waits for it; the robot's loop sleeps to each deadline and
leaves it the CPU between ticks (it took 0.29 s beside a loop sleeping 5 ms a tick, 0.16-0.37 s
alone, for pick's plan on the 2-core development machine).

The thread is a daemon: work a behaviour leaves behind (the step aborted mid-plan) finishes on its
own, unread, and never holds the process up at exit. The work must not touch the robot; it reads
only what it was given.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")

_EPS = 1e-9
"""s, tolerance on the robot-time clock (k dt sums)."""


class Background(Generic[T]):
    """``work()`` on a thread of its own, taken at ``allowance`` s of robot time or later (module doc)."""

    def __init__(self, work: Callable[[], T], allowance: float, *, wall_clock: bool, name: str,
                 now: float) -> None:
        self.allowance = allowance
        """s of robot time the work is given before the behaviour takes it."""
        self.wall_clock = wall_clock
        self.started = now
        """The behaviour's clock when the work started."""
        self.overrun = 0.0
        """s of robot time past the allowance the behaviour waited for the work (wall-clock backends)."""
        self._work = work
        self._done = threading.Event()
        self._value: T | None = None
        self._error: BaseException | None = None
        self._taken = False
        """Whether :meth:`ready` has said yes (the overrun is counted then)."""
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            self._value = self._work()
        except BaseException as e:  # handed to the behaviour by result(), on its own thread
            self._error = e
        finally:
            self._done.set()

    def ready(self, now: float) -> bool:
        """Whether the behaviour may take the result now, its clock reading ``now`` (in simulation, the
        tick at the allowance waits for the work here)."""
        elapsed = now - self.started
        if elapsed + _EPS < self.allowance:
            return False
        if not self._done.is_set():
            if self.wall_clock:
                return False
            self._done.wait()
        if not self._taken:
            self._taken = True
            self.overrun = max(0.0, elapsed - self.allowance) if self.wall_clock else 0.0
        return True

    def result(self) -> T:
        """The work's value, or its exception raised here; only once :meth:`ready`."""
        if not self._done.is_set():
            raise RuntimeError("the background work is not done yet")
        if self._error is not None:
            raise self._error
        return self._value  # type: ignore[return-value]


__all__ = ["Background"]
