"""Verified, atomic writes: into a hidden sibling, checked, synced, renamed into place only when complete.

:func:`atomic_file` and :func:`atomic_folder` stage a result beside its target
and rename it in; the ``write_*`` helpers fill such a staging path and check
that every byte arrived. A write that fails (disk full, quota, read-only,
no permission) raises :class:`labeling.errors.WriteError` naming the target
and the free space there; the target keeps its previous content. Stale
staging of a killed process is removed first (see :mod:`labeling.staging`).
"""

from __future__ import annotations

import errno
import json
import os
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from labeling.errors import WriteError, shorten
from labeling.staging import staging_name, sweep_once

# errno values that mean "this write cannot succeed here", as opposed to a bug or a missing input.
WRITE_ERRNOS = {errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC), errno.EROFS, errno.EACCES, errno.EPERM,
                errno.EFBIG}


def free_space(path: str | Path) -> str:
    """``"1.2 MB free of 2.0 MB"`` on the file system of ``path`` (or of its nearest existing folder)."""
    folder = Path(path).absolute()
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        usage = shutil.disk_usage(folder)
    except OSError:
        return "free space unknown"
    return f"{_size(usage.free)} free of {_size(usage.total)}"


def _size(count: int) -> str:
    for unit in ("B", "KB", "MB", "GB"):
        if count < 1000:
            return f"{count:.0f} {unit}" if unit == "B" else f"{count:.1f} {unit}"
        count /= 1000
    return f"{count:.1f} TB"


def write_failed(path: str | Path, problem: str) -> WriteError:
    """The error for a failed write of ``path``, with the free space there."""
    return WriteError(path, problem, free_space(path))


def os_error_message(exc: OSError) -> str:
    """One line for an OSError: its file (shortened) and reason, and the free space when a write failed."""
    if exc.errno in WRITE_ERRNOS and (exc.filename2 or exc.filename) is not None:
        return str(write_failed(exc.filename2 or exc.filename, _reason(exc)))
    return f"{shorten(exc.filename)}: {_reason(exc)}" if exc.filename is not None else _reason(exc)


def _reason(exc: OSError) -> str:
    return (exc.strerror or str(exc)).lower() if exc.errno else str(exc)


@contextmanager
def writing(target: Path, staging: Path | None = None) -> Iterator[None]:
    """Turn a failed write inside the block into WriteError naming ``target`` (not its ``staging`` name)."""
    try:
        yield
    except WriteError as exc:
        shown = _shown(exc.path, target, staging)
        if shown is None or shown == exc.path:
            raise
        raise WriteError(shown, exc.problem, exc.free) from exc.__cause__
    except OSError as exc:  # a copy names its source first and its target as filename2
        names = [name for name in (exc.filename2, exc.filename) if name is not None] or [None]
        shown = next(filter(None, (_shown(name, target, staging) for name in names)), None)
        if exc.errno not in WRITE_ERRNOS or shown is None:
            raise  # not a write of ours (e.g. reading a source): not ours to rename
        raise write_failed(shown, _reason(exc)) from exc


def _shown(name, target: Path, staging: Path | None) -> Path | None:
    """The path a user should read for ``name``: inside ``staging`` it is the same place in ``target``."""
    if name is None:
        return target
    path = Path(os.fsdecode(name)) if not isinstance(name, Path) else name
    for root, shown in ((staging, target), (target, target)):
        if root is not None and (path == root or root in path.parents):
            return shown / path.relative_to(root)
    return None


@contextmanager
def atomic_file(path: str | Path, min_size: int = 1) -> Iterator[Path]:
    """Yield a temporary path to write; when it holds ``min_size`` bytes or more it replaces ``path``.

    On any error the temporary file is removed and ``path`` keeps its content.
    """
    path = Path(path)
    temporary = staging_name(path, "tmp")
    with writing(path, temporary):
        path.parent.mkdir(parents=True, exist_ok=True)
        sweep_once(path.parent)
        try:
            yield temporary
            if not temporary.is_file() or temporary.stat().st_size < min_size:
                raise write_failed(path, "nothing was written")
            _sync(temporary)
            os.replace(temporary, path)
            _sync(path.parent)
        finally:
            temporary.unlink(missing_ok=True)


@contextmanager
def atomic_folder(path: str | Path, replace: bool = True) -> Iterator[Path]:
    """Yield an empty staging folder; on success it replaces the folder ``path``, on error it is removed.

    With ``replace=False`` a ``path`` that holds anything when the staging folder
    is renamed (another process got there first) is left alone: FileExistsError.
    """
    path = Path(path)
    staging = staging_name(path, "tmp")
    with writing(path, staging):
        path.parent.mkdir(parents=True, exist_ok=True)
        sweep_once(path.parent)
        staging.mkdir()  # not mkdtemp: the result gets the user's usual permissions, not 0700
        try:
            yield staging
            _sync_tree(staging)
            if not replace:
                _rename_new(staging, path)
            elif path.exists():
                old = staging_name(path, "old")
                path.rename(old)
                staging.rename(path)
                shutil.rmtree(old, ignore_errors=True)
            else:
                staging.rename(path)
            _sync(path.parent)
        finally:
            if staging.exists():
                shutil.rmtree(staging, ignore_errors=True)


def _rename_new(staging: Path, path: Path) -> None:
    """Rename ``staging`` to ``path`` unless ``path`` holds something (rename replaces only an empty folder)."""
    try:
        staging.rename(path)
    except OSError as exc:
        if exc.errno in (errno.ENOTEMPTY, errno.EEXIST, errno.ENOTDIR):
            raise FileExistsError(errno.EEXIST, "already exists", str(path)) from None
        raise


def write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` (a staging path) and check that all of it arrived."""
    with writing(path):
        with open(path, "wb") as handle:
            handle.write(data)
        size = path.stat().st_size
    if size != len(data):
        raise write_failed(path, f"only {size} of {len(data)} bytes arrived")


def write_text(path: Path, text: str) -> None:
    """:func:`write_bytes` of ``text`` as UTF-8."""
    write_bytes(path, text.encode("utf-8"))


def write_json(path: Path, value, **dumps) -> None:
    """:func:`write_text` of ``json.dumps(value, **dumps)``."""
    write_text(path, json.dumps(value, **dumps))


def write_image(path: Path, image, params: tuple[int, ...] = ()) -> None:
    """Encode ``image`` (BGR colour, or grey/uint16 depth) in the format of ``path``'s suffix and write it."""
    import cv2

    ok, encoded = cv2.imencode(path.suffix, image, list(params))
    if not ok:
        raise write_failed(path, f"OpenCV cannot encode this image as {path.suffix}")
    write_bytes(path, encoded.tobytes())


def _sync(path: Path) -> None:
    """fsync a file, or a folder so that a rename in it is durable (folders only where the OS allows)."""
    if path.is_dir() and os.name == "nt":
        return
    descriptor = os.open(path, os.O_RDWR if os.name == "nt" else os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def _sync_tree(folder: Path) -> None:
    """fsync every file written into ``folder`` (hard links to existing files are durable already) and its folders."""
    for root, _, names in os.walk(folder):
        for name in names:
            file = Path(root, name)
            if file.stat().st_nlink == 1:
                _sync(file)
        _sync(Path(root))
