"""A ``mission`` process signalled at a chosen moment: the console script's module, started, imported,
then sent a signal (tests/test_cli.py, tests/test_stop_before_run.py)."""

from __future__ import annotations

import subprocess
import sys
import time

_CHILD = ("import signal, sys\n"
          "if sys.argv[1] == 'ignore-hup': signal.signal(signal.SIGHUP, signal.SIG_IGN)  # nohup's\n"
          "import aerohumanoid.mission.entry as entry\n"
          "sys.stdout.write('ready\\n'); sys.stdout.flush()\n"
          "sys.argv = ['mission', *sys.argv[2:]]\n"
          "sys.exit(entry.main())\n")


def signal_after(sig: int, delay: float, *argv: str, ignore_hup: bool = False) -> subprocess.CompletedProcess:
    """Start the console script's module, wait until it is imported, send ``sig`` ``delay`` s later."""
    p = subprocess.Popen([sys.executable, "-c", _CHILD, "ignore-hup" if ignore_hup else "-", *argv],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout is not None and p.stdout.readline() == "ready\n"
    time.sleep(delay)
    p.send_signal(sig)
    out, err = p.communicate(timeout=60)
    return subprocess.CompletedProcess(p.args, p.returncode, out, err)
