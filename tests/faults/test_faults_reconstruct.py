"""Reconstruction faults: bad settings, bad runs already in a project, no CUDA device, empty models.

Each must give one clear line and a non-zero exit before any work, and leave
nothing behind (no ``--out`` folder, no cached result).
"""

from __future__ import annotations

import json
import sqlite3
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.cli import main
from fault_mounts import read_only
from labeling.project import Project
from reconstruction.preview import preview_mesh
from reconstruction.pipeline import reconstruct
from reconstruction.tracker_config import SettingError, TrackerConfig, check_device
from reconstruction.tracking_result import EmptyModelError
from tests.support import synthetic_room as room
from tests.support.dense_mesh import alley_mesh, mesh_only_result


def _project(folder: Path, count: int = 6, blank_depth: bool = False) -> Path:
    """A project with the synthetic room as run ``room``; ``blank_depth``: every depth pixel 0 (a dead sensor)."""
    run, _ = room.write_run(folder / "frames", count=count, tilt=20.0)
    if blank_depth:
        for ref in run.frames:
            cv2.imwrite(str(ref.depth_path), np.zeros((run.intrinsics.height, run.intrinsics.width), np.uint16))
    with Project.create(folder / "project") as project:
        project.add_run(run)
    return folder / "project"


def _damage(project: Path, **columns) -> None:
    """Set ``columns`` of run ``room`` in the database, as a project written before import checked them."""
    db = sqlite3.connect(project / "barnlab.sqlite")
    with db:
        for name, value in columns.items():
            db.execute(f"UPDATE runs SET {name} = ? WHERE name = 'room'", (value,))
    db.close()


def _nothing_written(project: Path, out: Path) -> bool:
    cache = project / "cache" / "reconstructions"
    return not out.exists() and not (cache.is_dir() and any(cache.rglob("*.ply")))


@pytest.mark.parametrize("flags, problem", [
    (["--voxel", "0"], "voxel size must be > 0 m (got 0.0)"),
    (["--voxel", "-0.01"], "voxel size must be > 0 m (got -0.01)"),
    (["--voxel", "nan"], "voxel size must be > 0 m (got nan)"),
    (["--depth-max", "-1"], "maximum depth must be > 0 m (got -1.0)"),
    (["--depth-max", "0.05"], "maximum depth (0.05 m) must be beyond the minimum depth (0.1 m)"),
])
def test_bad_settings_are_refused_before_any_work(tmp_path, capsys, flags, problem):
    project = _project(tmp_path, count=2)
    out = tmp_path / "out"
    assert main(["reconstruct", str(project), "--run", "room", "--mask-source", "none", "--out", str(out),
                 *flags]) == 1
    err = capsys.readouterr().err
    assert problem in err and "Traceback" not in err and "RuntimeError" not in err
    assert _nothing_written(project, out)


@pytest.mark.parametrize("field, value, problem", [
    ("voxel_size", 0.0, "voxel size"), ("depth_min", -0.1, "minimum depth"), ("trunc", 0.0, "truncation"),
    ("block_count", 0, "block count"), ("block_resolution", 0, "block resolution"),
    ("depth_diff", -1.0, "correspondence distance"), ("iterations", (), "iterations"),
    ("frame_iterations", (3, 0), "frame-to-frame iterations"), ("mask_dilation", -2, "mask dilation"),
    ("method", "icp", "odometry method"), ("mode", "backwards", "tracking mode"),
    ("min_fitness", 1.5, "minimum fitness"), ("max_rmse", 0.0, "maximum inlier RMSE"),
    ("device", "tpu", "unknown device"),
])
def test_every_setting_has_a_rule_whose_message_names_the_setting_not_a_flag(field, value, problem):
    with pytest.raises(SettingError, match=problem) as caught:
        TrackerConfig(**{field: value})
    assert "--" not in str(caught.value)  # the 3D tab shows the same text


def test_all_broken_rules_are_named_at_once():
    with pytest.raises(SettingError) as caught:
        TrackerConfig(voxel_size=-1.0, trunc=0.0)
    assert "voxel size" in str(caught.value) and "truncation" in str(caught.value)


