"""Silage volume on the demo run, whose windrow volume is known exactly (small size, every third frame, CPU)."""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pytest

from app.cli import main
from tests.support.demo_subset import demo_subset_project
from labeling.demo.scene import FRAME_COUNT, LABEL_STRIDE, DemoScene
from labeling.errors import BarnlabError
from reconstruction.cache import cached_result, latest_result
from reconstruction.pipeline import reconstruct
from reconstruction.silage import measure_silage, model_classes
from reconstruction.tracker import TrackerConfig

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
