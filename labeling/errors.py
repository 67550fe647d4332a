"""Errors a user can cause. Each names the file (or object) and the problem."""

from __future__ import annotations

from pathlib import Path


class BarnlabError(Exception):
    """Base class: the CLI prints it as one line, the GUI shows it in a dialog."""


class InputError(BarnlabError):
    """A file or folder the user gave us is unusable."""

    def __init__(self, path: str | Path, problem: str):
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}")


class Cancelled(BarnlabError):
    """Long work was cancelled by the user; nothing was written, unless ``kept`` says what was."""

    def __init__(self, what: str = "operation", kept: str | None = None):
        super().__init__(f"{what} cancelled" + (f"; {kept}" if kept else ""))
