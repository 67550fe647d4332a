"""A small project holding a few frames of the demo scene (rendering all 150 takes about a minute).

The run has the demo layout (``color``, ``depth``, ``labels`` folders, format
``demo``), so :func:`labeling.demo.demo_run.exact_masks` works on it; its frame
``i`` is demo frame ``demo_indices[i]``. The ground-truth poses are returned too.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np

from labeling.demo.demo_run import SOURCE_FORMAT, exact_masks
from labeling.demo.render import intrinsics, render_frame
from labeling.demo.scene import DemoScene
from labeling.demo.sensor import DEPTH_SCALE
from labeling.project import Project
from labeling.run import FrameRef, Run


def demo_subset_project(folder: Path, demo_indices: list[int], seed: int = 0,
                        labeled: tuple[int, ...] = (0,)) -> tuple[Project, list[np.ndarray]]:
    """The project (run ``demo``) and the world_from_camera pose of each frame.

    Frames in ``labeled`` carry the exact masks as annotations (source ``groundtruth``).
    """
    scene = DemoScene.build(seed)
    run_dir = folder / "runs" / "demo"
    for sub in ("color", "depth", "labels"):
        (run_dir / sub).mkdir(parents=True)
    refs, poses = [], []
    for i, demo_index in enumerate(demo_indices):
        frame = render_frame(scene, demo_index)
        name = f"{i:06d}.png"
        cv2.imwrite(str(run_dir / "color" / name), frame.color[..., ::-1])
        cv2.imwrite(str(run_dir / "depth" / name), frame.depth)
        cv2.imwrite(str(run_dir / "labels" / name), frame.labels)
        refs.append(FrameRef(i, float(demo_index), run_dir / "color" / name, run_dir / "depth" / name))
        poses.append(frame.world_from_camera)
    run = Run("demo", intrinsics("small"), DEPTH_SCALE, refs, None, str(run_dir), SOURCE_FORMAT)
    project = Project.create(folder)
    project.add_run(run)
    for i in labeled:
        for name, found in exact_masks(run, i).items():
            for mask in found:
                project.add_annotation("demo", i, name, mask, "groundtruth")
    return project, poses


def relative(poses: list[np.ndarray], source: int, target: int) -> np.ndarray:
    """target_from_source from world_from_camera poses."""
    return np.linalg.inv(poses[target]) @ poses[source]


def demo_subset_template(folder: Path, demo_indices: list[int], labeled: tuple[int, ...] = ()) -> Path:
    """Build a subset project once and close it; tests take a :func:`fresh_copy` of it."""
    project, _ = demo_subset_project(folder, demo_indices, labeled=labeled)
    project.close()
    return folder


def fresh_copy(template: Path, tmp_path: Path) -> Path:
    """A copy of ``template`` under ``tmp_path`` that a test may change."""
    return Path(shutil.copytree(template, tmp_path / "project"))
