"""Mask sources: annotations with the skip and nearest policies, combination, and argument errors."""

from __future__ import annotations

import numpy as np
import pytest

import tests.support.synthetic_room as room
from labeling.errors import BarnlabError
from labeling.project import Project
from reconstruction.mask_sources import AnnotationMasks, MaskContext, build_mask_sources, union
from reconstruction.rgbd import dilate


@pytest.fixture
def project(tmp_path):
    run, _ = room.write_run(tmp_path / "frames", count=8)
    with Project.create(tmp_path / "project") as project:
        project.add_run(run)
        cow = np.zeros((run.intrinsics.height, run.intrinsics.width), bool)
        cow[40:60, 50:80] = True
        project.add_annotation("room", 2, "cow", cow, "manual")
        project.add_annotation("room", 2, "cow", np.roll(cow, 40, axis=1), "manual")
        project.add_annotation("room", 2, "silage", np.roll(cow, 30, axis=0), "manual")
        project.add_annotation("room", 6, "cow", np.roll(cow, 20, axis=0), "manual")
        yield project, run, cow


def _mask(source, run, index):
    return source.mask(MaskContext(run.load(index)))


def test_annotation_masks_union_the_chosen_classes(project):
    project, run, cow = project
    source = AnnotationMasks(project, "room", ["cow"])
    assert source.labeled_frames == [2, 6]
    two = _mask(source, run, 2)
    assert two.sum() == 2 * cow.sum()  # both cows, not the silage
    both = _mask(AnnotationMasks(project, "room", ["cow", "silage"]), run, 2)
    assert both.sum() == 3 * cow.sum()


def test_frames_without_annotations_follow_the_policy(project):
    project, run, cow = project
    assert _mask(AnnotationMasks(project, "room", ["cow"], missing="skip"), run, 3) is None
    nearest = AnnotationMasks(project, "room", ["cow"], missing="nearest", growth=2)
    # Frame 3 is one frame from labeled frame 2: its mask grown by 2 pixels.
    expected = dilate(_mask(nearest, run, 2), 2)
    assert np.array_equal(_mask(nearest, run, 3), expected)
    # Frame 5 is nearest to frame 6.
    assert _mask(nearest, run, 5)[60:80, 50:80].all()
    far = AnnotationMasks(project, "room", ["cow"], missing="nearest", max_gap=1)
    assert _mask(far, run, 0) is None


def test_build_mask_sources_parses_a_comma_list(project):
    project, run, _ = project
    sources = build_mask_sources("annotations, residual", project, "room", ["cow"])
    assert [s.needs_raycast for s in sources] == [False, True]
    assert build_mask_sources("none", project, "room") == []
    with pytest.raises(BarnlabError, match="unknown mask source 'cows'"):
        build_mask_sources("cows", project, "room")
    with pytest.raises(BarnlabError, match="^the model mask source needs a model file ") as error:
        build_mask_sources("model", project, "room")
    assert error.value.setting == "model file"
    with pytest.raises(BarnlabError, match="no class named horse"):
        build_mask_sources("annotations", project, "room", ["horse"])


def test_union_ignores_missing_masks():
    a = np.zeros((4, 4), bool)
    a[0] = True
    b = np.zeros((4, 4), bool)
    b[:, 0] = True
    assert union([None, None]) is None
    assert union([a, None, b]).sum() == 7
