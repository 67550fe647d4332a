"""Synthetic walking cows composited into real fr1_rpy frames: exact masks, nearer surface wins, determinism."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from labeling.errors import InputError
from labeling.project import Project
from labeling.run import read_color, read_depth
from labeling.sources import tum
from labeling.sources.common import ImportOptions
from labeling.demo.composite import (CompositeConfig, ObjectLayer, add_to_project, composite, composite_run,
                                     interpolate_pose, open_composite, place_objects, read_mask)
from reconstruction.composited_masks import CompositedMasks
from reconstruction.mask_sources import MaskContext
from labeling.trajectory import read_tum, write_tum

FRAMES = 3


@pytest.fixture(scope="module")
def source_run():
    from tests.conftest import shared_data

    return tum.read(shared_data("tum_fr1_rpy_0_119"), ImportOptions())


@pytest.fixture(scope="module")
def composited(source_run, tmp_path_factory):
    return composite_run(source_run, tmp_path_factory.mktemp("objects") / "fr1_objects", CompositeConfig(seed=4),
                         frames=FRAMES)


def layer(depth_m: np.ndarray, value: int) -> ObjectLayer:
    hit = np.isfinite(depth_m)
    return ObjectLayer(np.full((*depth_m.shape, 3), value, np.uint8),
                       np.where(hit, np.round(np.nan_to_num(depth_m, posinf=0) * 5000), 0).astype(np.uint16),
                       depth_m, hit)


def test_nearer_surface_wins_and_object_fills_scene_holes():
    scene_depth = np.array([[5000, 5000, 0, 10000]], np.uint16)  # 1 m, 1 m, hole, 2 m
    scene_color = np.zeros((1, 4, 3), np.uint8)
    objects = np.array([[0.5, 1.5, 1.5, np.inf]])  # in front, behind, in a hole, nothing
    color, depth, mask = composite(scene_color, scene_depth, layer(objects, 200), layer(objects, 200), 5000.0)
    assert mask.tolist() == [[True, False, True, False]]
    assert depth.tolist() == [[2500, 5000, 7500, 10000]]
    assert color[0, :, 0].tolist() == [200, 0, 200, 0]


def test_colour_and_depth_layers_both_count_for_the_mask():
    scene_depth = np.full((1, 2), 10000, np.uint16)
    colour_layer = layer(np.array([[1.0, np.inf]]), 90)
    depth_layer = layer(np.array([[np.inf, 1.0]]), 90)
    color, depth, mask = composite(np.zeros((1, 2, 3), np.uint8), scene_depth, colour_layer, depth_layer, 5000.0)
    assert mask.all()
    assert color[0, :, 0].tolist() == [90, 0] and depth.tolist() == [[10000, 5000]]


def test_masks_hold_exactly_the_changed_pixels_and_objects_are_in_front(source_run, composited):
    coverage = composited.meta["composited_objects"]["coverage"]
    assert len(composited.frames) == FRAMES and min(coverage) > 0.1
    for ref, new in zip(source_run.frames, composited.frames):
        mask = read_mask(Path(composited.source), new)
        old_depth, new_depth = read_depth(ref.depth_path), read_depth(new.depth_path)
        old_color, new_color = read_color(ref.color_path), read_color(new.color_path)
        assert np.count_nonzero(mask) / mask.size == pytest.approx(coverage[new.index])
        # Outside the mask nothing changed.
        assert np.array_equal(old_depth[~mask], new_depth[~mask])
        assert np.array_equal(old_color[~mask], new_color[~mask])
        # Inside it the object replaced the scene: in front of it where both have depth (noise aside).
        both = mask & (old_depth > 0) & (new_depth > 0)
        assert np.mean(new_depth[both] < old_depth[both]) > 0.97
        nearer_m = (old_depth[both].astype(float) - new_depth[both]) / 5000.0
        assert np.median(nearer_m) > 0.1
        # The object's own depth is where it was placed (0.8-1.1 m, its body 0.1-0.3 m thick), mostly measured.
        measured = new_depth[mask] > 0
        assert measured.mean() > 0.9
        assert 0.5 < np.median(new_depth[mask][measured]) / 5000.0 < 1.3


def test_objects_walk_in_world_coordinates(source_run):
    groundtruth = read_tum(source_run.groundtruth)
    stamps = np.array([f.depth_timestamp for f in source_run.frames])
    config = CompositeConfig(objects=2, seed=1)
    for obj in place_objects(groundtruth, stamps, config):
        camera = interpolate_pose(groundtruth, obj.reference_time)
        body = obj.parts(obj.reference_time)[0].center
        ahead = np.linalg.inv(camera)[:3, :3] @ body + np.linalg.inv(camera)[:3, 3]
        assert config.distance[0] - 0.01 < ahead[2] < config.distance[1] + 0.01
        later = obj.parts(obj.reference_time + 0.5)[0].center
        assert config.speed[0] - 0.01 < np.linalg.norm(later - body) / 0.5 < config.speed[1] + 0.01


def test_same_seed_same_frames_other_seed_other_frames(source_run, composited, tmp_path):
    again = composite_run(source_run, tmp_path / "again", CompositeConfig(seed=4), frames=1)
    other = composite_run(source_run, tmp_path / "other", CompositeConfig(seed=5), frames=1)
    first = composite_run(source_run, tmp_path / "first", CompositeConfig(seed=4), frames=1)
    for kind in ("color_path", "depth_path"):
        a, b, c = (getattr(r.frames[0], kind).read_bytes() for r in (first, again, other))
        assert a == b and a != c


def test_reopened_run_and_project_annotations(composited, tmp_path):
    run = open_composite(composited.source)
    assert run.intrinsics == composited.intrinsics and run.depth_scale == 5000.0
    assert [f.depth_timestamp for f in run.frames] == pytest.approx([f.depth_timestamp for f in composited.frames])
    with Project.create(tmp_path / "project") as project:
        add_to_project(project, run)
        annotations = project.annotations(run.name, class_name="cow")
        assert [a.frame_index for a in annotations] == list(range(FRAMES))
        assert {a.source for a in annotations} == {"groundtruth"}
        for annotation in annotations:
            frame = run.load(annotation.frame_index)
            expected = CompositedMasks(run).mask(MaskContext(frame))
            assert np.array_equal(annotation.mask(), expected)


def test_bad_inputs(source_run, composited, tmp_path):
    with pytest.raises(InputError, match="already exists"):
        composite_run(source_run, composited.source, frames=1)
    with pytest.raises(InputError, match="no ground-truth"):
        composite_run(dataclasses.replace(source_run, groundtruth=None), tmp_path / "x", frames=1)
    with pytest.raises(InputError, match="not a composited run"):
        open_composite(tmp_path)
    assert not (tmp_path / "x").exists()


def test_cli_writes_the_run_and_adds_it_with_masks(fr1_rpy, tmp_path, capsys):
    from app.cli import main

    with Project.create(tmp_path / "project"):
        pass
    out = tmp_path / "fr1_cows"
    assert main(["composite-objects", str(fr1_rpy), str(out), "--frames", "1", "--objects", "1",
                 "--project", str(tmp_path / "project")]) == 0
    assert "added run 'fr1_cows'" in capsys.readouterr().out
    with Project.open(tmp_path / "project") as project:
        (annotation,) = project.annotations("fr1_cows")
        assert annotation.class_name == "cow" and annotation.area == np.count_nonzero(
            read_mask(out, open_composite(out).frames[0]))
    assert main(["composite-objects", str(tmp_path), str(tmp_path / "x")]) == 1
    assert "is not a TUM folder" in capsys.readouterr().err


@pytest.mark.slow
def test_masking_the_composited_cow_keeps_tracking_accurate(source_run, tmp_path):
    from reconstruction.evaluation import evaluate
    from reconstruction.tracker import Tracker, TrackerConfig

    # One near, fast calf crossing the view: half the image in every frame.
    config = CompositeConfig(objects=1, seed=0, scale=0.45, distance=(0.6, 0.7), speed=(1.0, 1.01))
    run = composite_run(source_run, tmp_path / "cow", config, frames=8)
    assert min(run.meta["composited_objects"]["coverage"]) > 0.3
    groundtruth = read_tum(run.groundtruth)
    tracker = Tracker(TrackerConfig(device="cpu"))
    masked = evaluate(groundtruth, tracker.run(run, [CompositedMasks(run)]).trajectory).ate.rmse
    unmasked = evaluate(groundtruth, tracker.run(run, ()).trajectory).ate.rmse
    assert masked < 0.02 and unmasked > 2 * masked


def test_frames_outside_the_groundtruth_are_refused(source_run, tmp_path):
    groundtruth = read_tum(source_run.groundtruth)
    late = groundtruth.timestamps > source_run.frames[1].timestamp
    write_tum(tmp_path / "late.txt", groundtruth.subset(np.flatnonzero(late)))
    with pytest.raises(InputError, match="late.txt: covers"):
        composite_run(dataclasses.replace(source_run, groundtruth=tmp_path / "late.txt"), tmp_path / "x", frames=3)
