"""Output paths checked before anything runs (docs/missions.md, "What a run leaves").

Every file a command will write (``mission run``'s log and report, a recording, a plot, a diagram)
is probed first: it must be a regular file or creatable, and writable for real (a test file is
created, written and removed where none exists; an existing file gets a test line appended and is cut
back to its length), and no output may be an input or another output, also
through a symlink or hard link. A problem is a message, and the command ends with exit 2 before the
robot moves.

Standard output is watched while a command runs (:class:`StandardOutput`): a write of it that fails
(a full disk, ``/dev/full``) is one line and exit 1, a closed pipe (``| head``) ends the command
quietly, never a traceback or an "internal error" (mission/cli.py, ``_main``).
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import sys
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import Any

_PROBE = b"aerohumanoid write test\n" * 4


def probe(path: Path) -> str | None:
    """Why a file cannot be written at ``path`` (missing folders are created), or None."""
    if str(path) == "" or str(path) == ".":
        return "the path is empty"
    try:
        st = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        st = None
    except OSError as e:
        return e.strerror or str(e)
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            return "it is a directory"
        if not stat.S_ISREG(st.st_mode):
            return "it is not a regular file (a device, pipe or socket)"
        try:  # append a test line, then cut the file back to its length: the content stays
            fd = os.open(path, os.O_WRONLY | os.O_APPEND)
            try:
                size = os.fstat(fd).st_size
                try:
                    if os.write(fd, _PROBE) != len(_PROBE):
                        return "the file system took only part of a write"
                finally:
                    os.ftruncate(fd, size)
            finally:
                os.close(fd)
        except OSError as e:
            return e.strerror or str(e)
        return None
    if any(parent.exists() and not parent.is_dir() for parent in path.parents):
        return "a folder on its path is a file"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    except OSError as e:
        return e.strerror or str(e)
    try:
        try:
            if os.write(fd, _PROBE) != len(_PROBE):
                return "the file system took only part of a write"
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError as e:
        return e.strerror or (errno.errorcode.get(e.errno or 0) or str(e))
    finally:
        try:
            os.unlink(path)
        except OSError:
            pass
    return None


def same_file(a: Path, b: Path) -> bool:
    """Whether ``a`` and ``b`` are one file: the same inode if both exist (hard links, symlinks), else
    the same real path (symlinked folders resolved)."""
    try:
        if os.path.exists(a) and os.path.exists(b):
            return os.path.samefile(a, b)
    except OSError:
        pass
    return os.path.normcase(os.path.realpath(a)) == os.path.normcase(os.path.realpath(b))


def check_outputs(inputs: Mapping[str, str | Path], outputs: Mapping[str, str | Path],
                  unprobed: Collection[str] = ()) -> str | None:
    """The first problem with ``outputs`` (what → path) given ``inputs`` (what → path), or None.

    ``what`` names the option in the message (``"--log"``, ``"the mission file"``). Outputs named in
    ``unprobed`` are checked against the others but not written to (one whose appearing is a signal)."""
    outs = {what: Path(p) for what, p in outputs.items()}
    for what, p in outputs.items():
        if str(p).strip() == "":
            return f"{what}: the path is empty"
    for what, path in outs.items():
        for in_what, in_path in inputs.items():
            if same_file(path, Path(in_path)):
                return f"{what} {path} is {in_what} ({in_path}): writing it would destroy it"
    seen: list[tuple[str, Path]] = []
    for what, path in outs.items():
        for other_what, other in seen:
            if same_file(path, other):
                return f"{what} and {other_what} are the same file ({path}): one would overwrite the other"
        seen.append((what, path))
    for what, path in outs.items():
        problem = None if what in unprobed else probe(path)
        if problem:
            return f"cannot write {what} {path}: {problem}"
    return None


class StandardOutput:
    """``sys.stdout`` while a command runs (``with StandardOutput() as out:``): the same stream, which
    keeps the error a write or flush of it raised, so that :meth:`failure` tells a full disk or a
    closed pipe there from a bug."""

    def __init__(self) -> None:
        self.stream: Any = sys.stdout
        self.error: OSError | None = None

    def write(self, text: str) -> int:
        try:
            return int(self.stream.write(text))
        except OSError as e:
            self.error = e
            raise

    def flush(self) -> None:
        try:
            self.stream.flush()
        except OSError as e:
            self.error = e
            raise

    def __getattr__(self, name: str) -> Any:  # isatty, fileno, encoding, ...: the stream's own
        return getattr(self.stream, name)

    def __enter__(self) -> StandardOutput:
        sys.stdout = self  # type: ignore[assignment]
        return self

    def __exit__(self, *exc: object) -> None:
        if sys.stdout is self:
            sys.stdout = self.stream

    def failure(self, e: OSError) -> str | None:
        """Why standard output could not be written, if ``e`` is its error ("" for a closed pipe: nothing
        to say), else None. Standard output then goes to the null device: the interpreter's last flush
        at exit finds nothing to fail on."""
        if e is not self.error:
            return None
        with contextlib.suppress(OSError, ValueError, AttributeError):  # a stream with no descriptor
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self.stream.fileno())
            os.close(devnull)
        return "" if isinstance(e, BrokenPipeError) else (e.strerror or str(e))
