"""The ``mission`` console script's module: importing it takes over the stop signals before anything
else loads.

Until :func:`aerohumanoid.mission.cli.main` installs its own handlers (128 + the signal's number after
cleaning up), Ctrl-C, SIGTERM or SIGHUP ends the process at once with that exit code and one line,
instead of a traceback from whatever module was being imported, or SIGTERM's silent death
(docs/missions.md, "What a run leaves"). One the process ignores stays ignored (``nohup``). Only
``os``, ``signal`` and ``sys`` are imported here; the package's ``__init__`` imports nothing.
"""

from __future__ import annotations

import os
import signal
import sys

EXIT_INTERRUPTED = 130


def _exit_quietly(signum: int, frame: object) -> None:
    what = b"interrupted" if signum == signal.SIGINT else b"stopped by " + signal.Signals(signum).name.encode()
    try:
        os.write(2, b"mission: " + what + b" before the run started; nothing ran\n")
    finally:
        os._exit(128 + signum)


_TAKEN: list[int] = []
"""The signals this module took."""

def _take_stop_signals() -> None:
    if "multiprocessing.spawn" in sys.modules:  # a worker multiprocessing spawned (a scenario's, a sweep's):
        return  # it imports the parent's main module again, this one or the script that imports it
    try:
        signal.signal(signal.SIGINT, _exit_quietly)
        _TAKEN.append(signal.SIGINT)
        for name in ("SIGTERM", "SIGHUP"):  # mission/signals.py's STOP_SIGNALS, not imported here
            if hasattr(signal, name) and signal.getsignal(getattr(signal, name)) is not signal.SIG_IGN:
                signal.signal(getattr(signal, name), _exit_quietly)
                _TAKEN.append(getattr(signal, name))
    except ValueError:  # imported outside the main thread: not the console script
        pass


_take_stop_signals()


def main() -> int:
    """Run the CLI with ``sys.argv``; returns the exit code."""
    from aerohumanoid.mission.cli import main as cli_main

    code = cli_main(sys.argv[1:])
    for sig in _TAKEN:  # the command has run: not "nothing ran" any more, but each signal's own action
        signal.signal(sig, signal.SIG_DFL)
    return code


if __name__ == "__main__":
    sys.exit(main())
