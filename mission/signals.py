"""Signals that stop a run like Ctrl-C (docs/missions.md, "Operator control")."""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from aerohumanoid.mission import takeover

_pending: list[int] = []

received = 0
"""How many stop signals this process's handlers here have taken (a worker asks whether one came during
a run that ended before its first step, whose report then names none: mission/scenario_pool.py)."""


def _remember(signum: int, frame: Any) -> None:
    global received
    received += 1
    _pending.append(signum)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _interrupt(signum: int) -> KeyboardInterrupt:
    """The KeyboardInterrupt of ``signum``: Ctrl-C's has no argument, another's its name."""
    return KeyboardInterrupt(*(() if signum == signal.SIGINT else (signal.Signals(signum).name,)))


def raise_as_interrupt(signum: int, frame: Any) -> None:
    """A handler that raises the signal's KeyboardInterrupt, for SIGTERM and SIGHUP as for Ctrl-C."""
    raise _interrupt(signum)


def what_stopped(e: KeyboardInterrupt) -> str:
    """What a stop signal's KeyboardInterrupt says stopped the run: ``stopped by SIGTERM``, or Ctrl-C."""
    return f"stopped by {e.args[0]}" if e.args and str(e.args[0]).startswith("SIG") else "interrupted (Ctrl-C)"


def stop_message(text: str) -> bool:
    """Whether ``text`` is what :func:`what_stopped` says (a step a stop signal aborted, in a report)."""
    return text.startswith(("interrupted (Ctrl-C)", "stopped by SIG"))


def _raise_pending() -> None:
    if _pending:
        signum = _pending[0]
        _pending.clear()
        raise _interrupt(signum)


_held: set[int] = set()
"""The signals :func:`hold` took; :func:`release` gives each :func:`raise_as_interrupt`."""


def hold() -> None:
    """From now until :func:`release`, Ctrl-C, SIGTERM and SIGHUP are remembered, not acted on (one the
    process ignores stays ignored), and from then on each raises its KeyboardInterrupt. The CLI holds
    them from the moment its run starts until the runner is inside the code that handles them, so no
    stop signal falls between the two and ends a started run without its landing or its report
    (SIGTERM's default action: the process killed; the CLI's own before the run: "nothing ran")."""
    if _main_thread():
        _pending.clear()
        for sig in takeover.heeded():
            if signal.getsignal(sig) is not _remember:
                signal.signal(sig, _remember)
                _held.add(sig)


def release(quietly: bool = False) -> None:
    """Each held signal gets its handler back (Ctrl-C: KeyboardInterrupt); one that came while held is
    raised here (idempotent), or, ``quietly``, dropped (the run never started). One whose handler is
    another's by now (the runner's) stays held."""
    if _main_thread():
        for sig in [s for s in _held if signal.getsignal(s) is _remember]:
            signal.signal(sig, raise_as_interrupt)
            _held.discard(sig)
    if quietly:
        _pending.clear()
    _raise_pending()


@contextmanager
def held() -> Iterator[None]:
    """The block runs to its end whatever stop signal arrives (it is raised after the block): the
    log and the report are written even when Ctrl-C or SIGTERM comes while they are."""
    if not _main_thread():
        yield
        return
    old = {sig: signal.signal(sig, _remember) for sig in takeover.signal_numbers()}
    _pending.extend(_untaken)  # one the gate kept after the run's last tick (Gate): raised after the block
    _untaken.clear()
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        _pending[:] = [s for s in _pending if old[s] is not signal.SIG_IGN]  # ignored stays ignored
    _raise_pending()


_untaken: list[int] = []
"""Stop signals raised as KeyboardInterrupt during a run that the runner has not taken yet (:func:`taken`).
Python runs a signal handler between any two bytecodes, also inside a weakref callback or a ``__del__``,
where the exception is printed ("Exception ignored in ...") and lost; :func:`check` raises it again."""


