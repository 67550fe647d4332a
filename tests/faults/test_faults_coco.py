"""Fault injection: bad COCO files of every kind, and SIGKILL in the middle of prelabel and propagate.

Every bad file must end the command with one clear error line naming the file (or, where that fits, a skip
with its reason), leave the database exactly as it was and pass ``PRAGMA integrity_check``: no traceback, no
crash, no memory beyond a small cap. A killed command leaves every frame either fully labeled or untouched.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.support.demo_subset import demo_subset_project
from tests.support.doubles.semantic import BLUE, GREEN, RED, semantic_test_double
from tests.support.labeled_project import make_project
from labeling import masks
from labeling.project import DB_NAME, Project
from labeling.run import FrameRef, Intrinsics, Run

REPO = Path(__file__).resolve().parents[2]
MEMORY_CAP = 1 << 30  # bytes of address space a command may use on these small projects
H, W = 48, 64


def barnlab(*args: str, cap: bool = True) -> subprocess.Popen:
    """Start the CLI as a user would, its address space capped at MEMORY_CAP."""
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))

    return subprocess.Popen([sys.executable, "-m", "app.cli", *args], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=limit if cap else None)


def database(folder: Path) -> tuple[str, list[str]]:
    """``PRAGMA integrity_check`` and every row of the project database, as SQL."""
    db = sqlite3.connect(folder / DB_NAME)
    try:
        return db.execute("PRAGMA integrity_check").fetchone()[0], list(db.iterdump())
    finally:
        db.close()


@pytest.fixture(scope="module")
def project(tmp_path_factory) -> Path:
    """Two runs of 48x64 frames, most with silage and cow masks (rows a bad import must leave alone)."""
    folder = tmp_path_factory.mktemp("coco") / "p"
    make_project(folder, {"r": 4, "s": 3}, size=(H, W), seed=5, labeled=0.8).close()
    return folder


def frame_name(folder: Path, run: str, index: int) -> str:
    with Project.open(folder) as project:
        return project.run(run).frames[index].color_path.name


def coco(segmentation=None, images=None, annotations=None, **extra) -> dict:
    """A COCO file of one image (frame 0 of run r) and one cow annotation with ``segmentation``."""
    data = {"images": images if images is not None else [{"id": 1, "file_name": "r/{name}", "width": W, "height": H}],
            "annotations": annotations if annotations is not None else
            [{"id": 1, "image_id": 1, "category_id": 2, "segmentation": segmentation}],
            "categories": [{"id": 1, "name": "silage"}, {"id": 2, "name": "cow"}]}
    return {**data, **extra}


SQUARE = [4.0, 4.0, 30.0, 4.0, 30.0, 30.0, 4.0, 30.0]
ONE = {"id": 1, "image_id": 1, "category_id": 2, "segmentation": [SQUARE]}
IMAGE = {"id": 1, "file_name": "r/{name}", "width": W, "height": H}
# (case, file content: a COCO dict, or raw text; exit code; what stderr (or stdout for a skip) must say)
BAD_FILES = [
    ("garbage compressed RLE", coco({"size": [H, W], "counts": "!!!!garbage~~~~"}), 1,
     "annotation 1 (image 1): compressed RLE holds '!', which is not a COCO RLE character; nothing was imported"),
    ("uncompressed RLE of the wrong sum", coco({"size": [H, W], "counts": [10, 20, 30]}), 1,
     f"RLE counts sum to 60, not the {W}x{H} frame's {H * W} pixels"),
    ("negative RLE counts", coco({"size": [H, W], "counts": [10, -20, H * W + 10]}), 1,
     "RLE counts hold -20, outside 0..4294967295"),
    ("RLE counts summing to 1e12", coco({"size": [H, W], "counts": [0] + [2 ** 32 - 1] * 233}), 1,
     "RLE counts sum to 1000727379735"),
    ("RLE count over uint32", coco({"size": [H, W], "counts": [10 ** 12]}), 1, "RLE counts hold 1000000000000"),
    ("RLE of another size", coco({"size": [10 ** 6, 10 ** 6], "counts": [10 ** 12]}), 1,
     f"RLE size [1000000, 1000000] is not the frame's [{H}, {W}]"),
    ("compressed RLE of a 10x10 mask", coco({"size": [H, W], "counts": masks.encode(np.ones((10, 10), bool))["counts"]}),
     1, f"RLE counts sum to 100, not the {W}x{H} frame's {H * W} pixels"),
    ("polygon at 1e308", coco([[4, 4, 1e308, 4, 30, 30]]), 1, "polygon point (1e+308, 4) lies far outside"),
    ("polygon at -1e308", coco([[4, 4, 30, -1e308, 30, 30]]), 1, "polygon point (30, -1e+308) lies far outside"),
    ("polygon with NaN", coco([[4, 4, float("nan"), 4, 30, 30]]), 1, "polygon point (nan, 4) is not finite"),
    ("polygon with Infinity", coco([[4, 4, 30, 4, float("inf"), 30]]), 1, "polygon point (inf, 30) is not finite"),
    ("polygon of two points", coco([[4, 4, 30, 4]]), 1, "a polygon needs an even count of at least 6 numbers"),
    ("polygon of text", coco([[4, 4, "30", 4, 30, 30]]), 1, "a polygon holds something other than numbers"),
    ("segmentation of the wrong type", coco("4,4,30,4,30,30"), 1, "neither an RLE nor a list of polygons"),
    ("image of another size", coco([SQUARE], images=[{**IMAGE, "width": 10 ** 9, "height": 10 ** 9}]), 0,
     "skipped 1 annotations: image size differs from the frame"),
    ("repeated image id", coco(images=[IMAGE, {**IMAGE, "file_name": "s/{name}"}], annotations=[ONE]), 1,
     "image id 1 is given to more than one image, so its annotations cannot be placed; nothing was imported"),
    ("repeated category id", coco([SQUARE], categories=[{"id": 2, "name": "silage"}, {"id": 2, "name": "cow"}]), 1,
     "category id 2 is given to more than one category"),
    ("image without id", coco(images=[{"file_name": "r/{name}"}], annotations=[ONE]), 1, "images[0] has no 'id'"),
    ("annotation without image_id", coco(annotations=[{"id": 1, "category_id": 2, "segmentation": [SQUARE]}]), 1,
     "annotations[0] has no 'image_id'"),
    ("image id of a list", coco(images=[{**IMAGE, "id": [1]}], annotations=[ONE]), 1,
     "images[0] has 'id' [1], not a number or text"),
    ("annotation of a number", coco(annotations=[7]), 1, "annotations[0] is not an object"),
    ("not JSON", "{images: [", 1, "is not a JSON file"),
    ("not text", "\udcff\udcfe\x00binary", 1, "is not a JSON file"),
    ("JSON nested too deep", "[" * 200_000, 1, "is not a JSON file"),
    ("a number of 5000 digits", '{"images": [], "annotations": [], "x": ' + "9" * 5000 + "}", 1, "is not a JSON file"),
    ("JSON list", "[1, 2, 3]", 1, "is not a COCO instances file (needs 'images' and 'annotations' lists)"),
    ("images of an object", '{"images": {}, "annotations": []}', 1, "is not a COCO instances file"),
    ("categories of an object", coco([SQUARE], categories={"2": "cow"}), 1, "'categories' is not a list"),
    ("empty file", "", 1, "is not a JSON file"),
]


@pytest.mark.parametrize("content, code, says", [case[1:] for case in BAD_FILES], ids=[c[0] for c in BAD_FILES])
def test_bad_coco_file_is_one_clear_line_and_changes_nothing(project, tmp_path, content, code, says):
    path = tmp_path / "bad.json"
    name = frame_name(project, "r", 0)
    text = content if isinstance(content, str) else json.dumps(content).replace("{name}", name)
    path.write_bytes(text.encode("utf-8", "surrogateescape"))
    before = database(project)
    proc = barnlab("import-coco", str(project), str(path))
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    assert "Traceback" not in err and "Error" not in err.replace("barnlab: error:", "")
    if code:
        assert err.count("barnlab: error:") == 1
        line = err[err.index("barnlab: error:"):]
        assert line.endswith("\n") and line.count("\n") == 1  # one line, and the last
        assert line.startswith(f"barnlab: error: {path}: ") and says in line, line
    else:
        assert says in out
    assert database(project) == before == ("ok", before[1])


def test_skip_invalid_imports_the_rest_and_lists_each_skipped_mask(project, tmp_path):
    folder = tmp_path / "copy"
    make_project(folder, {"r": 2}, size=(H, W), seed=1, labeled=0.0).close()
    name = frame_name(folder, "r", 1)
    annotations = [{**ONE, "id": 5}, {**ONE, "id": 6, "segmentation": {"size": [H, W], "counts": [1, -1]}}]
    path = tmp_path / "half.json"
    path.write_text(json.dumps(coco(annotations=annotations)).replace("{name}", name))
    proc = barnlab("import-coco", str(folder), str(path), "--skip-invalid")
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert "imported 1 annotations (cow 1)" in out and "skipped 1 annotations: invalid segmentation" in out
    assert "annotation 6 (image 1): RLE counts hold -1, outside 0..4294967295" in out
    with Project.open(folder) as opened:
        (cow,) = opened.annotations()
        assert (cow.frame_index, cow.area) == (1, int(cow.mask().sum())) and 600 < cow.area < 800


def colour_run(folder: Path, frames: int) -> Path:
    """A project of ``frames`` 120x160 frames the semantic double labels as two cows and a silage strip each."""
    (folder / "frames").mkdir(parents=True)
    refs = []
    for index in range(frames):
        image = np.zeros((120, 160, 3), np.uint8)
        image[:] = RED
        image[20:60, 10 + index % 20: 50 + index % 20] = GREEN
        image[20:60, 90:130] = GREEN
        image[90:, :] = BLUE
        path = folder / "frames" / f"{index:04d}.png"
        cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        refs.append(FrameRef(index, index / 30, path))
    with Project.create(folder) as project:
        project.add_run(Run("r", Intrinsics(160, 120, 100.0, 100.0, 80.0, 60.0), 1000.0, refs))
    return folder


def labeled_frames(folder: Path) -> dict[int, list[tuple[str, str]]]:
    """(class, source) of each annotated frame's annotations, read by a plain SQLite reader."""
    db = sqlite3.connect(folder / DB_NAME)
    try:
        rows = db.execute("SELECT f.idx, c.name, a.source FROM annotations a JOIN frames f ON f.id = a.frame_id"
                          " JOIN classes c ON c.id = a.class_id ORDER BY f.idx, a.id").fetchall()
    finally:
        db.close()
    found: dict[int, list] = {}
    for index, name, source in rows:
        found.setdefault(index, []).append((name, source))
    return found


