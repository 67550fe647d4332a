"""Builds small labeled projects for the dataset tests: PNG frames of a feed alley, silage and cow blobs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from labeling import masks
from labeling.project import Project
from labeling.run import FrameRef, Intrinsics, Run


def blob_masks(rng: np.random.Generator, height: int, width: int) -> dict[str, np.ndarray]:
    """A silage windrow band along the bottom and 0-2 elliptical cows above it, often overlapping the band."""
    import cv2

    silage = np.zeros((height, width), np.uint8)
    top = int(height * rng.uniform(0.55, 0.75))
    wave = (np.sin(np.linspace(0, rng.uniform(2, 8), width) + rng.uniform(0, 6)) * height * 0.05).astype(int)
    points = np.array([(x, top + wave[x]) for x in range(0, width, max(1, width // 16))]
                      + [(width - 1, height - 1), (0, height - 1)], np.int32)
    cv2.fillPoly(silage, [points], 1)
    result = {"silage": silage.astype(bool)}
    cow = np.zeros((height, width), np.uint8)
    for _ in range(int(rng.integers(0, 3))):
        center = (int(rng.integers(0, width)), int(rng.integers(height // 4, int(height * 0.8))))
        axes = (int(rng.integers(width // 10, width // 4)), int(rng.integers(height // 10, height // 4)))
        cv2.ellipse(cow, center, axes, float(rng.uniform(0, 180)), 0, 360, 1, -1)
    if cow.any():
        result["cow"] = cow.astype(bool)
    return result


def make_project(folder: Path, runs: dict[str, int], size: tuple[int, int] = (48, 64), seed: int = 0,
                 labeled: float = 1.0, images: bool = True, fps: float = 30.0) -> Project:
    """A project with ``runs`` (name -> frame count); a ``labeled`` share of frames carries silage/cow masks.

    With ``images`` each frame is a real PNG (a grey alley with the silage and
    cows painted in); without, the colour paths point at files never written.
    """
    import cv2

    rng = np.random.default_rng(seed)
    height, width = size
    project = Project.create(folder)
    items = []
    for name, count in runs.items():
        frames_dir = folder / "frames" / name
        frames_dir.mkdir(parents=True, exist_ok=True)
        start = float(rng.uniform(0, 1000))
        refs = [FrameRef(i, start + i / fps, frames_dir / f"{start + i / fps:.6f}.png") for i in range(count)]
        project.add_run(Run(name, Intrinsics(width, height, 50.0, 50.0, width / 2, height / 2), 1000.0, refs))
        for ref in refs:
            blobs = blob_masks(rng, height, width) if rng.random() < labeled else {}
            if images:
                image = np.full((height, width, 3), 90, np.uint8)
                image[blobs.get("silage", np.zeros((height, width), bool))] = (60, 170, 60)
                image[blobs.get("cow", np.zeros((height, width), bool))] = (30, 30, 30)
                image += rng.integers(0, 20, image.shape, dtype=np.uint8)
                cv2.imwrite(str(ref.color_path), image)
            items += [(name, ref.index, cls, masks.encode(m), "manual", {}) for cls, m in blobs.items()]
    if items:
        project.add_annotations(items)
    return project
