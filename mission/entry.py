"""The ``mission`` console script's module: importing it takes over the stop signals before anything
else loads.

Until :func:`aerohumanoid.mission.cli.main` installs its own handlers (128 + the signal's number after
cleaning up), Ctrl-C, SIGTERM or SIGHUP ends the process at once with that exit code and one line,
instead of a traceback from whatever module was being imported, or SIGTERM's silent death
(docs/missions.md, "What a run leaves"). One the process ignores stays ignored (``nohup``). Only
``os``, ``signal`` and ``sys`` are imported here and in :mod:`~aerohumanoid.mission.takeover`; the
package's ``__init__`` imports nothing.
"""

from __future__ import annotations

import os
import sys

from aerohumanoid.mission.takeover import before_run, take


def _exit_quietly(signum: int, frame: object) -> None:
    try:
        os.write(2, (before_run(signum) + "\n").encode())
    finally:
        os._exit(128 + signum)


take(_exit_quietly)


def main() -> int:
    """Run the CLI with ``sys.argv``; returns the exit code. Once the command has run, each stop signal
    has its default action again (not this module's "nothing ran")."""
    from aerohumanoid.mission.cli import main as cli_main

    return cli_main(sys.argv[1:], then_default=True)


if __name__ == "__main__":
    sys.exit(main())
