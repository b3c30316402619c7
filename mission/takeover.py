"""Taking the stop signals and the standard streams over, for the console script before anything
else loads (mission/entry.py) and for the command (mission/cli.py). The standard library's ``os``,
``signal`` and ``sys`` only: it is imported first."""

from __future__ import annotations

import os
import signal
import sys

STOP_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")
"""The signals that stop a command or its run: Ctrl-C, and those that act like it."""


def signal_numbers() -> list[int]:
    """The stop signals this platform has, as numbers."""
    return [getattr(signal, n) for n in STOP_SIGNALS if hasattr(signal, n)]


def heeded() -> list[int]:
    """The stop signals the process does not ignore (``nohup``'s SIGHUP, a script's background job's
    Ctrl-C stay ignored by whatever takes the others)."""
    return [sig for sig in signal_numbers() if signal.getsignal(sig) is not signal.SIG_IGN]


def before_run(signum: int) -> str:
    """The line that says a stop signal ended the command before its run started."""
    what = "interrupted" if signum == signal.SIGINT else f"stopped by {signal.Signals(signum).name}"
    return f"mission: {what} before the run started; nothing ran"


def take(handler: object) -> dict[int, object]:
    """Give each stop signal the process does not ignore (:func:`heeded`) ``handler``; each taken → its
    handler before. Nothing off the main thread
    or in a worker multiprocessing spawned (it imports the parent's main module again: mission/entry.py,
    or the console script that imports it), whose signals are its pool's."""
    taken: dict[int, object] = {}
    if "multiprocessing.spawn" in sys.modules:
        return taken
    try:
        for sig in heeded():
            taken[sig] = signal.signal(sig, handler)  # type: ignore[arg-type]
    except ValueError:  # not the main thread: not the console script
        pass
    return taken


def open_closed_stdio() -> None:
    """A standard stream the command was started without (``mission run m.yaml >&-``) is the null device:
    Python had made it None (an internal error at the first print), and the descriptor, free, would
    have gone to the next file opened (the log), where a child process's output would then land."""
    for fd, name in ((0, "stdin"), (1, "stdout"), (2, "stderr")):
        try:
            os.fstat(fd)
            continue
        except OSError:
            pass
        null = os.open(os.devnull, os.O_RDWR)
        if null != fd:
            os.dup2(null, fd)
            os.close(null)
        if getattr(sys, name) is None:
            setattr(sys, name, open(fd, "r" if fd == 0 else "w", closefd=False))  # noqa: SIM115 - for the process


def give_back(previous: dict[int, object], default: bool) -> None:
    """Give each taken signal its handler before (``default``: its default action), with the signals
    blocked meanwhile: one that comes is acted on by the handler given back, not by one on its way out."""
    sigs = set(previous)
    signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    try:
        for sig, handler in previous.items():
            signal.signal(sig, signal.SIG_DFL if default else handler)  # type: ignore[arg-type]
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, sigs)
