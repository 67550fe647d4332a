"""`barnlab reconstruct` on the demo scene and on imported TUM frames; result folders and the cache."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from app.cli import main
from tests.support.demo_subset import demo_subset_project
from labeling.project import Project
from labeling.run import FrameRef, Intrinsics, Run
from reconstruction.evaluation import evaluate
from reconstruction.results import FILES, load_result
from labeling.trajectory import Trajectory, read_tum


def test_reconstruct_demo_with_annotation_masks(tmp_path):
    project, poses = demo_subset_project(tmp_path / "project", [0, 2, 4, 6, 8, 10], labeled=(0, 3))
    project.close()
    out = tmp_path / "out"
    code = main(["reconstruct", str(tmp_path / "project"), "--run", "demo", "--mask-source", "annotations",
                 "--missing-masks", "nearest", "--out", str(out)])
    assert code == 0
    assert all((out / name).stat().st_size > 0 for name in FILES)
    stored = load_result(out)
    assert stored.status == ["tracked"] * 6
    # Labeled frames use their own masks, the others the nearest labeled frame's mask.
    assert all(f.masked_pixels > 0 for f in stored.frames)
    assert stored.mask_sources == ["annotations(cow,nearest)"]
    truth = Trajectory(np.arange(6.0), np.linalg.inv(poses[0]) @ np.array(poses))
    estimate = Trajectory(np.arange(6.0), stored.trajectory.poses)
    assert evaluate(truth, estimate).ate.rmse < 0.02
    assert len(stored.mesh().triangles) > 1000


def test_reconstruct_without_out_goes_to_the_project_cache(tmp_path, capsys):
    project, _ = demo_subset_project(tmp_path / "project", [0, 2, 4], labeled=(0,))
    project.close()
    assert main(["reconstruct", str(tmp_path / "project"), "--run", "demo", "--mask-source", "none",
                 "--frames", "all", "--voxel", "0.02", "--carve-every", "2"]) == 0
    folders = list((tmp_path / "project" / "cache" / "reconstructions" / "demo").iterdir())
    assert len(folders) == 1
    assert str(folders[0]) in capsys.readouterr().out
    config = load_result(folders[0]).config
    assert config.voxel_size == 0.02 and config.carve_every == 2
    assert (config.raycast, config.bend_angle, config.track_min_weight) == ("refined", 30.0, 30.0)
    assert main(["reconstruct", str(tmp_path / "project"), "--run", "demo", "--mask-source", "none", "--voxel", "0.02",
                 "--raycast", "shifted", "--bend-angle", "0", "--track-weight", "5",
                 "--out", str(tmp_path / "shifted")]) == 0
    config = load_result(tmp_path / "shifted").config
    assert (config.raycast, config.bend_angle, config.track_min_weight) == ("shifted", 0.0, 5.0)
    assert main(["reconstruct", str(tmp_path / "project"), "--run", "demo", "--track-weight", "-1"]) == 1
    assert "the tracking weight must be >= 0 frames (got -1.0)" in capsys.readouterr().err
    assert main(["reconstruct", str(tmp_path / "project"), "--run", "demo", "--bend-angle", "90"]) == 1
    assert "the bend angle must be in [0, 90) degrees (got 90.0)" in capsys.readouterr().err
    assert main(["reconstruct", str(tmp_path / "project"), "--run", "demo", "--carve-every", "-1"]) == 1
    assert "the free-space carving interval must be a whole number >= 0 frames (got -1)" in capsys.readouterr().err
    assert main(["reconstruct", str(tmp_path / "project"), "--run", "demo", "--mask-source", "model"]) == 1
    assert capsys.readouterr().err.endswith(
        "barnlab: error: the model mask source needs a model file (a semantic ONNX model) (--model-file)\n")


def test_reconstruct_only_the_annotated_frames(tmp_path, capsys):
    """``--frames annotated`` tracks the frames with annotations; ``labeled``, its old name, warns and does the same."""
    project, _ = demo_subset_project(tmp_path / "project", [0, 2, 4], labeled=(1,))
    project.close()
    for selection in ("annotated", "labeled"):
        out = tmp_path / selection
        assert main(["reconstruct", str(tmp_path / "project"), "--run", "demo", "--mask-source", "none",
                     "--frames", selection, "--voxel", "0.04", "--out", str(out)]) == 0
        assert [f.index for f in load_result(out).frames] == [1]
        warned = capsys.readouterr().err
        assert ("--frames labeled is deprecated" in warned) == (selection == "labeled")


def _tum_window(source: Path, folder: Path, count: int) -> Path:
    """A TUM folder holding the first ``count`` associated frames of ``source``."""
    folder.mkdir()
    for name in ("rgb", "depth"):
        os.symlink(source / name, folder / name)
    lines = (source / "associations.txt").read_text().splitlines()[:count]
    (folder / "associations.txt").write_text("\n".join(lines) + "\n")
    (folder / "groundtruth.txt").write_text((source / "groundtruth.txt").read_text())
    return folder


def test_reconstruct_imported_tum_frames(tmp_path, fr1_rpy):
    window = _tum_window(fr1_rpy, tmp_path / "fr1_rpy_15", 15)
    project_dir = tmp_path / "project"
    assert main(["new", str(project_dir)]) == 0
    assert main(["import", str(project_dir), str(window), "--name", "rpy", "--camera", "tum-fr1"]) == 0
    out = tmp_path / "out"
    assert main(["reconstruct", str(project_dir), "--run", "rpy", "--mask-source", "none", "--out", str(out)]) == 0
    stored = load_result(out)
    assert stored.status_counts()["tracked"] == 15
    # Poses are stamped with the depth images' timestamps.
    depth_stamps = [float(line.split()[2]) for line in (window / "associations.txt").read_text().splitlines()]
    assert np.allclose(stored.trajectory.timestamps, depth_stamps)
    assert evaluate(read_tum(fr1_rpy / "groundtruth.txt"), stored.trajectory).ate.rmse < 0.02
    assert json.loads((out / "status.json").read_text())["device"] == "CPU:0"


def test_reconstruct_a_run_without_depth_names_the_run(tmp_path, capsys):
    image = tmp_path / "colour.png"
    import cv2

    cv2.imwrite(str(image), np.zeros((24, 32, 3), np.uint8))
    with Project.create(tmp_path / "project") as project:
        project.add_run(Run("flat", Intrinsics(32, 24, 30.0, 30.0, 16.0, 12.0), 1000.0,
                            [FrameRef(0, 0.0, image), FrameRef(1, 0.1, image)], source_format="folders"))
    assert main(["reconstruct", str(tmp_path / "project"), "--run", "flat", "--mask-source", "none"]) == 1
    assert "'flat' has no depth" in capsys.readouterr().err
