"""The files of an export folder: linked images, the content hash and ``manifest.json``."""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from labeling.atomic import write_json
from labeling.choices import EXPORT_FORMATS
from labeling.errors import InputError
from labeling.export.lists import is_list, relative_text
from labeling.progress import Progress, silent

MANIFEST = "manifest.json"
TOOL = "barnlab-export"  # manifest["tool"] of every export
FORMAT_NAMES = EXPORT_FORMATS


def place_file(source: Path, target: Path) -> None:
    """Hard-link ``source`` to ``target`` (copy when linking is impossible, e.g. across file systems)."""
    if not Path(source).is_file():
        raise InputError(source, "image is missing")
    target.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(source, target)
    except OSError:
        shutil.copyfile(source, target)


def content_hash(folder: Path, progress: Progress = silent, text: str = "hashing") -> str:
    """sha256 over every file but the manifest, in sorted relative-path order: path, NUL, sha256 of its bytes.

    Image lists are hashed in their relative form (:func:`labeling.export.lists.relative_text`), so the
    hash does not depend on the path mode or the root they were written under. Files are hashed on a
    few threads (hashlib releases the GIL); the result does not depend on their number.
    """
    names = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())
    names = [n for n in names if n != MANIFEST]
    digest = hashlib.sha256()
    pool = ThreadPoolExecutor(min(4, os.cpu_count() or 1))
    try:
        for done, (name, file_digest) in enumerate(zip(names, pool.map(lambda n: _file_digest(folder, n), names))):
            progress(done, len(names), text)
            digest.update(name.encode() + b"\0" + file_digest)
    finally:
        pool.shutdown(cancel_futures=True)
    progress(len(names), len(names), text)
    return digest.hexdigest()


def _file_digest(folder: Path, name: str) -> bytes:
    if is_list(name):
        return hashlib.sha256(relative_text((folder / name).read_bytes())).digest()
    with open(folder / name, "rb") as f:
        return hashlib.file_digest(f, "sha256").digest()


def write_manifest(folder: Path, manifest: dict, progress: Progress = silent) -> dict:
    """Mark ``manifest`` as barnlab's, add the content hash and write it as ``manifest.json``; returns it."""
    manifest = {"tool": TOOL, **manifest, "content_hash": content_hash(folder, progress)}
    write_json(folder / MANIFEST, manifest, indent=2)
    return manifest


def read_manifest(folder: Path) -> dict:
    """The manifest of the barnlab export ``folder``, or InputError saying why it is none.

    Manifests written before the ``tool`` mark are recognised by their format and content hash.
    """
    path = folder / MANIFEST
    if not path.is_file():
        raise InputError(folder, f"is not a barnlab export (it has no {MANIFEST})")
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(folder, f"is not a barnlab export ({MANIFEST} is not readable JSON: {exc})") from None
    if not isinstance(manifest, dict) or not _is_barnlab(manifest):
        raise InputError(folder, f"is not a barnlab export ({MANIFEST} is not one barnlab wrote)")
    return manifest


def _is_barnlab(manifest: dict) -> bool:
    digest = manifest.get("content_hash")
    marked = manifest.get("tool") == TOOL or ("tool" not in manifest and isinstance(manifest.get("counts"), dict))
    return (marked and manifest.get("format") in FORMAT_NAMES and isinstance(digest, str)
            and re.fullmatch(r"[0-9a-f]{64}", digest) is not None)
