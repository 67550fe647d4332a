"""The semantic export's image lists: one image path a line, absolute or relative to the export folder.

A listed image is always ``runs/<run>/images/<frame>.png`` inside the export
(run names hold no path separator), so a line's relative form is its last four
path parts whatever root it starts with. ``content_hash`` hashes lists in that
form, which keeps an export's identity when its lists are rewritten for
another root.
"""

from __future__ import annotations

import re
from pathlib import Path, PurePosixPath

PATH_MODES = ("absolute", "relative")
LIST_NAME = re.compile(r"(all|test)\.txt|folds/\d+/(train|eval)\.txt")
_PARTS = 4  # runs, <run>, images, <file>


def is_list(name: str) -> bool:
    """Whether ``name`` (relative, with ``/``) is one of the image lists of a semantic export."""
    return LIST_NAME.fullmatch(name) is not None


def list_line(name: str, root: Path | None) -> str:
    """The line listing image ``name`` (relative to the export): under ``root``, or relative without one."""
    return name if root is None else f"{root.as_posix().rstrip('/')}/{name}"


def relative_name(line: str) -> str:
    """The export-relative name a list line points at, whatever root it was written under."""
    parts = PurePosixPath(line.replace("\\", "/")).parts
    if len(parts) < _PARTS or parts[-_PARTS] != "runs":
        return line
    return "/".join(parts[-_PARTS:])


def relative_text(data: bytes) -> bytes:
    """A list file's content with every line in its relative form."""
    lines = data.decode("utf-8").splitlines()
    return "".join(relative_name(line) + "\n" for line in lines).encode("utf-8")


def list_names(path: Path) -> list[str]:
    """The export-relative image names a list file holds."""
    return [relative_name(line) for line in path.read_text(encoding="utf-8").splitlines() if line]