def kill_when(proc: subprocess.Popen, ready, poll: float = 0.02, timeout: float = 120.0) -> None:
    """SIGKILL ``proc`` as soon as ``ready()`` holds (checked every ``poll`` seconds); fail if it ends first."""
    deadline = time.monotonic() + timeout
    while not ready():
        assert proc.poll() is None, f"ended before it could be killed: {proc.communicate()[1][-2000:]}"
        assert time.monotonic() < deadline, "took too long to get under way"
        time.sleep(poll)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    assert proc.returncode == -signal.SIGKILL


def test_sigkill_mid_prelabel_leaves_each_frame_fully_labeled_or_untouched(tmp_path):
    frames = 300
    folder = colour_run(tmp_path / "p", frames)
    model = semantic_test_double(tmp_path / "m.onnx")
    proc = barnlab("prelabel", str(folder), "--run", "r", "--model-file", str(model), "--frames", "all", cap=False)
    kill_when(proc, lambda: len(labeled_frames(folder)) >= 3)
    with Project.open(folder) as project:
        assert project.integrity_check() == "ok"
    done = labeled_frames(folder)
    assert 3 <= len(done) < frames  # killed part way
    assert sorted(done) == list(range(len(done)))  # frames are stored in order, each whole
    assert all(sorted(found) == [("cow", "model"), ("cow", "model"), ("silage", "model")] for found in done.values())


def wal_written(folder: Path) -> bool:
    wal = folder / (DB_NAME + "-wal")
    return wal.exists() and wal.stat().st_size > 0


@pytest.mark.parametrize("moment", ["computing", "writing"])
def test_sigkill_mid_propagate_leaves_the_target_fully_labeled_or_untouched(tmp_path, moment):
    """Killed once the target frame is embedded (masks being computed), or as its transaction reaches the WAL."""
    project, _ = demo_subset_project(tmp_path / "demo", [0, 6], labeled=(0,))
    sources = sorted(a.class_name for a in project.annotations("demo", 0))
    folder = project.folder
    project.close()
    assert not wal_written(folder)
    embeddings = folder / "cache" / "embeddings"
    proc = barnlab("propagate", str(folder), "--run", "demo", "--from", "0", "--to", "1", cap=False)
    kill_when(proc, (lambda: any(embeddings.rglob("*.npz"))) if moment == "computing" else lambda: wal_written(folder),
              poll=0.02 if moment == "computing" else 0.0005)
    with Project.open(folder) as project:
        assert project.integrity_check() == "ok"
        target = sorted(a.class_name for a in project.annotations("demo", 1))
    assert target in ([], sources)
