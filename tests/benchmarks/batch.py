"""Batch benchmark: four demo runs reconstructed one after the other, on the local process pool, and on a
local Ray (``ray.init()``), in one invocation; prints the wall times and their ratios to the sequential one.

Each engine gets a fresh copy of the same project (runs of ``--frames`` demo frames, CPU, 1 cm voxels), so
nothing is skipped as current. On a 2-core machine expect at most 2x; spawning workers (each imports
Open3D) and starting Ray are part of the measured time.

Run: ``.venv/bin/python tests/benchmarks/batch.py [--frames 40] [--workers N] [--work DIR]``.
"""

from __future__ import annotations

import argparse
import multiprocessing
import shutil
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from reconstruction.batch import batch_tasks, make_engine, run_batch  # noqa: E402
from reconstruction.batch_tasks import execute  # noqa: E402
from tests.support.batch_project import batch_project  # noqa: E402

RUNS = ("run_1", "run_2", "run_3", "run_4")
OPTIONS = {"config": {"device": "cpu"}}


def sequential(folder: Path) -> None:
    for task in batch_tasks(folder, "reconstruct", None, OPTIONS):
        execute(task)


def on_engine(folder: Path, name: str, workers: int | None) -> None:
    engine = make_engine(name, workers=workers)
    try:
        report = run_batch(batch_tasks(folder, "reconstruct", None, OPTIONS), engine)
    finally:
        engine.close()
    if report.failed or report.skipped:
        raise SystemExit(f"{name}: {report.summary()}: {[o.error for o in report.failed]}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=40, help="frames per run (default 40)")
    parser.add_argument("--workers", type=int, help="process pool size (default: CPUs, at most 4)")
    parser.add_argument("--work", type=Path, help="working folder (default: a temporary one)")
    args = parser.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="barnlab-batch-"))
    template = batch_project(work / "template", args.frames, RUNS, broken=False)
    rows = []
    for label, run in (("sequential", sequential),
                       ("process pool", lambda f: on_engine(f, "local", args.workers)),
                       ("ray (local)", lambda f: on_engine(f, "ray", None))):
        folder = Path(shutil.copytree(template, work / f"engine_{len(rows)}"))
        start = time.perf_counter()
        run(folder)
        rows.append((label, time.perf_counter() - start))
    print(f"\n{len(RUNS)} demo runs x {args.frames} frames, CPU reconstruction, {multiprocessing.cpu_count()} CPUs")
    print(f"{'engine':14} {'wall s':>8} {'vs sequential':>14}")
    for label, seconds in rows:
        print(f"{label:14} {seconds:8.1f} {rows[0][1] / seconds:13.2f}x")
    if not args.work:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
