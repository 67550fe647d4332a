"""Faults of the file system for the fault tests: a read-only folder and a small disk to fill up.

Root (as in CI) ignores permission bits, so a read-only folder is a read-only bind
mount there (else chattr +i); a full disk is a small tmpfs, which only root can mount.
"""

from __future__ import annotations

import os
import subprocess
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import pytest

ROOT = os.geteuid() == 0
IN_CI = os.environ.get("CI") == "true"


def _run(*command) -> bool:
    return subprocess.run([str(c) for c in command], capture_output=True).returncode == 0


@contextmanager
def read_only(folder: Path) -> Iterator[Path]:
    """``folder`` (and the files in it) read-only: a read-only bind mount as root (root ignores permission
    bits), else chattr +i, else (not root) chmod; skipped with the reason where none of them works."""
    view = folder.with_name(folder.name + "-ro")
    view.mkdir()
    if ROOT and _run("mount", "--bind", folder, view):
        try:
            if _run("mount", "-o", "remount,bind,ro", view):
                yield view
                return
        finally:
            _run("umount", view) or _run("umount", "-l", view)
    view.rmdir()
    files = [folder, *(p for p in folder.iterdir() if p.is_file())]
    if ROOT and _run("chattr", "+i", *files):
        try:
            yield folder
        finally:
            _run("chattr", "-i", *files)
        return
    if ROOT:
        pytest.skip("root can neither bind-mount read-only nor chattr +i here, and ignores permission bits")
    modes = {p: p.stat().st_mode for p in files}
    for p in files:
        p.chmod(0o555 if p.is_dir() else 0o444)
    try:
        yield folder
    finally:
        for p, mode in modes.items():
            p.chmod(mode)


@contextmanager
def small_disk(tmp_path: Path, size: str = "8m") -> Iterator[Path]:
    """A tmpfs of ``size`` mounted by root; skipped with the reason where it cannot be, failed under CI=true."""
    point = tmp_path / "disk"
    point.mkdir()
    reason = "a full disk is a small tmpfs, which needs root" if not ROOT else None
    if reason is None:
        mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(point)],
                                 capture_output=True, text=True)
        reason = f"cannot mount a tmpfs: {mounted.stderr.strip()}" if mounted.returncode else None
    if reason is not None:
        if IN_CI:
            pytest.fail(reason + "; under CI=true the full-disk tests must run")
        pytest.skip(reason)
    try:
        yield point
    finally:
        _run("umount", "-l", point)


def fill_disk(disk: Path, leave: int) -> Path:
    """Fill ``disk`` up, then free ``leave`` bytes; returns the filler file (delete it to free the disk)."""
    filler = disk / "filler"
    with open(filler, "ab") as handle:
        try:
            while True:
                handle.write(b"\0" * 65536)
                handle.flush()
        except OSError:
            pass
    os.truncate(filler, max(0, filler.stat().st_size - leave))
    return filler
