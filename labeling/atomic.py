"""Write files and folders atomically: into a hidden sibling, renamed into place only when complete."""

from __future__ import annotations

import os
import secrets
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator


def _sibling(path: Path, kind: str) -> Path:
    """A hidden, unique name beside ``path`` that keeps its suffix (OpenCV picks the format by it)."""
    return path.parent / f".{path.stem}.{os.getpid()}-{secrets.token_hex(4)}.{kind}{path.suffix}"


@contextmanager
def atomic_file(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path to write; on success it replaces ``path``, on error it is removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = _sibling(path, "tmp")
    try:
        yield temporary
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)


@contextmanager
def atomic_folder(path: str | Path) -> Iterator[Path]:
    """Yield an empty staging folder; on success it replaces the folder ``path``, on error it is removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    staging = _sibling(path, "tmp")
    staging.mkdir()  # not mkdtemp: the result gets the user's usual permissions, not 0700
    try:
        yield staging
        if path.exists():
            old = _sibling(path, "old")
            path.rename(old)
            staging.rename(path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            staging.rename(path)
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)
