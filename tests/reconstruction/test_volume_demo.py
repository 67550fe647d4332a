"""Silage volume on the demo run, whose windrow volume is known exactly (small size, every third frame, CPU)."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass

import cv2
import numpy as np
import pytest

from app.cli import main
from tests.support.demo_subset import demo_subset_project
from labeling.demo.scene import FRAME_COUNT, LABEL_STRIDE, DemoScene
from labeling.errors import BarnlabError
from reconstruction.cache import cached_result, latest_result
from reconstruction.pipeline import reconstruct
from reconstruction.silage import camera_positions, measure_silage, model_classes
from reconstruction.tracker import TrackerConfig
from reconstruction.volume_profile import volume_profile
from tests.support.profile_truth import exact_per_metre

STRIDE = 3  # 0.09 m between frames; the tracker loses frames at stride 4
CONFIG = TrackerConfig(device="cpu")


@dataclass
class Demo:
    project: object
    result: object
    true_volume: float
    first_pose: np.ndarray  # demo world from model frame


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """Every third demo frame, exact masks on every other one of them (about the demo's label stride)."""
    indices = list(range(0, FRAME_COUNT, STRIDE))
    labeled = tuple(range(0, len(indices), max(1, LABEL_STRIDE // STRIDE)))
    project, poses = demo_subset_project(tmp_path_factory.mktemp("volume") / "demo", indices, labeled=labeled)
    reconstruct(project, "demo", CONFIG, missing="nearest")
    result = cached_result(project, "demo", CONFIG, missing="nearest")
    yield Demo(project, result, DemoScene.build(0).windrow.volume(),
               poses[0] @ np.linalg.inv(result.trajectory.poses[0]))
    project.close()


def test_volume_with_exact_masks_is_within_six_percent_on_a_third_of_the_frames(demo):
    project, result, true_volume = demo.project, demo.result, demo.true_volume
    volume = measure_silage(project, "demo", result)
    assert result.status_counts()["lost"] == 0
    # Every third frame only: -3.1 % to -4.6 % over repeated runs (Open3D's CPU tracking is not deterministic),
    # so 6 % here; the 5 % target is checked on the full run by tests/benchmarks/volume.py.
    assert volume.volume_m3 == pytest.approx(true_volume, rel=0.06)
    assert 0.1 < volume.height_map.max() < 0.4  # the windrow is about 0.3 m high


def test_model_points_take_the_classes_of_the_annotations(demo):
    project, result = demo.project, demo.result
    points = result.surface_points()
    classes = model_classes(project, "demo", result, points)
    # into the demo's world frame (x along the alley, z up) through the first camera's true pose
    world = points @ demo.first_pose[:3, :3].T + demo.first_pose[:3, 3]
    windrow = DemoScene.build(0).windrow
    height = windrow.height(world[:, 0], world[:, 1])
    on_surface = (height > 0.05) & (np.abs(world[:, 2] - height) < 0.04)  # 4 cm: the model drifts a little
    silage = classes == [c.name for c in project.classes()].index("silage") + 1
    assert on_surface.sum() > 0.1 * len(points)
    assert silage[on_surface].mean() > 0.8
    assert (height[silage] > 0).mean() > 0.9


def test_volume_cli_prints_json_and_writes_the_height_map(demo, tmp_path, capsys):
    project, result, true_volume = demo.project, demo.result, demo.true_volume
    assert latest_result(project, "demo").folder == result.folder
    image = tmp_path / "height.png"
    assert main(["volume", str(project.folder), "--run", "demo", "--json", "--height-map", str(image)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["reconstruction"] == str(result.folder)
    assert report["volume_m3"] == pytest.approx(true_volume, rel=0.05)
    assert report["volume_per_m"] == pytest.approx(report["volume_m3"] / report["length_m"])
    assert report["tracking"]["share"] == 1.0 and report["tracking"]["lost"] == 0
    assert image.stat().st_size > 1000
    assert main(["volume", str(project.folder), "--run", "demo"]) == 0
    frames = len(result.frames)
    assert f"(tracked {frames} of {frames} frames (100 %))" in capsys.readouterr().out


def test_volume_of_an_unknown_class_names_the_classes(demo):
    project, result = demo.project, demo.result
    with pytest.raises(BarnlabError, match="no class named hay"):
        measure_silage(project, "demo", result, classes=("hay",))


def test_profile_along_the_alley_integrates_to_the_volume_and_follows_the_windrow(demo):
    volume = measure_silage(demo.project, "demo", demo.result)
    profile = volume_profile(volume, camera_positions(demo.result), "demo", bin_width=0.25)
    assert profile.total_m3 == pytest.approx(volume.volume_m3, rel=1e-6)  # the height map is float32
    assert float((demo.first_pose[:3, :3] @ profile.direction)[0]) > 0.999  # the robot drives towards +x
    exact, interior = exact_per_metre(profile, demo.first_pose, DemoScene.build(0).windrow)
    error = np.abs(profile.per_metre - exact)
    # Measured 0.0046 m³/m largest and 0.0028 RMS in the interior bins (4 % and 2.4 % of their mean 0.116),
    # 0.021 at the windrow's ends, where the model ends; Open3D's CPU tracking varies, so twice that and more.
    assert interior.sum() >= 16
    assert error[interior].max() < 0.012 and np.sqrt(np.mean(error[interior] ** 2)) < 0.006
    assert np.nanmax(error) < 0.04
    assert profile.statuses().count("unobserved") == 0


def test_volume_cli_writes_the_profile_as_csv_and_png(demo, tmp_path, capsys):
    out = tmp_path / "profile"
    assert main(["volume", str(demo.project.folder), "--run", "demo", "--profile", str(out), "--bin", "0.5"]) == 0
    printed = capsys.readouterr().out
    assert f"{out}.csv and {out}.png" in printed and "bins of 0.5 m" in printed
    with open(f"{out}.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    volume = measure_silage(demo.project, "demo", demo.result)
    assert sum(float(r["volume_m3"]) for r in rows) == pytest.approx(volume.volume_m3, abs=1e-4)
    assert all(float(r["end_m"]) - float(r["start_m"]) == pytest.approx(0.5) for r in rows)
    assert {r["status"] for r in rows} <= {"observed", "partly observed"}
    image = cv2.imread(f"{out}.png")
    assert image is not None and image.shape[1] > 800
    assert sorted(p.name for p in tmp_path.iterdir()) == ["profile.csv", "profile.png"]  # no staging left
    assert main(["volume", str(demo.project.folder), "--run", "demo", "--profile", str(tmp_path / "p"),
                 "--bin", "0"]) != 0
    assert "the profile's bin width must be positive, not 0 m (--bin)" in capsys.readouterr().err
    assert not (tmp_path / "p.csv").exists()
