"""Errors a user can cause. Each names the file (or object) and the problem."""

from __future__ import annotations

from pathlib import Path


MAX_NAME = 100  # characters of a file name shown in a message


def shorten(name: str | Path, limit: int = MAX_NAME) -> str:
    """``name`` cut to ``limit`` characters by a ``...``, keeping its start and more of its end (the file name)."""
    text = str(name)
    if len(text) <= limit:
        return text
    tail = (limit - 3) * 2 // 3
    return f"{text[:limit - 3 - tail]}...{text[-tail:]}"


class BarnlabError(Exception):
    """Base class: the CLI prints it as one line, the GUI shows it in a dialog."""


class InputError(BarnlabError):
    """A file or folder the user gave us is unusable."""

    def __init__(self, path: str | Path, problem: str):
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{shorten(path)}: {problem}")


class WriteError(BarnlabError):
    """A file could not be written (disk full, read-only, no permission); names the free space there."""

    def __init__(self, path: str | Path, problem: str, free: str):
        self.path = Path(path)
        self.problem = problem
        self.free = free
        super().__init__(f"{shorten(path)}: cannot be written: {problem} ({free})")


class Cancelled(BarnlabError):
    """Long work was cancelled by the user; nothing was written, unless ``kept`` says what was."""

    def __init__(self, what: str = "operation", kept: str | None = None):
        super().__init__(f"{what} cancelled" + (f"; {kept}" if kept else ""))
