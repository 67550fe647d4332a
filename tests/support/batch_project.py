"""A project with short demo runs for the batch tests and benchmark; the third may have a corrupt depth frame.

The runs are copies of one rendered demo subset (rendering is the slow part),
each in its own folder under ``runs/``. Frame 0 of each carries the exact masks.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

from labeling.demo.demo_run import exact_masks
from labeling.project import Project
from tests.support.demo_subset import demo_subset_project

RUNS = ("alley_a", "alley_b", "alley_c")
BROKEN_RUN, BROKEN_FRAME = "alley_c", 5


def batch_project(folder: Path, frames: int = 8, runs: tuple[str, ...] = RUNS, broken: bool = True) -> Path:
    """Create the project in ``folder/project`` (``runs``; with ``broken``, BROKEN_RUN's frame BROKEN_FRAME truncated)."""
    base, _ = demo_subset_project(folder / "render", list(range(0, 2 * frames, 2)), labeled=())
    template = base.run("demo")
    base.close()
    project = Project.create(folder / "project")
    for name in runs:
        run_dir = Path(shutil.copytree(Path(template.source), folder / "project" / "runs" / name))
        refs = [dataclasses.replace(f, color_path=run_dir / "color" / f.color_path.name,
                                    depth_path=run_dir / "depth" / f.depth_path.name) for f in template.frames]
        run = dataclasses.replace(template, name=name, frames=refs, source=str(run_dir))
        project.add_run(run)
        for class_name, found in exact_masks(run, 0).items():
            for mask in found:
                project.add_annotation(name, 0, class_name, mask, "groundtruth")
    if broken:
        damaged = folder / "project" / "runs" / BROKEN_RUN / "depth" / f"{BROKEN_FRAME:06d}.png"
        damaged.write_bytes(damaged.read_bytes()[:200])
    project.close()
    shutil.rmtree(folder / "render")
    return folder / "project"
