"""Fault injection on files: a full disk (a small tmpfs) and SIGKILL while barnlab writes.

A full disk must give exit 1, one ``barnlab: error:`` line naming the file and
the free space, no partial file and the previous result untouched. A killed
command must leave a project that opens and passes ``integrity_check``; the
next command removes the staging it left and says so.
"""

from __future__ import annotations

import os
import re
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.cli import main
from labeling.errors import shorten
from labeling.project import DB_NAME, Project
from tests.support.demo_subset import demo_subset_template, fresh_copy
from tests.support.labeled_project import make_project

REPO = Path(__file__).resolve().parents[2]
STAGING = re.compile(r"^\..+\.\d+-[0-9a-f]{8}\.(tmp|old)")
FAST = ("--voxel", "0.04")  # a 0.6 MB result; the default voxel gives 11 MB


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> Path:
    """Twelve consecutive demo frames, two of them labeled."""
    return demo_subset_template(tmp_path_factory.mktemp("demo") / "project", list(range(12)), labeled=(0, 6))


@pytest.fixture
def project(template, tmp_path) -> Path:
    return fresh_copy(template, tmp_path)


@pytest.fixture
def small_disk(tmp_path):
    """``mount(folder, size)``: a tmpfs of ``size`` at ``folder``; unmounted afterwards."""
    mounted = []

    def mount(folder: Path, size: str = "2m") -> Path:
        folder.mkdir(parents=True, exist_ok=True)
        try:
            done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
                                  capture_output=True, text=True)
            problem = done.stderr.strip() if done.returncode else ""
        except OSError as exc:  # no mount command here
            problem = str(exc)
        if problem:
            reason = f"cannot mount a tmpfs to fill up (needs root on Linux): {problem}"
            if os.environ.get("CI") == "true":
                pytest.fail(reason + "; under CI=true the full-disk tests must run")
            pytest.skip(reason)
        mounted.append(folder)
        return folder

    yield mount
    for folder in reversed(mounted):
        subprocess.run(["umount", "-l", str(folder)], check=False)


def fill(folder: Path, leave: int = 20_000) -> Path:
    """Take all but ``leave`` bytes of the file system of ``folder`` with a filler file."""
    filler = folder / "filler"
    free = os.statvfs(folder).f_bavail * os.statvfs(folder).f_frsize
    with open(filler, "wb") as handle:
        handle.write(b"\0" * max(0, free - leave))
    return filler


def cli(capfd, *argv) -> tuple[int, str]:
    """Run ``barnlab argv`` in this process; its exit code and everything it wrote to stderr (C code too)."""
    capfd.readouterr()
    code = main([str(a) for a in argv])
    return code, capfd.readouterr().err


def the_error(stderr: str) -> str:
    """The one error line, which must start a line of its own (after a progress bar too)."""
    lines = [line for line in re.split(r"[\r\n]", stderr) if "error" in line.lower() or "Traceback" in line]
    assert len(lines) == 1 and lines[0].startswith("barnlab: error: "), stderr[-2000:]
    assert "\nbarnlab: error: " in "\n" + stderr, "the error line continues a progress line"
    return lines[0]


def staging_left(folder: Path) -> list[Path]:
    return [p for p in folder.rglob(".*") if STAGING.match(p.name)]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_reconstruct_out_on_full_disk_fails_and_keeps_the_previous_result(project, tmp_path, small_disk, capfd):
    disk = small_disk(tmp_path / "disk")
    out = disk / "result"
    code, _ = cli(capfd, "reconstruct", project, "--run", "demo", "--out", out, *FAST)
    assert code == 0
    before = snapshot(out)
    fill(disk, leave=200_000)
    code, err = cli(capfd, "reconstruct", project, "--run", "demo", "--out", out)  # 11 MB at 1 cm voxels
    assert code == 1
    line = the_error(err)
    assert line.startswith(f"barnlab: error: {shorten(out / 'mesh.ply')}: cannot be written: ") and "free of" in line
    assert "RPly" not in err and "wrote" not in err
    assert snapshot(out) == before
    assert staging_left(disk) == []


def test_reconstruct_into_a_full_cache_keeps_the_cached_result(project, small_disk, capfd):
    from reconstruction.cache import cached_results

    cache = small_disk(project / "cache", "3m")
    assert cli(capfd, "reconstruct", project, "--run", "demo", *FAST)[0] == 0
    with Project.open(project) as opened:
        [cached] = cached_results(opened, "demo")
    before = snapshot(cached.folder)
    filler = fill(cache, leave=300_000)
    code, err = cli(capfd, "reconstruct", project, "--run", "demo", *FAST)
    assert code == 1
    line = the_error(err)
    assert f"/reconstructions/demo/{cached.folder.name}/mesh.ply: cannot be written" in line, line
    assert "free of" in line
    assert snapshot(cached.folder) == before and staging_left(cache) == []
    filler.unlink()  # space freed: the next run works and replaces the result
    assert cli(capfd, "reconstruct", project, "--run", "demo", *FAST)[0] == 0
    with Project.open(project) as opened:
        assert [r.folder for r in cached_results(opened, "demo")] == [cached.folder]