@pytest.mark.parametrize("columns, problem", [
    ({"fx": 0.0}, "fx is 0"), ({"fy": -517.3}, "fy is -517.3"),
    ({"depth_scale": -5000.0}, "the depth scale is -5000"), ({"depth_scale": 0.0}, "the depth scale is 0"),
])
def test_a_stored_run_with_a_bad_camera_fails_before_the_first_frame(tmp_path, capsys, columns, problem):
    project = _project(tmp_path, count=3)
    _damage(project, **columns)
    calls = []
    with Project.open(project) as opened, pytest.raises(SettingError, match=problem) as caught:
        reconstruct(opened, "room", TrackerConfig(device="cpu"), "none", progress=lambda *a: calls.append(a))
    assert calls == [] and "'room'" in str(caught.value)
    out = tmp_path / "out"
    assert main(["reconstruct", str(project), "--run", "room", "--mask-source", "none", "--out", str(out)]) == 1
    assert problem in capsys.readouterr().err
    assert _nothing_written(project, out)


def test_cuda_without_a_gpu_says_so(tmp_path, capsys):
    import open3d.core as o3c

    project = _project(tmp_path, count=2)
    out = tmp_path / "out"
    if o3c.cuda.is_available():  # on a GPU machine, a device index beyond the GPUs takes the same path
        with pytest.raises(SettingError, match="no CUDA device"):
            check_device(f"cuda:{o3c.cuda.device_count()}")
        return
    assert main(["reconstruct", str(project), "--run", "room", "--device", "cuda", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "no CUDA device (Open3D was built with" in err and "Traceback" not in err
    assert _nothing_written(project, out)


def test_an_empty_model_is_an_error_and_writes_nothing(tmp_path, capsys):
    project = _project(tmp_path, count=4, blank_depth=True)
    out = tmp_path / "out"
    assert main(["reconstruct", str(project), "--run", "room", "--mask-source", "none", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "the model is empty, no frame was integrated" in err and "of 4 frames" in err
    assert main(["reconstruct", str(project), "--run", "room", "--mask-source", "none"]) == 1
    assert _nothing_written(project, out)
    # `volume` builds a reconstruction when none is cached: the same error, nothing cached.
    assert main(["volume", str(project), "--run", "room"]) == 1
    assert "the model is empty" in capsys.readouterr().err
    assert _nothing_written(project, out)


def test_a_model_without_surface_is_an_error(tmp_path):
    # The only frame sees one depth pixel: it is integrated, but no surface comes out of the model.
    project = _project(tmp_path, count=1)
    depth_path = tmp_path / "frames" / "depth" / "0000.png"
    depth = np.zeros((room.intrinsics().height, room.intrinsics().width), np.uint16)
    depth[60, 80] = 7000
    cv2.imwrite(str(depth_path), depth)
    out = tmp_path / "out"
    with Project.open(project) as opened, pytest.raises(EmptyModelError, match="no surface.*tracked 1 of 1"):
        reconstruct(opened, "room", TrackerConfig(device="cpu", voxel_size=0.02, depth_max=4.0), "none", out=out)
    assert _nothing_written(project, out) and not list(tmp_path.glob(".out*"))


def test_the_tracked_share_is_in_status_json_and_on_the_cli(tmp_path, capsys):
    frames = tmp_path / "frames"
    run, _ = room.write_run(frames, count=8, tilt=20.0)
    room.spoil_depth(run, (3, 5, 6), seed=3)
    with Project.create(tmp_path / "project") as project:
        project.add_run(run)
    out = tmp_path / "out"
    assert main(["reconstruct", str(tmp_path / "project"), "--run", "room", "--mask-source", "none",
                 "--voxel", "0.02", "--depth-max", "4", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "tracked 5 of 8 frames (62 %); 3 lost" in captured.out
    assert "warning: only 62 % of the frames were tracked (below 80 %)" in captured.err
    tracking = json.loads((out / "status.json").read_text())["tracking"]
    assert tracking["tracked"] == 5 and tracking["lost"] == 3 and tracking["share"] == 0.625
    assert tracking["text"] == "tracked 5 of 8 frames (62 %); 3 lost" and tracking["warning"]
    statuses = [f["status"] for f in json.loads((out / "status.json").read_text())["frames"]]
    assert [i for i, s in enumerate(statuses) if s == "lost"] == [3, 5, 6]


def test_a_read_only_result_is_still_previewed_decimated_without_keeping_the_preview(tmp_path):
    result = mesh_only_result(tmp_path / "result", alley_mesh(4.0, 1.0))
    with read_only(result.folder) as view:
        small, full = preview_mesh(replace(result, folder=view), 20_000)
        assert len(small.triangles) <= 20_000 < full
        assert [p.name for p in view.iterdir()] == ["mesh.ply"]
