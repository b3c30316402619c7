"""The CSV log: one row per control tick (docs/missions.md, "What a run leaves").

The file is locked while a run writes it (another live run that asks for the same log is refused,
:class:`LogBusy`), emptied only once the run starts (:meth:`LogWriter.begin`), written in batches
of :data:`FLUSH_ROWS` rows (so it can be followed while the run goes on) and at close, each row
formatted in one ``%`` operation compiled for its cells' types (the csv module's per-cell cost was
most of a row's), and a write that fails (disk full, file too large) stops logging without stopping
the mission: the runner reports it and the run exits 1.
"""

from __future__ import annotations

import csv
import fcntl
import io
import os
import stat
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from aerohumanoid.mission.backend import LOG_COLUMNS

FLUSH_ROWS = 10
"""Rows buffered between writes to the file: 0.1 s of a 100 Hz run, so the log can be followed."""


class LogBusy(OSError):
    """Another live run holds the log file."""


class LogWriter:
    """CSV log at ``path``; the folder is created if missing. Raises :class:`LogBusy` or OSError."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # Open without truncating, lock, then truncate: a live run's log is never emptied by another.
        self._created = not self.path.exists()
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise LogBusy(f"{self.path} is being written by another run") from None
        self._regular = stat.S_ISREG(os.fstat(fd).st_mode)
        self._begun = False
        """Whether the file has been emptied for this run (:meth:`begin`): not before the run starts, so a
        run refused or interrupted before it leaves an earlier run's log as it was."""
        self._fd: int | None = fd
        self._buffer = io.StringIO()
        self._writer: Any = csv.writer(self._buffer, lineterminator="\n")
        self._rows = 0
        self._kinds: tuple[type, ...] = ()
        """The cell types the row format was compiled for (:meth:`_compile`)."""
        self._convert: list[int] = []
        self._texts: list[int] = []
        self._format = ""
        self.columns: list[str] = []
        self.error: str | None = None
        """Why logging stopped (None while it works)."""

    def write(self, row: Mapping[str, Any]) -> None:
        if self._fd is None:
            return
        if not self.columns:
            self.columns = [*LOG_COLUMNS, *(k for k in row if k not in LOG_COLUMNS)]
            self._writer.writerow(self.columns)
        vals = [row.get(c) for c in self.columns]
        kinds = tuple(map(type, vals))
        if kinds != self._kinds:
            self._compile(kinds)
        for i in self._convert:
            vals[i] = _cell(vals[i])
        for i in self._texts:
            if _QUOTED.intersection(vals[i]):  # needs the csv module's quoting: this row the slow way
                self._writer.writerow([_fast_cell(v) for v in vals])
                break
        else:
            self._buffer.write(self._format % tuple(vals))
        self._rows += 1
        if self._rows % FLUSH_ROWS == 0:
            self.flush()

    def _compile(self, kinds: tuple[type, ...]) -> None:
        """The row format for these cell types: a float is ``%.9g`` (as :func:`_cell` writes it), a
        string as it is (unless it needs quoting), anything else through :func:`_cell`."""
        self._kinds = kinds
        self._convert = [i for i, k in enumerate(kinds) if not _is_float(k) and k is not str]
        self._texts = [i for i, k in enumerate(kinds) if not _is_float(k)]
        self._format = ",".join("%.9g" if _is_float(k) else "%s" for k in kinds) + "\n"

    def begin(self) -> None:
        """Empty the file for this run (the run has started); the first write does it if nobody has."""
        if self._fd is None or self._begun:
            return
        self._begun = True
        if self._regular:
            try:
                os.ftruncate(self._fd, 0)
            except OSError as e:
                self.error = f"writing the log {self.path} failed: {e.strerror or e}; logging stopped"
                self._close_fd()

    def flush(self) -> None:
        """Write the buffered rows; on failure stop logging and keep the reason in ``error``."""
        if self._fd is None:
            return
        if not self._begun and not self._buffer.tell():
            return  # nothing to write, and the run has not started: an earlier log stays as it was
        self.begin()  # idempotent
        if self._fd is None:
            return
        data = self._buffer.getvalue().encode("utf-8")
        self._buffer.seek(0)
        self._buffer.truncate()
        try:
            view = memoryview(data)
            while view:
                n = os.write(self._fd, view)
                view = view[n:]
        except OSError as e:
            self.error = f"writing the log {self.path} failed: {e.strerror or e}; logging stopped"
            self._close_fd()

    def close(self) -> None:
        self.flush()
        self._close_fd()

    def discard(self) -> None:
        """Close without writing; remove the file if this writer created it (a run that never started: an
        earlier run's log at the path is left as it was)."""
        self._buffer = io.StringIO()
        self._close_fd()
        if self._created and self._rows == 0:
            self.path.unlink(missing_ok=True)

    def _close_fd(self) -> None:
        if self._fd is not None:
            try:
                os.close(self._fd)  # releases the lock
            except OSError:
                pass
            self._fd = None


_QUOTED = frozenset(',"\r\n')
"""Characters that make the csv module quote a cell."""


def _is_float(kind: type) -> bool:
    return issubclass(kind, float)


def _fast_cell(v: Any) -> str:
    """:func:`_cell`, with the common types first (a row is mostly floats)."""
    t = type(v)
    if t is float:
        return f"{v:.9g}"
    if t is str:
        return v
    return _cell(v)


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(int(v))
    if isinstance(v, float):
        return f"{v:.9g}"
    if hasattr(v, "value") and isinstance(v.value, str):  # str enums (Mode) → their value
        return v.value
    return str(v)