def test_export_on_full_disk_keeps_the_previous_export(project, tmp_path, small_disk, capfd):
    disk = small_disk(tmp_path / "disk")
    out = disk / "export"
    assert cli(capfd, "export", project, out, "--format", "coco")[0] == 0
    before = snapshot(out)
    fill(disk, leave=100_000)
    code, err = cli(capfd, "export", project, out, "--format", "semantic", "--force")
    assert code == 1
    line = the_error(err)
    assert re.search(r"/disk/export/runs/demo/(images|masks)/\d{6}\.png: cannot be written: no space left on device "
                     r"\(.* free of 2\.1 MB\)$", line), line
    assert snapshot(out) == before and staging_left(disk) == []


def write_video(path: Path, frames: int, size=(320, 240)) -> Path:
    """Noise frames: they compress badly, so each JPEG takes about 60 KB."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, size)
    rng = np.random.default_rng(0)
    for _ in range(frames):
        writer.write(rng.integers(0, 256, (size[1], size[0], 3), np.uint8))
    writer.release()
    return path


def test_video_import_on_full_disk_adds_nothing(tmp_path, small_disk, capfd):
    video = write_video(tmp_path / "alley.mp4", 60)
    folder = tmp_path / "empty"
    Project.create(folder).close()
    runs = small_disk(folder / "runs")
    code, err = cli(capfd, "import", folder, video, "--fps", "10")
    assert code == 1
    line = the_error(err)
    assert re.search(r"/runs/alley/color/\d{6}\.jpg: cannot be written: no space left on device "
                    r"\(.* free of 2\.1 MB\)$", line), line
    assert list(runs.iterdir()) == []
    with Project.open(folder) as opened:
        assert opened.runs() == []


def test_kill_during_video_import_leaves_a_clean_project(project, tmp_path, capfd):
    video = write_video(tmp_path / "alley.mp4", 400)
    runs = project / "runs"
    killed = kill_when(["import", project, video, "--name", "alley", "--fps", "10"],
                       lambda: any(p.is_dir() and any(p.rglob("*.jpg")) for p in staging_left(runs)))
    assert killed and staging_left(runs) and integrity_ok(project)
    code, err = cli(capfd, "info", project)
    assert code == 0
    assert f"removed 1 stale staging folder left by a killed barnlab in {runs}" in err, err
    assert staging_left(project) == [] and run_names(project) == ["demo"]


def kill_when(argv, started, timeout: float = 60.0) -> bool:
    """Start ``barnlab argv``, SIGKILL it once ``started()`` holds; True when it was killed (not finished)."""
    process = subprocess.Popen([sys.executable, "-m", "app.cli", *map(str, argv)], cwd=REPO,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + timeout
    try:
        while process.poll() is None and time.monotonic() < deadline:
            if started():
                process.send_signal(signal.SIGKILL)
                break
            time.sleep(0.002)
    finally:
        if process.poll() is None and time.monotonic() >= deadline:
            process.kill()
        process.wait()
    return process.returncode == -signal.SIGKILL


def integrity_ok(folder: Path) -> bool:
    connection = sqlite3.connect(folder / DB_NAME)
    try:
        return connection.execute("PRAGMA integrity_check").fetchone() == ("ok",)
    finally:
        connection.close()


def run_names(folder: Path) -> list[str]:
    with Project.open(folder) as project:
        return [r.name for r in project.runs()]


def test_kill_during_export_leaves_no_staging(tmp_path, capfd):
    project = tmp_path / "labeled"
    make_project(project, {"a": 60}, size=(240, 320)).close()
    out = tmp_path / "exports" / "set"
    killed = kill_when(["export", project, out, "--format", "semantic"], lambda: bool(staging_left(out.parent)))
    assert killed and staging_left(out.parent) and not out.exists()
    code, err = cli(capfd, "export", project, out, "--format", "coco")
    assert code == 0
    assert f"removed 1 stale staging folder left by a killed barnlab in {out.parent}" in err, err
    assert staging_left(out.parent) == [] and (out / "manifest.json").is_file()


def test_kill_while_reconstruct_writes_keeps_the_cache_sound(project, capfd):
    results = project / "cache" / "reconstructions" / "demo"
    killed = kill_when(["reconstruct", project, "--run", "demo", *FAST],
                       lambda: any((p / "status.json").is_file() for p in staging_left(results)))
    assert killed and staging_left(results) and integrity_ok(project)
    code, err = cli(capfd, "reconstruct", project, "--run", "demo", *FAST)
    assert code == 0
    assert f"removed 1 stale staging folder left by a killed barnlab in {results}" in err, err
    assert staging_left(project) == [] and run_names(project) == ["demo"]


def test_a_failed_verified_write_names_the_target_and_keeps_its_content(tmp_path, small_disk):
    from labeling.atomic import atomic_file, write_bytes
    from labeling.errors import WriteError

    disk = small_disk(tmp_path / "disk", "1m")
    target = disk / "000001.npz"
    with atomic_file(target) as temporary:
        write_bytes(temporary, b"old embedding")
    fill(disk, leave=0)
    with pytest.raises(WriteError) as raised:
        with atomic_file(target) as temporary:
            write_bytes(temporary, b"\1" * 100_000)
    assert raised.value.path == target and raised.value.problem == "no space left on device"
    assert str(raised.value).endswith("cannot be written: no space left on device (0 B free of 1.0 MB)")
    assert target.read_bytes() == b"old embedding" and staging_left(disk) == []
