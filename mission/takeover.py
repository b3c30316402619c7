"""Taking the stop signals over, for the console script before anything else loads
(mission/entry.py) and for the command (mission/cli.py). The standard library's ``signal`` and
``sys`` only: it is imported first."""

from __future__ import annotations

import signal
import sys

STOP_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")
"""The signals that stop a command or its run: Ctrl-C, and those that act like it."""


def before_run(signum: int) -> str:
    """The line that says a stop signal ended the command before its run started."""
    what = "interrupted" if signum == signal.SIGINT else f"stopped by {signal.Signals(signum).name}"
    return f"mission: {what} before the run started; nothing ran"


def take(handler: object) -> dict[int, object]:
    """Give each stop signal the process does not ignore ``handler`` (``nohup``'s SIGHUP, a script's
    background job's Ctrl-C stay ignored); each taken → its handler before. Nothing off the main thread
    or in a worker multiprocessing spawned (it imports the parent's main module again: mission/entry.py,
    or the console script that imports it), whose signals are its pool's."""
    taken: dict[int, object] = {}
    if "multiprocessing.spawn" in sys.modules:
        return taken
    try:
        for sig in (getattr(signal, n) for n in STOP_SIGNALS if hasattr(signal, n)):
            if signal.getsignal(sig) is not signal.SIG_IGN:
                taken[sig] = signal.signal(sig, handler)  # type: ignore[arg-type]
    except ValueError:  # not the main thread: not the console script
        pass
    return taken
