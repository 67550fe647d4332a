"""Staging names of atomic writes, and removing the staging a killed barnlab left behind.

A file or folder being written lies beside its target as
``.<stem>.<pid>-<8 hex>.<tmp|old><suffix>`` (``old`` holds the previous result
while it is swapped out). A killed process leaves these behind; the next run
removes every such item whose process is gone: its pid is not running, or the
process now holding that pid started after the item was last modified (a
reused pid). An ``old`` item whose target is missing (killed mid-swap) is
renamed back, so the previous result returns. Nothing without this exact name
pattern is touched. What was cleaned is reported on the ``barnlab`` logger.
"""

from __future__ import annotations

import logging
import os
import re
import secrets
import shutil
from pathlib import Path
from typing import Iterable

import psutil

LOG = logging.getLogger("barnlab")
_NAME = re.compile(r"^\.(?P<stem>.+?)\.(?P<pid>\d+)-[0-9a-f]{8}\.(?P<kind>tmp|old)(?P<suffix>\.[^.]+)?$")
_CLOCK_SLACK_S = 2.0  # process start times are derived from a boot time in whole seconds
_swept: set[Path] = set()


def staging_name(path: Path, kind: str) -> Path:
    """A hidden, unique name beside ``path`` that keeps its suffix (OpenCV picks the format by it)."""
    return path.parent / f".{path.stem}.{os.getpid()}-{secrets.token_hex(4)}.{kind}{path.suffix}"


def sweep_once(folder: Path) -> None:
    """:func:`sweep` ``folder`` unless this process did already."""
    folder = Path(folder).resolve()
    if folder not in _swept:
        _swept.add(folder)
        sweep([folder])


def sweep_project(folder: Path) -> None:
    """Clean a project folder, its ``runs/`` and everything below its ``cache/``."""
    cache = folder / "cache"
    below = [Path(root) for root, _, _ in os.walk(cache)] if cache.is_dir() else []
    sweep([folder, folder / "runs", *below])


def sweep(folders: Iterable[Path]) -> int:
    """Remove (or restore) the stale staging items directly inside ``folders``; returns how many."""
    total = 0
    for folder in map(Path, folders):
        _swept.add(folder.resolve())
        done = [_restore_or_remove(item) for item in _stale(folder)]
        removed = [kind for kind in done if kind in ("folder", "file")]
        if removed:
            what = removed[0] if len(set(removed)) == 1 else "item"
            LOG.warning("removed %d stale staging %s%s left by a killed barnlab in %s",
                        len(removed), what, "s" if len(removed) > 1 else "", folder)
        total += sum(kind is not None for kind in done)
    return total


def _stale(folder: Path) -> list[Path]:
    try:
        entries = list(os.scandir(folder))
    except OSError:  # absent or unreadable: nothing of ours to clean there
        return []
    found = []
    for entry in entries:
        match = _NAME.match(entry.name)
        if match and not _owner_alive(int(match["pid"]), entry):
            found.append(Path(entry.path))
    return found


def _owner_alive(pid: int, entry: os.DirEntry) -> bool:
    if pid == os.getpid():
        return True
    try:
        started = psutil.Process(pid).create_time()
        modified = entry.stat(follow_symlinks=False).st_mtime
    except psutil.NoSuchProcess:
        return False
    except (psutil.Error, OSError):
        return True  # cannot tell: keep it
    return started <= modified + _CLOCK_SLACK_S


def _restore_or_remove(item: Path) -> str | None:
    """Rename an orphaned ``old`` item back to its target, else delete it; what was done, None when it failed."""
    match = _NAME.match(item.name)
    target = item.parent / (match["stem"] + (match["suffix"] or ""))
    try:
        if match["kind"] == "old" and not target.exists():
            item.rename(target)
            LOG.warning("restored %s, which a killed barnlab was replacing", target)
            return "restored"
        if item.is_dir() and not item.is_symlink():
            shutil.rmtree(item)
            return "folder"
        item.unlink()
        return "file"
    except OSError:  # read-only project or a race with another cleaner: leave it
        return None
