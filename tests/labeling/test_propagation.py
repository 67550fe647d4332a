"""Mask propagation between labeled frames on rendered demo frames (exact masks and poses known)."""

from __future__ import annotations

import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from tests.support.demo_subset import demo_subset_project, relative
from labeling.demo.demo_run import exact_masks
from labeling.demo.scene import LABEL_STRIDE
from labeling.errors import BarnlabError
from labeling.propagation import (WarpConfig, prompts_from_mask, propagate, unseen_in_source,
                                  warp_static_mask)
from labeling.run import Intrinsics
from reconstruction.odometry import relative_pose


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max(1, (a | b).sum()))


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """Demo frames 24, 32, 40 (three consecutive labeled frames) as frames 0-2; frame 0 labeled exactly."""
    project, poses = demo_subset_project(tmp_path_factory.mktemp("demo"), [3 * LABEL_STRIDE + i * LABEL_STRIDE
                                                                          for i in range(3)])
    yield SimpleNamespace(project=project, poses=poses, run=project.run("demo"))
    project.close()


def test_static_warp_with_known_pose_matches_exact_mask(demo):
    source, target = demo.run.load(0), demo.run.load(1)
    silage = exact_masks(demo.run, 0)["silage"][0]
    expected = exact_masks(demo.run, 1)["silage"][0]
    pose = relative(demo.poses, 0, 1)
    warped = warp_static_mask(silage, source.depth, target.depth, demo.run.intrinsics, demo.run.depth_scale, pose)
    assert iou(warped, expected) > 0.85
    # what it misses came into view: the unseen region holds most of the missed silage
    unseen = unseen_in_source(target.depth, source.depth, demo.run.intrinsics, demo.run.depth_scale, pose)
    missed = expected & ~warped
    assert (missed & unseen).sum() > 0.6 * missed.sum()
    assert (warped & expected).sum() > 0.97 * warped.sum()
    # a pose 3 degrees off in pitch is clearly worse
    c, s = np.cos(np.radians(3)), np.sin(np.radians(3))
    tilted = np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]]) @ pose
    off = warp_static_mask(silage, source.depth, target.depth, demo.run.intrinsics, demo.run.depth_scale, tilted)
    assert iou(off, expected) < iou(warped, expected) - 0.1


def test_propagate_static_with_known_pose_reaches_high_iou(demo):
    made = propagate(demo.project, "demo", 0, 1, classes=["silage"],
                     target_from_source=relative(demo.poses, 0, 1)).created
    assert [a.class_name for a in made] == ["silage"]
    assert made[0].source == "propagated"
    assert made[0].prompts["from"]["frame"] == 0
    assert made[0].prompts["method"] == "depth_warp"
    source_id = demo.project.annotations("demo", 0, "silage")[0].id
    assert made[0].prompts["from"]["annotation"] == source_id
    assert iou(made[0].mask(), exact_masks(demo.run, 1)["silage"][0]) > 0.95
    for annotation in made:
        demo.project.delete_annotation(annotation.id)


@pytest.mark.parametrize("target", [1, 2])
def test_propagate_static_with_odometry_pose(demo, target):
    """One labeled step, and two (38 cm: odometry chains through the frame between, else it fails to converge)."""
    made = propagate(demo.project, "demo", 0, target, classes=["silage"], estimate_pose=relative_pose).created
    pose = np.array(made[0].prompts["target_from_source"])
    truth = relative(demo.poses, 0, target)
    assert np.linalg.norm(pose[:3, 3] - truth[:3, 3]) < 0.02
    assert iou(made[0].mask(), exact_masks(demo.run, target)["silage"][0]) > 0.93
    for annotation in made:
        demo.project.delete_annotation(annotation.id)


