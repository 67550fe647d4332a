"""Canvas images (labeling.overlay) and frame states (labeling.frame_state)."""

from __future__ import annotations

import cv2
import numpy as np

from labeling import overlay
from labeling.frame_state import frame_states, next_unlabeled
from labeling.project import Project
from labeling.run import FrameRef, Intrinsics, Run


def disc(shape, center, radius) -> np.ndarray:
    yy, xx = np.mgrid[0:shape[0], 0:shape[1]]
    return (xx - center[0]) ** 2 + (yy - center[1]) ** 2 <= radius ** 2


def test_compose_overlay_fills_with_opacity_borders_opaque_later_on_top():
    a, b = disc((60, 80), (30, 30), 15), disc((60, 80), (45, 30), 15)
    rgba = overlay.compose_overlay((60, 80), [(a, (230, 25, 75)), (b, (60, 180, 75))], 0.4, highlight=0)
    assert tuple(rgba[30, 22]) == (230, 25, 75, 102)  # inside a only
    assert tuple(rgba[30, 38]) == (60, 180, 75, 102)  # both: the later layer wins
    assert rgba[30, 15, 3] == 255 and tuple(rgba[30, 15, :3]) == (230, 25, 75)  # a's border pixel
    assert tuple(rgba[30, 17]) == (255, 255, 255, 255)  # highlighted layer: white inner border
    assert rgba[5, 5, 3] == 0
    assert overlay.compose_overlay((60, 80), [(a, (1, 2, 3))], 2.0)[30, 22, 3] == 255  # opacity clipped


def test_mask_outline_polygons_redraw_the_mask_with_its_hole():
    ring = disc((100, 100), (50, 50), 30) & ~disc((100, 100), (50, 50), 12)
    polygons = overlay.mask_outline(ring)
    assert len(polygons) == 2
    filled = np.zeros((100, 100), np.uint8)
    for polygon in polygons:
        layer = np.zeros_like(filled)
        cv2.fillPoly(layer, [polygon.astype(np.int32)], 1)
        filled ^= layer  # even-odd: the hole's polygon takes its pixels out again
    assert (filled.astype(bool) ^ ring).sum() < 0.08 * ring.sum()
    assert overlay.mask_outline(np.zeros((5, 5), bool)) == []


def test_depth_colormap_and_depth_readout():
    depth = np.zeros((40, 60), np.uint16)
    depth[:, 10:30] = 5000
    depth[:, 30:] = 15000
    rgb = overlay.depth_colormap(depth)
    assert rgb.shape == (40, 60, 3) and rgb.dtype == np.uint8
    assert not rgb[:, :10].any()  # missing depth is black
    assert not np.array_equal(rgb[0, 15], rgb[0, 45])  # near and far differ
    assert not overlay.depth_colormap(np.zeros((4, 4), np.uint16)).any()
    assert overlay.depth_at(depth, 40.7, 3.2, 5000.0) == 3.0
    assert overlay.depth_at(depth, 5, 3, 5000.0) is None
    assert overlay.depth_at(depth, 60, 3, 5000.0) is None and overlay.depth_at(depth, -1, 3, 5000.0) is None
    assert overlay.depth_at(None, 1, 1, 5000.0) is None


def test_annotation_at_picks_the_topmost_mask():
    a, b = disc((50, 50), (20, 20), 10), disc((50, 50), (28, 20), 10)
    assert overlay.annotation_at([a, b], 24, 20) == 1
    assert overlay.annotation_at([a, b], 12, 20) == 0
    assert overlay.annotation_at([a, b], 45, 45) is None and overlay.annotation_at([a, b], 99, 1) is None
    assert overlay.hex_rgb("#e6194b") == (230, 25, 75)


def test_frame_states_and_next_unlabeled(tmp_path):
    image = tmp_path / "c.png"
    cv2.imwrite(str(image), np.zeros((8, 8, 3), np.uint8))
    frames = [FrameRef(i, float(i), image, labeling=i % 2 == 0) for i in range(10)]
    with Project.create(tmp_path / "p") as project:
        project.add_run(Run("r", Intrinsics(8, 8, 5, 5, 4, 4), 1000.0, frames))
        project.add_annotation("r", 2, "cow", np.ones((8, 8), bool), "manual")
        project.set_frame_status("r", 4, "skipped")
        project.set_frame_status("r", 6, "in_progress")
        project.set_frame_status("r", 0, "done")
        states = frame_states(project, "r")
    assert states == {0: "done", 2: "labeled", 4: "skipped", 6: "in_progress", 8: "todo"}
    assert next_unlabeled(states, 0) == 8
    assert next_unlabeled(states, 8) is None
    assert next_unlabeled({0: "todo", 2: "done", 4: "todo"}, 4) == 0  # wraps around
    assert next_unlabeled(states, None) == 8
