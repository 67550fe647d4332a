"""A model file's SHA-256, computed once per file and remembered by its path, size, modification time and inode.

The digest is remembered in memory and in a sidecar ``FILE.sha256`` beside the file
("<size> <mtime_ns> <inode> <hex digest>"), so opening a 350 MB encoder again costs no second
read. A file moved or copied over the old one changes its inode or time, so its sidecar no
longer matches and the digest is computed anew; where the folder is read-only it is computed
each time the process first meets the file.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from labeling.atomic import atomic_file

_remembered: dict[tuple[str, str], str] = {}


def sidecar(path: Path) -> Path:
    return path.with_name(path.name + ".sha256")


def file_sha256(path: str | Path) -> str:
    """The hex SHA-256 of ``path``'s content."""
    path = Path(path).resolve()
    stat = path.stat()
    identity = f"{stat.st_size} {stat.st_mtime_ns} {stat.st_ino}"
    key = (str(path), identity)
    if key in _remembered:
        return _remembered[key]
    digest = _read_sidecar(path, identity)
    if digest is None:
        with open(path, "rb") as handle:
            digest = hashlib.file_digest(handle, "sha256").hexdigest()
        try:
            with atomic_file(sidecar(path)) as temporary:
                temporary.write_text(f"{identity} {digest}\n")
        except OSError:  # a read-only models folder: remember it in memory only
            pass
    _remembered[key] = digest
    return digest


def _read_sidecar(path: Path, identity: str) -> str | None:
    try:
        *fields, digest = sidecar(path).read_text().split()
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    return digest if " ".join(fields) == identity and len(digest) == 64 else None
