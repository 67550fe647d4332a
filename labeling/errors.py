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
    """Base class: the CLI prints it as one line, the GUI shows it in a dialog.

    The text names settings as the user knows them ("frame rate"), never a CLI option; ``setting`` names the
    one to change, so the CLI can say its option instead (``app.cli.SETTING_OPTIONS``, :meth:`naming`).
    """

    def __init__(self, *args, setting: str | None = None):
        super().__init__(*args)
        self.setting = setting

    def naming(self, name: str) -> str:
        """The message with its setting called ``name`` (a CLI option): "--fps must be positive, got 0"."""
        return _named(str(self), self.setting, name)


def _named(text: str, setting: str | None, name: str) -> str:
    """``text`` with the ``setting`` it starts with replaced by ``name``, else with ``name`` added in brackets."""
    if setting and text.startswith(f"{setting} "):
        return name + text[len(setting):]
    return f"{text} ({name})"


class RunExists(BarnlabError):
    """A run of that name is already in the project (or its folder is)."""

    def __init__(self, name: str, where: str | Path):
        super().__init__(f"a run named {name!r} already exists in {where}; choose another run name",
                         setting="run name")


class InputError(BarnlabError):
    """A file or folder the user gave us is unusable."""

    def __init__(self, path: str | Path, problem: str, setting: str | None = None):
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{shorten(path)}: {problem}", setting=setting)

    def naming(self, name: str) -> str:
        return f"{shorten(self.path)}: {_named(self.problem, self.setting, name)}"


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