def test_propagate_cows_with_builtin_segmenter(demo):
    made = propagate(demo.project, "demo", 0, 1, classes=["cow"]).created
    cows_before = exact_masks(demo.run, 0)["cow"]
    truth = exact_masks(demo.run, 1)["cow"]
    assert len(made) == len(cows_before) >= 2
    assert all(a.prompts["method"] == "segmenter" and a.prompts["prompts"]["box"] for a in made)
    scores = [max(iou(a.mask(), t) for t in truth) for a in made]
    copied = [max(iou(m, t) for t in truth) for m in cows_before]  # the source masks left where they were
    assert np.mean(scores) > 0.7 and np.mean(scores) > np.mean(copied) + 0.2
    for annotation in made:
        demo.project.delete_annotation(annotation.id)


def test_propagate_twice_replaces_its_masks_and_keeps_a_persons(demo):
    pose = relative(demo.poses, 0, 1)
    first = propagate(demo.project, "demo", 0, 1, target_from_source=pose)
    again = propagate(demo.project, "demo", 0, 1, target_from_source=pose)
    assert sorted(a.id for a in again.replaced) == sorted(a.id for a in first.created)
    assert demo.project.annotations("demo", 1) == again.created and again.skipped == []
    person = exact_masks(demo.run, 1)["cow"][0]
    manual = demo.project.add_annotation("demo", 1, "cow", person, "manual")
    model = demo.project.add_annotation("demo", 1, "silage", exact_masks(demo.run, 1)["silage"][0], "model")
    kept = propagate(demo.project, "demo", 0, 1, target_from_source=pose)
    assert kept.skipped == ["cow"] and [a.class_name for a in kept.created] == ["silage"]
    on_target = demo.project.annotations("demo", 1)
    assert manual in on_target and model in on_target  # a person's and the model's masks stay
    earlier_cows = {a.id for a in again.created if a.class_name == "cow"}
    assert earlier_cows and earlier_cows <= {a.id for a in on_target}  # a skipped class is left as it was
    forced = propagate(demo.project, "demo", 0, 1, target_from_source=pose, overwrite=True)
    assert forced.skipped == [] and model in forced.replaced and manual not in forced.replaced
    on_target = demo.project.annotations("demo", 1)
    assert manual in on_target and {a.source for a in on_target} == {"manual", "propagated"}
    assert len(on_target) == 1 + len(forced.created)
    for annotation in on_target:
        demo.project.delete_annotation(annotation.id)


def test_z_test_drops_occluders_and_keeps_pixels_without_depth():
    k = Intrinsics(80, 60, 60.0, 60.0, 39.5, 29.5)
    wall = np.full((60, 80), 2000, np.uint16)
    mask = np.zeros((60, 80), bool)
    mask[20:50, 10:70] = True
    target = wall.copy()
    target[25:40, 20:35] = 1000  # something 1 m nearer stands in front
    target[42:48, 50:60] = 0  # no measurement
    warped = warp_static_mask(mask, wall, target, k, 1000.0, np.eye(4))
    assert not warped[25:40, 20:35].any()
    assert warped[42:48, 50:60].all()
    assert iou(warped, mask & (target != 1000)) > 0.97


def test_warp_fills_source_pixels_without_depth_and_shifts_with_the_pose():
    k = Intrinsics(80, 60, 60.0, 60.0, 39.5, 29.5)
    wall = np.full((60, 80), 2000, np.uint16)
    source = wall.copy()
    source[30:34, 30:34] = 0
    mask = np.zeros((60, 80), bool)
    mask[20:40, 20:40] = True
    pose = np.eye(4)
    pose[0, 3] = 2.0 * 10 / 60.0  # the scene moves 10 px to the right at 2 m
    warped = warp_static_mask(mask, source, wall, k, 1000.0, pose, WarpConfig(closing=3))
    assert iou(warped, np.roll(mask, 10, axis=1)) > 0.95


def test_prompts_from_mask_box_and_interior_points():
    mask = np.zeros((100, 120), bool)
    mask[20:60, 10:40] = True
    mask[40:60, 40:100] = True  # an L shape
    prompts = prompts_from_mask(mask)
    x0, y0, x1, y1 = prompts.box
    assert x0 < 10 and y0 < 20 and x1 > 100 and y1 > 60
    assert x1 - x0 < 1.3 * 90
    assert 2 <= len(prompts.positive) <= 3
    assert all(mask[int(y), int(x)] for x, y in prompts.positive)
    assert len({(round(x), round(y)) for x, y in prompts.positive}) == len(prompts.positive)


