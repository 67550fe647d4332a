"""Writing an export folder: atomically (temporary sibling, then rename), with a hashed manifest."""

from __future__ import annotations

import hashlib
import os
import shutil
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from labeling.atomic import atomic_folder, write_json
from labeling.errors import InputError
from labeling.progress import Progress, silent

MANIFEST = "manifest.json"


@contextmanager
def export_folder(out: Path, force: bool = False, protect: Path | None = None) -> Iterator[Path]:
    """Yield a temporary sibling of ``out`` to fill; on success it becomes ``out``, on any error it is removed.

    An existing non-empty ``out`` is refused unless ``force``; ``protect`` (the
    project folder) may never be replaced or lie inside ``out``.
    """
    out = Path(out).expanduser().resolve()
    if out.exists() and not out.is_dir():
        raise InputError(out, "exists and is a file; choose a folder for the export")
    if protect is not None and (out == protect.resolve() or out in protect.resolve().parents):
        raise InputError(out, "holds the project; export to another folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise InputError(out, "exists and is not empty; pass --force to replace it")
    with atomic_folder(out) as temp:
        yield temp


def place_file(source: Path, target: Path) -> None:
    """Hard-link ``source`` to ``target`` (copy when linking is impossible, e.g. across file systems)."""
    if not Path(source).is_file():
        raise InputError(source, "image is missing")
    target.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(source, target)
    except OSError:
        shutil.copyfile(source, target)


def content_hash(folder: Path, progress: Progress = silent) -> str:
    """sha256 over every file but the manifest, in sorted relative-path order: path, NUL, sha256 of its bytes.

    Files are hashed on a few threads (hashlib releases the GIL); the result does not depend on their number.
    """
    names = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())
    names = [n for n in names if n != MANIFEST]
    digest = hashlib.sha256()
    pool = ThreadPoolExecutor(min(4, os.cpu_count() or 1))
    try:
        for done, (name, file_digest) in enumerate(zip(names, pool.map(lambda n: _file_digest(folder / n), names))):
            progress(done, len(names), "hashing")
            digest.update(name.encode() + b"\0" + file_digest)
    finally:
        pool.shutdown(cancel_futures=True)
    progress(len(names), len(names), "hashing")
    return digest.hexdigest()


def _file_digest(path: Path) -> bytes:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").digest()


def write_manifest(folder: Path, manifest: dict, progress: Progress = silent) -> dict:
    """Add the content hash to ``manifest`` and write it as ``manifest.json``; returns the written dict."""
    manifest = {**manifest, "content_hash": content_hash(folder, progress)}
    write_json(folder / MANIFEST, manifest, indent=2)
    return manifest