def taken(e: KeyboardInterrupt) -> str:
    """The runner has caught ``e``: what stopped the run, for its report. Only the signal it took is
    dropped: another, kept as it was being caught, is still raised by the next :func:`check`."""
    del _untaken[:1]
    return what_stopped(e)


def check() -> None:
    """Raise again a stop signal that Python lost (see :data:`_untaken`); the runner calls it every tick."""
    if _untaken:
        raise _interrupt(_untaken[0])


_deferring = 0
"""How many :func:`defer` blocks are open (they nest)."""


class Gate:
    """Whether a stop signal is raised where it lands (``shut`` False) or kept for :func:`check`.

    The runner shuts it with a plain attribute store, which Python never interrupts to run a signal
    handler (it runs them only at calls and backward jumps), so the few instructions of its loop
    that lie outside every ``try`` (the back edge between two ticks, an ``except`` clause's own
    lines) keep a stop signal for the next tick's :func:`check` instead of letting it escape the
    run, which would end it with no fallback and no report."""

    __slots__ = ("shut",)

    def __init__(self) -> None:
        self.shut = False


GATE = Gate()


def defer() -> None:
    """From now until the matching :func:`resume`, a stop signal of the run (:func:`stop_signals`) is kept,
    not raised: for a few lines that must not be cut in two (a tick's row reaching the log and every
    observer; a write to the record's pipe and the note of what it took). Two integer updates; the
    handler runs in the main thread, whatever thread the OS gave the signal to."""
    global _deferring
    _deferring += 1


def resume() -> None:
    """End a :func:`defer`; the last one open raises what came meanwhile."""
    global _deferring
    _deferring -= 1
    if not _deferring:
        check()


def dropping(kind: type[BaseException], hook: Any) -> Any:
    """``sys.unraisablehook`` that passes everything to ``hook`` but an exception of ``kind``: one a signal
    handler raised where Python cannot raise it (see :data:`_untaken`), printed with a traceback and
    lost; the caller has kept the signal and acts on it (:func:`check`, the CLI's check before a run)."""

    def unraisable(u: Any) -> None:
        if not isinstance(u.exc_value, kind):
            hook(u)

    return unraisable


@contextmanager
def stop_signals(gated: bool = False) -> Iterator[Gate]:
    """Ctrl-C, SIGTERM and SIGHUP raise KeyboardInterrupt while a run is on (main thread only), and one
    that Python lost is raised again by :func:`check`. One the process ignores stays ignored: ``nohup``'s
    SIGHUP, a sweep worker's Ctrl-C (the parent stops the sweep; mission/sweep_pool.py). ``gated``: the
    :class:`Gate` is shut until the caller opens it, inside its ``try`` (the runner). It yields the gate
    the caller sets: :data:`GATE`, or off the main thread one nothing reads (so a run in a thread never
    opens the gate of the main thread's). One kept but not acted on when the block ends (it came as
    the block's last lines ran) is raised as KeyboardInterrupt once the handlers before it are back."""
    if threading.current_thread() is not threading.main_thread():
        yield Gate()
        return

    def stop(signum: int, frame: Any) -> None:
        global received
        received += 1
        _untaken.append(signum)
        if not _deferring and not GATE.shut:  # else resume() or check() raises it
            raise _interrupt(signum)

    _untaken.clear()
    GATE.shut = gated
    old = {sig: signal.signal(sig, stop) for sig in takeover.heeded()}
    hook = sys.unraisablehook
    sys.unraisablehook = dropping(KeyboardInterrupt, hook)
    ended = False
    try:
        yield GATE
        ended = True
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        sys.unraisablehook = hook
        left = _untaken[:1] if ended else []  # kept (the gate) as the block ended, and acted on by nobody
        _untaken.clear()
        GATE.shut = False
    if left:  # not lost: raised as one in the block would have been (the CLI says the run had ended)
        raise _interrupt(left[0])
