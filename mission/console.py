"""The console a run prints its progress on (docs/missions.md, "What a run leaves").

A reader that goes away (``mission run … | head``, a terminal closed under the run, stdout on a full
disk) silences the console, never the run: the robot goes on with its mission or its fallback, and
the log and report are written. rich's own Console exits the process on a broken pipe, which would
leave a robot in the air with no report.
"""

from __future__ import annotations

import contextlib
import os
import time

from rich.console import Console


class RunConsole(Console):
    """A rich Console that goes quiet, instead of raising or exiting, once its output cannot be written."""

    def on_broken_pipe(self) -> None:
        self._silence()

    def _check_buffer(self) -> None:
        """Where rich writes what print, log, a status spinner and a progress bar render."""
        try:
            super()._check_buffer()
        except OSError:  # ENOSPC, EIO (a closed terminal), ...: rich hands only a broken pipe on
            del self._buffer[:]
            self._silence()

    def _silence(self) -> None:
        self.quiet = True
        with contextlib.suppress(OSError, ValueError, AttributeError):  # a file with no descriptor keeps it
            fd = self.file.fileno()
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, fd)  # the interpreter's last flush at exit then finds nothing to fail on
            os.close(devnull)


def progress_text(state: str, t: float, t0: float, wall0: float, paused: bool) -> str:
    """The run's progress line: its state, robot time ``t`` and real-time factor since ``t0`` (robot
    time) and ``wall0`` (``time.monotonic``)."""
    wall = time.monotonic() - wall0
    rtf = (t - t0) / wall if wall > 0 else 0.0
    return f"{state}   t = {t:.1f} s   ×{rtf:.1f} real time" + ("   PAUSED" if paused else "")
