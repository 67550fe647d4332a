"""Project store at scale: 10,000 frames and 50,000 annotations (realistic 640x480 RLE masks).

Times opening a project and listing its runs, loading a run, reading one frame's
annotations, and inserting one annotation (one transaction each, with the
store's synchronous=FULL, and with synchronous=NORMAL for comparison).
Run: ``.venv/bin/python tests/benchmarks/project_scale.py [--dir FOLDER]``.
"""

from __future__ import annotations

import argparse
import itertools
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from labeling import masks  # noqa: E402
from labeling.project import Project  # noqa: E402
from labeling.run import FrameRef, Intrinsics, Run  # noqa: E402

WIDTH, HEIGHT = 640, 480
RUNS = (("alley_north", 6000), ("alley_south", 4000))
PER_FRAME = (("cow", 4), ("silage", 1))
STRIDE = 15
DISTINCT_MASKS = 400
TARGET_OPEN_S = 1.0
TARGET_INSERT_MS = 5.0


def blob_mask(rng: np.random.Generator, silage: bool) -> np.ndarray:
    """A cow-sized blob or a windrow band with a ragged, noise-driven outline, like a segmenter's mask."""
    noise = cv2.GaussianBlur(rng.standard_normal((HEIGHT, WIDTH)).astype(np.float32), (0, 0), 6)
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH]
    if silage:
        top = 300 + 40 * np.sin(x / rng.uniform(60, 120))
        shape = (y > top) & (y < top + rng.uniform(80, 140))
    else:
        cx, cy = rng.uniform(80, WIDTH - 80), rng.uniform(60, HEIGHT - 60)
        shape = ((x - cx) / rng.uniform(60, 160)) ** 2 + ((y - cy) / rng.uniform(40, 110)) ** 2 < 1
    return shape & (noise > -0.15) | shape & (cv2.erode(shape.astype(np.uint8), np.ones((15, 15))) > 0)


def build(folder: Path) -> tuple[Project, list[dict]]:
    rng = np.random.default_rng(2024)
    cows = [masks.encode(blob_mask(rng, False)) for _ in range(DISTINCT_MASKS)]
    silage = [masks.encode(blob_mask(rng, True)) for _ in range(DISTINCT_MASKS // 4)]
    project = Project.create(folder)
    intrinsics = Intrinsics(WIDTH, HEIGHT, 615.9, 616.2, 321.4, 238.7)
    n = 0
    for name, count in RUNS:
        images = folder / "runs" / name
        frames = [FrameRef(i, 1.7e9 + i / 15, images / "color" / f"{i:06d}.png", images / "depth" / f"{i:06d}.png",
                           1.7e9 + i / 15, i % STRIDE == 0) for i in range(count)]
        project.add_run(Run(name, intrinsics, 1000.0, frames, source=f"/data/{name}.bag", source_format="bag"))
        rows = []
        for i in range(count):
            for class_name, k in PER_FRAME:
                pool = cows if class_name == "cow" else silage
                for _ in range(k):
                    rows.append((name, i, class_name, pool[n % len(pool)], "propagated", {"from": i - i % STRIDE}))
                    n += 1
        project.add_annotations(rows)
    return project, cows


def timed(fn, repeats: int) -> list[float]:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return times


def open_and_list(folder: Path) -> None:
    with Project.open(folder) as project:
        runs = project.runs()
        run = project.run(runs[0].name)
        project.annotations(runs[0].name, run.labeling_frames()[200].index)


def open_and_close(folder: Path) -> None:
    with Project.open(folder) as project:
        project.runs()


def insert_times(project: Project, pool: list[np.ndarray], count: int) -> list[float]:
    """Insert bool masks as the editor does (the time includes RLE encoding)."""
    counter = itertools.count()

    def one() -> None:
        k = next(counter)
        project.add_annotation("alley_north", (k * 15) % 6000, "cow", pool[k % len(pool)], "manual",
                               {"points": [[320, 240, 1]]})
    return timed(one, count)


def row(name: str, times: list[float], target: str = "") -> str:
    ms = sorted(t * 1000 for t in times)
    p95 = ms[min(len(ms) - 1, int(round(0.95 * (len(ms) - 1))))]
    return f"| {name:<44} | {statistics.median(ms):9.2f} | {p95:8.2f} | {ms[-1]:8.2f} | {len(ms):4d} | {target:<8} |"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dir", type=Path, help="where to build the project and keep it (default: a temporary "
                                                 "folder, removed at the end)")
    parser.add_argument("--inserts", type=int, default=300)
    args = parser.parse_args()
    base = args.dir or Path(tempfile.mkdtemp(prefix="barnlab-scale-"))
    folder = base / "project"

    start = time.perf_counter()
    project, cows = build(folder)
    edited = [masks.decode(rle) for rle in cows[:20]]
    frames = sum(r.frame_count for r in project.runs())
    annotations = project._db.execute("SELECT COUNT(*), AVG(LENGTH(rle)) FROM annotations").fetchone()
    print(f"built {frames} frames, {annotations[0]} annotations (mean RLE {annotations[1]:.0f} chars) "
          f"in {time.perf_counter() - start:.1f} s; database {(folder / 'barnlab.sqlite').stat().st_size / 1e6:.1f} MB"
          f" in {folder}")

    name = project.runs()[0].name
    frame = project.run(name).labeling_frames()[200].index
    assert len(project.annotations(name, frame)) == sum(k for _, k in PER_FRAME)
    lines = [
        row("open, list runs, load run, frame annotations", timed(lambda: open_and_list(folder), 10),
            f"< {TARGET_OPEN_S * 1000:.0f} ms"),
        row("  Project.open + runs() + close", timed(lambda: open_and_close(folder), 10)),
        row(f"  Project.run({name!r}) ({RUNS[0][1]} frames)", timed(lambda: project.run(name), 10)),
        row("  annotations(run, frame)", timed(lambda: project.annotations(name, frame), 50)),
        row("  labeled_counts(run)", timed(lambda: project.labeled_counts(name), 10)),
        row("add_annotation, synchronous=FULL (store)", insert_times(project, edited, args.inserts),
            f"< {TARGET_INSERT_MS:.0f} ms"),
    ]
    project._db.execute("PRAGMA synchronous=NORMAL")  # comparison only; the store keeps FULL
    lines.append(row("add_annotation, synchronous=NORMAL (compare)", insert_times(project, edited, args.inserts)))
    project.close()
    if args.dir is None:
        shutil.rmtree(base)
    print(f"| {'operation':<44} | {'median ms':>9} | {'p95 ms':>8} | {'max ms':>8} | {'n':>4} | {'target':<8} |")
    print(f"|{'-' * 46}|{'-' * 11}|{'-' * 10}|{'-' * 10}|{'-' * 6}|{'-' * 10}|")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
