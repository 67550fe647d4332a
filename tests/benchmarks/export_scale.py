"""Benchmark: export 10,000 annotated 640×480 frames to COCO (target: under 30 s), time per stage.

    .venv/bin/python tests/benchmarks/export_scale.py [--frames N] [--runs R] [--folds K] [--format F] [--keep DIR]

Builds a project of R runs with silage and cow blob masks on every frame
(200 distinct PNG images and mask sets, hard-linked and reused under distinct
file names), plans a K-fold blocks split, then exports it to COCO with the
split (one JSON per fold and role) and without. The 30 s target is for COCO.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from tests.support.labeled_project import blob_masks  # noqa: E402
from labeling import masks  # noqa: E402
from labeling.export import export  # noqa: E402
from labeling.project import Project  # noqa: E402
from labeling.run import FrameRef, Intrinsics, Run  # noqa: E402
from labeling.splits import SplitPlan, plan_split, save_split  # noqa: E402

HEIGHT, WIDTH = 480, 640
POOL = 200


def build(folder: Path, frames: int, runs: int) -> Project:
    import cv2

    rng = np.random.default_rng(0)
    pool_dir = folder / "pool"
    pool_dir.mkdir(parents=True)
    pool = []
    for i in range(POOL):
        blobs = blob_masks(rng, HEIGHT, WIDTH)
        image = rng.integers(60, 120, (HEIGHT, WIDTH, 3), dtype=np.uint8)
        for name, colour in (("silage", (60, 170, 60)), ("cow", (30, 30, 30))):
            if name in blobs:
                image[blobs[name]] = colour
        cv2.imwrite(str(pool_dir / f"{i}.png"), image)
        pool.append((pool_dir / f"{i}.png", {name: masks.encode(m) for name, m in blobs.items()}))
    project = Project.create(folder / "project")
    per_run = frames // runs
    items = []
    for r in range(runs):
        name = f"run{r}"
        frame_dir = folder / "frames" / name
        frame_dir.mkdir(parents=True)
        refs = []
        for i in range(per_run):
            path = frame_dir / f"{1700000000 + r * 1000 + i / 15:.6f}.png"
            os.link(pool[(r * per_run + i) % POOL][0], path)
            refs.append(FrameRef(i, 1700000000 + r * 1000 + i / 15, path))
            items += [(name, i, cls, rle, "manual", {}) for cls, rle in pool[(r * per_run + i) % POOL][1].items()]
        project.add_run(Run(name, Intrinsics(WIDTH, HEIGHT, 525.0, 525.0, 319.5, 239.5), 1000.0, refs))
    project.add_annotations(items)
    return project


class StageClock:
    """A progress callback noting when each stage (the progress text) starts."""

    def __init__(self):
        self.starts: list[tuple[str, float]] = []

    def __call__(self, done: int, total: int, text: str) -> None:
        if not self.starts or self.starts[-1][0] != text:
            self.starts.append((text, time.perf_counter()))

    def table(self, end: float) -> list[tuple[str, float]]:
        ends = [t for _, t in self.starts[1:]] + [end]
        return [(name, stop - start) for (name, start), stop in zip(self.starts, ends)]


def timed_export(project: Project, out: Path, format: str, split: str | None) -> tuple[list, float, dict]:
    clock = StageClock()
    start = time.perf_counter()
    manifest = export(project, out, format, split=split, progress=clock)
    end = time.perf_counter()
    return clock.table(end), end - start, manifest


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=10_000)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--folds", type=int, default=5)
    parser.add_argument("--format", choices=("coco", "semantic"), default="coco")
    parser.add_argument("--keep", help="build in this folder and keep it (default: a temporary folder)")
    args = parser.parse_args()
    folder = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="barnlab-export-bench-"))
    t0 = time.perf_counter()
    project = build(folder, args.frames, args.runs)
    annotations = len(project.annotations())
    t1 = time.perf_counter()
    result = plan_split(project, SplitPlan(folds=args.folds, buffer_frames=5))
    t2 = time.perf_counter()
    save_split(project, "cv", result)
    t3 = time.perf_counter()
    print(f"project: {args.frames} frames of {WIDTH}x{HEIGHT} in {args.runs} runs, {annotations} annotations "
          f"(built in {t1 - t0:.1f} s)")
    print(f"{'stage':32} {'seconds':>8}")
    print(f"{'plan split (' + str(args.folds) + ' folds)':32} {t2 - t1:8.2f}")
    print(f"{'store split':32} {t3 - t2:8.2f}")
    totals = {}
    for split in ("cv", None):
        stages, total, manifest = timed_export(project, folder / f"export-{split or 'all'}", args.format, split)
        label = f"export {args.format}, " + (f"split {split}" if split else "no split")
        for name, seconds in stages:
            print(f"{'  ' + label + ': ' + name:32} {seconds:8.2f}")
        print(f"{label:32} {total:8.2f}   ({len(manifest['counts']['files'])} annotation/list files)")
        totals[label] = total
    project.close()
    worst = max(totals.values())
    print(f"slowest export {worst:.2f} s: {'PASS' if worst < 30 else 'FAIL'} (target < 30 s)")
    if not args.keep:
        import shutil

        shutil.rmtree(folder)
    return 0 if worst < 30 else 1


if __name__ == "__main__":
    sys.exit(main())