def test_propagate_rejects_same_frame_and_empty_source(demo):
    with pytest.raises(BarnlabError, match="both frame"):
        propagate(demo.project, "demo", 1, 1)
    with pytest.raises(BarnlabError, match="no annotations"):
        propagate(demo.project, "demo", 2, 1)
    with pytest.raises(BarnlabError, match="no class named"):
        propagate(demo.project, "demo", 0, 1, classes=["hay"])
    with pytest.raises(BarnlabError, match="no pose"):  # static classes need a pose or an estimator for one
        propagate(demo.project, "demo", 0, 1, classes=["silage"])


def test_cli_propagate(demo):
    before = len(demo.project.annotations("demo", 2))
    result = subprocess.run([sys.executable, "-m", "app.cli", "propagate", str(demo.project.folder), "--run", "demo",
                             "--from", "0", "--to", "2", "--class", "silage"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "1 silage" in result.stdout
    after = demo.project.annotations("demo", 2)
    assert len(after) == before + 1 and after[-1].source == "propagated"
    result = subprocess.run([sys.executable, "-m", "app.cli", "propagate", str(demo.project.folder), "--run", "demo",
                             "--from", "0", "--to", "2", "--class", "silage"], capture_output=True, text=True)
    assert result.returncode == 0 and "replacing 1 earlier" in result.stdout, result.stderr
    again = demo.project.annotations("demo", 2)
    assert len(again) == len(after) and again[-1].created > after[-1].created
    result = subprocess.run([sys.executable, "-m", "app.cli", "propagate", str(demo.project.folder), "--run", "demo",
                             "--from", "1", "--to", "1"], capture_output=True, text=True)
    assert result.returncode == 1 and "both frame 1; propagation needs two frames (--from/--to)" in result.stderr


@pytest.mark.parametrize("contract", ["sam1", "sam2"])
def test_propagate_cows_with_sam_test_double(demo, tmp_path, contract):
    """The SAM path end to end (mask_input in the decoder's 256×256 frame) with the SAM ONNX test doubles."""
    import tests.support.doubles.sam_onnx as sam_onnx_doubles

    name = f"double-{contract}"  # the embedding cache is keyed by model name
    sam_onnx_doubles.write_pair(tmp_path, name, contract)
    made = propagate(demo.project, "demo", 0, 1, classes=["cow"], segmenter_name=name, models_dir=tmp_path).created
    try:
        assert len(made) == len(exact_masks(demo.run, 0)["cow"])
        assert {a.prompts["segmenter"] for a in made} == {name}
        truth = exact_masks(demo.run, 1)["cow"]
        assert np.mean([max(iou(a.mask(), t) for t in truth) for a in made]) > 0.5
    finally:
        for annotation in made:
            demo.project.delete_annotation(annotation.id)


def test_class_motion_defaults_and_migration_of_older_projects(tmp_path):
    import sqlite3

    from labeling.project import DB_NAME, Project
    from labeling.project_schema import MIGRATIONS

    with Project.create(tmp_path / "new") as project:
        assert {c.name: c.motion for c in project.classes()} == {"cow": "moving", "silage": "static"}
        assert project.add_class("person", "#ffffff", 3).motion == "moving"
        assert project.update_class("person", motion="static").motion == "static"
        with pytest.raises(BarnlabError, match="unknown class motion"):
            project.update_class("person", motion="flying")
    old = tmp_path / "old"
    old.mkdir()
    db = sqlite3.connect(old / DB_NAME)
    db.executescript(MIGRATIONS[0])
    db.executemany("INSERT INTO classes (name, color, priority) VALUES (?, ?, ?)",
                   [("cow", "#e6194b", 2), ("silage", "#3cb44b", 1), ("hay", "#aaaa00", 0)])
    db.execute("PRAGMA user_version = 1")
    db.commit()
    db.close()
    with Project.open(old) as project:
        assert {c.name: c.motion for c in project.classes()} == {"cow": "moving", "silage": "static", "hay": "moving"}
