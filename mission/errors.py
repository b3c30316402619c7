"""Errors in mission files: exceptions carrying where they are; only the CLI prints them."""

from __future__ import annotations

from collections.abc import Iterable


class MissionError(Exception):
    """One problem in a mission file, at ``line``:``col`` (1-based; 0 when not tied to a place)."""

    def __init__(self, message: str, file: str = "<mission>", line: int = 0, col: int = 0) -> None:
        super().__init__(message)
        self.message = message
        self.file = file
        self.line = line
        self.col = col

    def __str__(self) -> str:
        if self.line:
            return f"{self.file}:{self.line}:{self.col}: error: {self.message}"
        return f"{self.file}: error: {self.message}"


class MissionInvalid(Exception):
    """All the problems of one mission file, in file order (``errors`` is never empty)."""

    def __init__(self, errors: Iterable[MissionError]) -> None:
        self.errors = sorted(errors, key=lambda e: (e.file, e.line, e.col))
        super().__init__("\n".join(str(e) for e in self.errors))

    def __str__(self) -> str:
        return "\n".join(str(e) for e in self.errors)
