"""The 3D tab's status text (offscreen, the 3D view is never created): tracked share, warning, errors."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import tests.support.synthetic_room as room
from app.reconstruction_panel import ReconstructionPanel
from labeling.project import Project

RESIDUAL = "residual against the model (no labels)"  # needs no classes or annotations


def _project(folder, spoiled=(), blank=False) -> Project:
    run, _ = room.write_run(folder / "frames", count=6, tilt=20.0)
    room.spoil_depth(run, spoiled)
    if blank:
        for ref in run.frames:
            cv2.imwrite(str(ref.depth_path), np.zeros((run.intrinsics.height, run.intrinsics.width), np.uint16))
    project = Project.create(folder / "project")
    project.add_run(run)
    return project


@pytest.fixture
def panel(qtbot):
    widget = ReconstructionPanel()
    qtbot.addWidget(widget)
    yield widget
    widget.shut_down()


def _reconstruct(qtbot, panel, project) -> str:
    panel.set_project(project)
    panel.masking_box.setCurrentText(RESIDUAL)
    panel.voxel_box.setValue(2.0)
    qtbot.waitUntil(lambda: not panel.busy(), timeout=60000)
    panel.reconstruct_button.click()
    qtbot.waitUntil(lambda: not panel.busy(), timeout=120000)
    return panel.status.text()


def test_the_tab_shows_the_tracked_share_and_warns_when_it_is_low(qtbot, panel, tmp_path):
    with _project(tmp_path, spoiled=(3, 4)) as project:
        text = _reconstruct(qtbot, panel, project)
    assert "masked: tracked 4 of 6 frames (67 %); 2 lost" in text
    assert "unmasked: tracked 4 of 6 frames (67 %); 2 lost" in text
    assert "masked: warning: only 67 % of the frames were tracked (below 80 %)" in text
    assert panel.current is not None


def test_the_tab_shows_an_empty_model_as_an_error_with_the_share(qtbot, panel, tmp_path):
    with _project(tmp_path, blank=True) as project:
        text = _reconstruct(qtbot, panel, project)
    assert "the model is empty, no frame was integrated" in text and "of 6 frames" in text
    assert panel.current is None
    assert not (tmp_path / "project" / "cache" / "reconstructions" / "room").exists() or not any(
        (tmp_path / "project" / "cache" / "reconstructions" / "room").rglob("mesh.ply"))


def test_the_camera_choice_sets_how_old_the_tracked_surface_must_be(qtbot, panel, tmp_path):
    """A robot's pass along an alley (the default) tracks against surface fused from 30 frames; a hand-held
    camera against all of it."""
    with _project(tmp_path) as project:
        panel.set_project(project)
        qtbot.waitUntil(lambda: not panel.busy(), timeout=60000)
        assert panel.settings().config().track_min_weight == 30.0
        panel.path_box.setCurrentText("anywhere (hand-held)")
        qtbot.waitUntil(lambda: not panel.busy(), timeout=60000)
        assert panel.settings().config().track_min_weight == 0.0
