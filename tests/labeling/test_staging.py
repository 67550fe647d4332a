"""Stale staging: what a killed barnlab left is removed (or restored), everything else is left alone."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from labeling.atomic import atomic_folder
from labeling.staging import staging_name, sweep


@pytest.fixture(scope="module")
def dead_pid() -> int:
    """The pid of a process that has exited."""
    process = subprocess.Popen([sys.executable, "-c", "pass"])
    process.wait()
    return process.pid


def staged(folder: Path, target: str, pid: int, kind: str = "tmp", is_dir: bool = True) -> Path:
    name = staging_name(folder / target, kind).name.replace(f".{os.getpid()}-", f".{pid}-")
    item = folder / name
    if is_dir:
        item.mkdir()
        (item / "mesh.ply").write_text("half")
    else:
        item.write_text("half")
    return item


def test_staging_of_a_dead_process_is_removed_and_reported(tmp_path, dead_pid, caplog):
    staged(tmp_path, "out", dead_pid)
    staged(tmp_path, "k0.6", dead_pid)
    staged(tmp_path, "000001.npz", dead_pid, is_dir=False)
    with caplog.at_level(logging.WARNING, "barnlab"):
        assert sweep([tmp_path]) == 3
    assert list(tmp_path.iterdir()) == []
    assert caplog.messages == [f"removed 3 stale staging items left by a killed barnlab in {tmp_path}"]


def test_staging_of_a_running_process_stays(tmp_path, caplog):
    mine = staged(tmp_path, "out", os.getpid())
    parents = staged(tmp_path, "export", os.getppid())  # started before the item was made
    with caplog.at_level(logging.WARNING, "barnlab"):
        assert sweep([tmp_path]) == 0
    assert mine.is_dir() and parents.is_dir() and caplog.messages == []


def test_a_reused_pid_does_not_protect_older_staging(tmp_path):
    newcomer = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        item = staged(tmp_path, "out", newcomer.pid)
        hour_ago = time.time() - 3600
        os.utime(item, (hour_ago, hour_ago))  # made long before the process now holding that pid started
        assert sweep([tmp_path]) == 1 and not item.exists()
    finally:
        newcomer.kill()
        newcomer.wait()


def test_a_result_set_aside_mid_swap_is_restored(tmp_path, dead_pid, caplog):
    old = staged(tmp_path, "result", dead_pid, kind="old")
    staged(tmp_path, "result", dead_pid)  # the new result that never got renamed in
    with caplog.at_level(logging.WARNING, "barnlab"):
        sweep([tmp_path])
    assert [p.name for p in tmp_path.iterdir()] == ["result"] and (tmp_path / "result" / "mesh.ply").is_file()
    assert not old.exists()
    assert f"restored {tmp_path / 'result'}, which a killed barnlab was replacing" in caplog.messages


def test_names_that_are_not_our_staging_are_never_touched(tmp_path, dead_pid):
    names = [f".out.{dead_pid}-1234abcd.tmpx", f"out.{dead_pid}-1234abcd.tmp", f".out.{dead_pid}-1234abc.tmp",
             f".out.{dead_pid}.tmp", ".out.tmp", f".out.x{dead_pid}-1234abcd.bak", ".git", "notes.txt"]
    for name in names:
        (tmp_path / name).mkdir()
    assert sweep([tmp_path]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names)


def test_atomic_folder_cleans_its_parent_first(tmp_path, dead_pid):
    left = staged(tmp_path, "export", dead_pid)
    with atomic_folder(tmp_path / "export") as staging:
        (staging / "a.json").write_text("{}")
    assert not left.exists() and [p.name for p in tmp_path.iterdir()] == ["export"]
