"""The synthetic barn demo run: determinism, exact masks, poses, windrow volume and `barnlab demo`."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from app.display import NO_DISPLAY, check_display
from labeling import masks
from labeling.demo import (FPS, FRAME_COUNT, LABEL_STRIDE, RUN_NAME, DemoScene, create_demo_project, exact_masks,
                           read_labels, render_frame)
from labeling.demo.raycast import cast
from labeling.demo.render import camera_rays, intrinsics
from labeling.demo.sensor import axial_sigma, projector_shadow
from labeling.errors import BarnlabError, Cancelled
from labeling.project import Project


def barnlab(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "app.cli", *args], capture_output=True, text=True, check=False)


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory) -> Path:
    """The small demo project made once by `barnlab demo DIR --no-open --with-labels` (timed)."""
    folder = tmp_path_factory.mktemp("demo") / "project"
    start = time.perf_counter()
    result = barnlab("demo", str(folder), "--no-open", "--with-labels")
    elapsed = time.perf_counter() - start
    print(f"\nbarnlab demo (small, with labels): {elapsed:.1f} s")
    assert result.returncode == 0, result.stderr
    return folder


@pytest.fixture(scope="module")
def demo_run(demo_dir):
    with Project.open(demo_dir) as project:
        return project.run(RUN_NAME)


def test_cli_creates_labeled_project_and_info_shows_it(demo_dir):
    result = barnlab("info", str(demo_dir), "--json")
    assert result.returncode == 0, result.stderr
    (run,) = json.loads(result.stdout)["runs"]
    labeling = len(range(0, FRAME_COUNT, LABEL_STRIDE))
    assert (run["name"], run["format"], run["frames"], run["labeling_frames"]) == ("demo", "demo", FRAME_COUNT,
                                                                                  labeling)
    assert 15 <= labeling <= 25
    assert run["depth_scale"] == 1000 and run["intrinsics"]["width"] == 320 and run["has_depth"]
    assert run["labeled"]["silage"] == labeling
    assert 0 < run["labeled"]["cow"] < labeling  # some labeling frames show no cow


def test_cli_reuses_an_existing_project(demo_dir):
    first_frame = demo_dir / "runs" / RUN_NAME / "color" / "000000.png"
    written = first_frame.stat().st_mtime_ns
    result = barnlab("demo", str(demo_dir), "--no-open")
    assert result.returncode == 0, result.stderr
    assert "reusing" in result.stdout
    with Project.open(demo_dir) as project:
        assert [r.name for r in project.runs()] == [RUN_NAME]
    assert first_frame.stat().st_mtime_ns == written, "the run was not rendered again"


def test_without_a_display_the_app_says_so_instead_of_aborting(demo_dir):
    import os

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")}
    for args in (["demo", str(demo_dir)], [str(demo_dir)]):  # reusing the demo and opening it; plain `barnlab DIR`
        result = subprocess.run([sys.executable, "-m", "app.cli", *args], capture_output=True, text=True,
                                check=False, env=env)
        assert result.returncode == 1, result.stderr  # Qt would abort with 134
        assert result.stderr.strip().splitlines() == [f"barnlab: error: {NO_DISPLAY}"]
    # a Qt platform chosen (offscreen, vnc) or another system: no check
    check_display({"QT_QPA_PLATFORM": "offscreen"}, "linux")
    check_display({}, "win32")
    with pytest.raises(BarnlabError, match="no display"):
        check_display({"DISPLAY": ""}, "linux")
    check_display({"WAYLAND_DISPLAY": "wayland-0"}, "linux")


def test_exact_masks_only_for_demo_runs(demo_run):
    other = replace(demo_run, source_format="tum")
    with pytest.raises(BarnlabError, match="not a demo run"):
        exact_masks(other, 0)


def test_groundtruth_annotations_are_the_exact_masks(demo_dir, demo_run):
    with Project.open(demo_dir) as project:
        for ref in demo_run.labeling_frames()[::4]:
            stored = project.annotations(RUN_NAME, ref.index)
            truth = exact_masks(demo_run, ref.index)
            assert all(a.source == "groundtruth" for a in stored)
            for name in ("cow", "silage"):
                got = sorted((a.mask() for a in stored if a.class_name == name), key=np.sum)
                want = sorted(truth[name], key=np.sum)
                assert len(got) == len(want)
                assert all(np.array_equal(g, w) for g, w in zip(got, want))


def test_cows_enter_and_leave_the_view(demo_run):
    labels = [read_labels(demo_run, i) for i in range(0, FRAME_COUNT, 3)]
    cow_pixels = np.array([(lab >= 2).sum() for lab in labels])
    assert (cow_pixels == 0).any(), "some frames show no cow"
    assert cow_pixels.max() > 0.1 * labels[0].size
    visible = [set(np.unique(lab[lab >= 2]).tolist()) for lab in labels]
    every_cow = set().union(*visible)
    assert len(every_cow) >= 3
    for cow in every_cow:  # each cow is out of view in some frame: it entered or left
        assert any(cow not in seen for seen in visible)
    silage_pixels = np.array([(lab == 1).sum() for lab in labels])
    assert (silage_pixels > 0.05 * labels[0].size).all(), "the feed is visible in every frame"


def test_cows_are_nearer_than_the_feed_they_hide():
    scene = DemoScene.build(3)
    empty = replace(scene, cows=())
    rays = camera_rays(intrinsics("small"))
    hidden_feed = []
    for index in range(0, 50, 10):
        t = scene.times()[index]
        pose = scene.world_from_camera(t)
        with_cows, without = cast(scene.primitives(t), pose, rays), cast(empty.primitives(t), pose, rays)
        # without the cows nothing else changes, and the pixels they covered show what is behind them
        assert np.array_equal(with_cows.labels < 2, without.labels == with_cows.labels)
        cow = with_cows.labels >= 2
        assert (with_cows.depth[cow] < without.depth[cow]).all()
        hidden_feed.append(int((cow & (without.labels == 1)).sum()))
    assert max(hidden_feed) > 100, "eating cows put their heads over the feed"


def test_depth_follows_the_kinect_noise_model():
    frame = render_frame(DemoScene.build(3), 30)
    # measured depth follows the exact depth within the Kinect noise model; holes exist but are few
    measured = frame.depth.astype(float) / 1000
    valid = frame.depth > 0
    z = frame.true_depth[valid]
    assert (np.abs(measured[valid] - z) < 5 * axial_sigma(z) + 0.004 * z ** 2 + 0.001).all()
    assert 0.05 < 1 - valid[np.isfinite(frame.true_depth) & (frame.true_depth < 4.5)].mean() < 0.25
    assert not valid[frame.true_depth > 5.0].any()


def test_projector_shadow_lies_left_of_nearer_objects():
    depth = np.full((4, 100), 3.0)
    depth[:, 50:60] = 2.0  # a post 1 m in front of a wall
    shadow = projector_shadow(depth, focal_px=525.0)
    width = 525.0 * 0.075 * (1 / 2.0 - 1 / 3.0)  # 6.6 px of wall the projector cannot reach
    assert np.flatnonzero(shadow[0]).tolist() == list(range(50 - int(width), 50))


def test_rendering_is_deterministic():
    a, b = render_frame(DemoScene.build(7), 12), render_frame(DemoScene.build(7), 12)
    for field in ("color", "depth", "labels"):
        assert np.array_equal(getattr(a, field), getattr(b, field))
    other = render_frame(DemoScene.build(8), 12)
    assert not np.array_equal(a.color, other.color)


def test_written_frames_match_a_fresh_render(demo_run):
    index = 57
    frame = render_frame(DemoScene.build(demo_run.meta["seed"]), index, demo_run.meta["size"])
    loaded = demo_run.load(index)
    assert np.array_equal(loaded.color, frame.color) and np.array_equal(loaded.depth, frame.depth)
    assert np.array_equal(read_labels(demo_run, index), frame.labels)


def test_groundtruth_poses_move_at_robot_speed(demo_run):
    from evo.tools import file_interface

    trajectory = file_interface.read_tum_trajectory_file(str(demo_run.groundtruth))
    assert np.allclose(trajectory.timestamps, [f.depth_timestamp for f in demo_run.frames])
    positions = trajectory.positions_xyz
    duration = trajectory.timestamps[-1] - trajectory.timestamps[0]
    assert duration == pytest.approx((FRAME_COUNT - 1) / FPS)
    speed = np.linalg.norm(positions[-1] - positions[0]) / duration
    assert speed == pytest.approx(demo_run.meta["speed_mps"], rel=0.03)
    assert 0.2 <= speed <= 0.5
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1) * FPS
    assert steps.min() > 0.1 and steps.max() < 0.7
    scene = DemoScene.build(demo_run.meta["seed"])
    for i in (0, 77):  # the file's poses are the rendering poses
        assert np.allclose(trajectory.poses_se3[i], scene.world_from_camera(scene.times()[i]), atol=1e-6)
    # the camera looks across the alley at the windrow, slightly downwards
    forward = trajectory.poses_se3[0][:3, 2]
    assert forward[1] > 0.9 and -0.4 < forward[2] < -0.1


def test_windrow_volume_matches_numeric_integration(demo_run):
    windrow = DemoScene.build(demo_run.meta["seed"]).windrow
    cell = 0.002
    x = np.arange(windrow.x0 - 0.1, windrow.x1 + 0.1, cell) + cell / 2
    y = np.arange(-1.5, 0.5, cell) + cell / 2
    heights = np.stack([windrow.height(np.full_like(y, xi), y) for xi in x])
    numeric = heights.sum() * cell * cell
    assert demo_run.meta["windrow_volume_m3"] == pytest.approx(numeric, rel=2e-3)
    assert 0.3 < numeric < 1.5
    middle = (x > 0.5) & (x < 2.0)  # a stretch of the alley
    assert windrow.volume(0.5, 2.0) == pytest.approx(heights[middle].sum() * cell * cell, rel=2e-3)
    assert demo_run.meta["alley_length_m"] == pytest.approx(windrow.length)


def test_rendered_feed_surface_is_the_windrow():
    scene = DemoScene.build(0)
    t = scene.times()[90]
    hits = cast(scene.primitives(t), scene.world_from_camera(t), camera_rays(intrinsics("small")))
    points = hits.points[hits.labels == 1]
    assert len(points) > 1000
    assert np.abs(points[:, 2] - scene.windrow.height(points[:, 0], points[:, 1])).max() < 2e-3


def test_cancelled_demo_leaves_nothing(tmp_path):
    def cancel_at_third_frame(done, total, text=""):
        if done == 2:
            raise Cancelled("demo")

    folder = tmp_path / "cancelled"
    with pytest.raises(Cancelled):
        create_demo_project(folder, progress=cancel_at_third_frame)
    assert list(tmp_path.iterdir()) == []
    folder.mkdir()  # a folder the user picked stays, empty
    with pytest.raises(Cancelled):
        create_demo_project(folder, progress=cancel_at_third_frame)
    assert list(tmp_path.iterdir()) == [folder] and list(folder.iterdir()) == []
