"""A Ctrl-C the interpreter loses, for the tests of the code that must still act on it."""

from __future__ import annotations

import signal


class LostInterrupt:
    """Deleted, it takes a Ctrl-C where Python cannot raise it: a signal handler runs between any two
    bytecodes, also inside a ``__del__`` or a weakref callback (the import system's module locks have
    one; a loaded CI machine hit that), where the exception is printed as "Exception ignored" and lost.
    The handler is whichever is installed: the CLI's before the run, the runner's during it, the sweep's
    while it waits for its runs."""

    def __del__(self) -> None:
        signal.getsignal(signal.SIGINT)(signal.SIGINT, None)
