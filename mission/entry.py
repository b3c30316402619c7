"""The ``mission`` console script's module: importing it takes over Ctrl-C before anything else loads.

Until :func:`aerohumanoid.mission.cli.main` installs its own handler (exit 130 after cleaning up),
Ctrl-C ends the process at once with exit 130 and one line, instead of a traceback from whatever
module was being imported (docs/missions.md, "What a run leaves"). Only ``os``, ``signal`` and ``sys`` are
imported here; the package's ``__init__`` imports nothing.
"""

from __future__ import annotations

import os
import signal
import sys

EXIT_INTERRUPTED = 130


def _exit_quietly(signum: int, frame: object) -> None:
    os.write(2, b"mission: interrupted before the run started; nothing ran\n")
    os._exit(EXIT_INTERRUPTED)


try:
    signal.signal(signal.SIGINT, _exit_quietly)
except ValueError:  # imported outside the main thread: not the console script
    pass


def main() -> int:
    """Run the CLI with ``sys.argv``; returns the exit code."""
    from aerohumanoid.mission.cli import main as cli_main

    return cli_main(sys.argv[1:])


if __name__ == "__main__":
    sys.exit(main())
