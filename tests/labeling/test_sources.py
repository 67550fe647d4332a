"""Run sources and `barnlab import`: real TUM data, image folders, a written mp4 (RealSense recordings: test_sources_realsense.py)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.cli import main
from tests.support.import_project import assert_unchanged, project  # noqa: F401 (fixture)
from labeling.errors import InputError
from labeling.project import Project
from labeling.sources import import_run, tum


def association_rows(folder: Path) -> list[list[str]]:
    return [line.split() for line in (folder / "associations.txt").read_text().splitlines()
            if line.strip() and not line.startswith("#")]


def scene(rng: np.random.Generator, width: int = 64, height: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """A smooth colour image (RGB) and a depth image in millimetres, distinct per call."""
    y, x = np.mgrid[0:height, 0:width]
    phase = rng.uniform(0, 2 * np.pi, 3)
    color = np.stack([127 + 120 * np.sin(x / 9 + phase[c] + y / 13) for c in range(3)], axis=-1).astype(np.uint8)
    depth = (1500 + 800 * np.cos(x / 17 + phase[0]) + 5 * y).astype(np.uint16)
    return color, depth


def write_pairs(folder: Path, count: int, color_dir: str = "color", depth: bool = True, size=(64, 48)) -> None:
    rng = np.random.default_rng(7)
    (folder / color_dir).mkdir(parents=True)
    if depth:
        (folder / "depth").mkdir()
    for i in range(count):
        color, d = scene(rng, *size)
        cv2.imwrite(str(folder / color_dir / f"frame{i}.png"), cv2.cvtColor(color, cv2.COLOR_RGB2BGR))
        if depth:
            cv2.imwrite(str(folder / "depth" / f"frame{i}.png"), d)


def tum_copy(source: Path, target: Path, frames: int = 6) -> Path:
    """A TUM folder with the first ``frames`` associated images of ``source`` (copied, so tests may damage them)."""
    rows = association_rows(source)[:frames]
    for sub in ("rgb", "depth"):
        (target / sub).mkdir(parents=True)
    for row in rows:
        for rel in (row[1], row[3]):
            shutil.copy(source / rel, target / rel)
    (target / "rgb.txt").write_text("# color images\n" + "".join(f"{r[0]} {r[1]}\n" for r in rows))
    (target / "depth.txt").write_text("# depth maps\n" + "".join(f"{r[2]} {r[3]}\n" for r in rows))
    return target


# ----- TUM ----------------------------------------------------------------

def test_tum_fr1_rpy_import_and_info(fr1_rpy: Path, tmp_path: Path, capsys) -> None:
    folder = tmp_path / "project"
    assert main(["new", str(folder)]) == 0
    assert main(["import", str(folder), str(fr1_rpy)]) == 0
    capsys.readouterr()
    assert main(["info", str(folder), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    rows = association_rows(fr1_rpy)
    [info] = summary["runs"]
    assert info["frames"] == len(rows) == 120
    assert info["labeling_frames"] == 120 and info["has_depth"] and info["format"] == "tum"
    assert info["first_timestamp"] == float(rows[0][0]) and info["last_timestamp"] == float(rows[-1][0])
    assert info["intrinsics"] == {"width": 640, "height": 480, "fx": 517.3, "fy": 516.5, "cx": 318.6, "cy": 255.3,
                                  "distortion": [0.2624, -0.9531, -0.0054, 0.0026, 1.1633]}
    assert info["depth_scale"] == 5000.0
    assert info["groundtruth"] == str(fr1_rpy / "groundtruth.txt")

    with Project.open(folder) as project:
        run = project.run(info["name"])
    assert [f.timestamp for f in run.frames] == [float(r[0]) for r in rows]
    assert [f.depth_timestamp for f in run.frames] == [float(r[2]) for r in rows]
    assert [f.color_path for f in run.frames] == [fr1_rpy / r[1] for r in rows]
    assert [f.depth_path for f in run.frames] == [fr1_rpy / r[3] for r in rows]
    frame = run.load(60)
    assert frame.color.shape == (480, 640, 3) and frame.depth.dtype == np.uint16 and frame.depth.max() > 0
    assert not (folder / "runs").exists(), "folder frames are referenced, not copied"


def test_tum_nearest_timestamp_association_matches_associations_file(fr1_rpy: Path, tmp_path: Path,
                                                                      project: Project) -> None:
    folder = tmp_path / "fr1_rpy_lists_only"
    folder.mkdir()
    for name in ("rgb", "depth", "rgb.txt", "depth.txt"):
        (folder / name).symlink_to(fr1_rpy / name)
    run = project.run(import_run(project, folder).name)
    rows = association_rows(fr1_rpy)
    assert [(f.timestamp, f.depth_timestamp) for f in run.frames] == [(float(r[0]), float(r[2])) for r in rows]
    assert run.meta["paired_from"] == "nearest timestamp within 0.02 s; 0 colour frames without depth left out"


def test_associate_is_greedy_unique_and_bounded() -> None:
    colors = [(0.0, Path("c0")), (0.030, Path("c1")), (0.040, Path("c2")), (1.0, Path("c3"))]
    depths = [(0.005, Path("d0")), (0.036, Path("d1")), (0.5, Path("d2"))]
    pairs = tum.associate(colors, depths)
    # c2 (0.004 away) wins d1 over c1 (0.006 away); c1's other option d0 is 0.025 away: too far; c3 has none.
    assert [(f.color_path.name, f.depth_path.name) for f in pairs] == [("c0", "d0"), ("c2", "d1")]


def test_tum_intrinsics_choice(fr1_rpy: Path, tmp_path: Path, project: Project) -> None:
    plain = tum_copy(fr1_rpy, tmp_path / "office")
    default = project.run(import_run(project, plain, name="ros").name).intrinsics
    assert (default.fx, default.fy, default.cx, default.cy, default.distortion) == (525.0, 525.0, 319.5, 239.5, ())
    fr3 = project.run(import_run(project, plain, name="fr3", camera="tum-fr3").name).intrinsics
    assert (fr3.fx, fr3.fy, fr3.cx, fr3.cy, fr3.distortion) == (535.4, 539.2, 320.1, 247.6, ())
    fr2 = project.run(import_run(project, plain, name="fr2", camera="tum-fr2").name).intrinsics
    assert fr2.fx == 520.9 and fr2.distortion[0] == 0.2312
    given = project.run(import_run(project, plain, name="given", camera="tum-fr3",
                                   intrinsics=(500, 501, 320, 240)).name).intrinsics
    assert (given.width, given.height, given.fx, given.fy, given.cx, given.cy) == (640, 480, 500, 501, 320, 240)
    assert tum.camera_from_name("rgbd_dataset_freiburg2_desk") == "tum-fr2"
    assert tum.camera_from_name("fr10_data") is None


def test_stride_marks_every_nth_frame_and_keeps_all(fr1_rpy: Path, project: Project) -> None:
    info = import_run(project, fr1_rpy, stride=15)
    run = project.run(info.name)
    assert info.frame_count == 120 and info.labeling_count == 8
    assert [f.index for f in run.labeling_frames()] == list(range(0, 120, 15))
    assert [f.index for f in run.frames] == list(range(120))


# ----- bad input ----------------------------------------------------------

def test_missing_image(fr1_rpy: Path, tmp_path: Path, project: Project) -> None:
    folder = tum_copy(fr1_rpy, tmp_path / "fr1")
    victim = sorted((folder / "rgb").iterdir())[3]
    victim.unlink()
    with pytest.raises(InputError, match="colour image is missing") as err:
        import_run(project, folder)
    assert err.value.path == victim
    assert_unchanged(project)


def test_truncated_image(fr1_rpy: Path, tmp_path: Path, project: Project) -> None:
    folder = tum_copy(fr1_rpy, tmp_path / "fr1")
    victim = sorted((folder / "depth").iterdir())[2]
    victim.write_bytes(victim.read_bytes()[: victim.stat().st_size // 2])
    with pytest.raises(InputError, match="depth image is truncated") as err:
        import_run(project, folder)
    assert err.value.path == victim
    assert_unchanged(project)


def test_truncated_image_is_caught_on_decode(tmp_path: Path) -> None:
    """A frame damaged after import fails with a clear error when it is loaded."""
    folder = tmp_path / "pairs"
    write_pairs(folder, 3)
    (folder / "camera.json").write_text(json.dumps({"width": 64, "height": 48, "fx": 60, "fy": 60, "cx": 32,
                                                    "cy": 24, "depth_scale": 1000}))
    with Project.create(tmp_path / "project") as project:
        run = project.run(import_run(project, folder).name)
    victim = run.frames[1].color_path
    victim.write_bytes(victim.read_bytes()[:60])
    with pytest.raises(InputError, match="cannot be decoded") as err:
        run.load(1)
    assert err.value.path == victim


def test_colour_depth_size_mismatch(fr1_rpy: Path, tmp_path: Path, project: Project) -> None:
    folder = tum_copy(fr1_rpy, tmp_path / "fr1")
    victim = sorted((folder / "depth").iterdir())[3]  # mid-run: found from the PNG header, without decoding
    cv2.imwrite(str(victim), cv2.resize(cv2.imread(str(victim), cv2.IMREAD_UNCHANGED), (320, 240),
                                        interpolation=cv2.INTER_NEAREST))
    with pytest.raises(InputError, match="depth image is 320x240 but colour .* is 640x480") as err:
        import_run(project, folder)
    assert err.value.path == victim
    assert_unchanged(project)


def test_non_monotonic_timestamps(fr1_rpy: Path, tmp_path: Path, project: Project) -> None:
    folder = tum_copy(fr1_rpy, tmp_path / "fr1")
    lines = (folder / "rgb.txt").read_text().splitlines()
    lines[3], lines[4] = lines[4], lines[3]
    (folder / "rgb.txt").write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match="timestamps are not increasing: entry 4") as err:
        import_run(project, folder)
    assert err.value.path == folder / "rgb.txt"
    assert_unchanged(project)


def test_malformed_list_line(fr1_rpy: Path, tmp_path: Path, project: Project) -> None:
    folder = tum_copy(fr1_rpy, tmp_path / "fr1")
    with open(folder / "depth.txt", "a") as f:
        f.write("not-a-time depth/x.png\n")
    with pytest.raises(InputError, match="line 8 is not 'timestamp filename'"):
        import_run(project, folder)
    assert_unchanged(project)


def test_empty_folder_and_unknown_layout(tmp_path: Path, project: Project) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputError, match="folder is empty") as err:
        import_run(project, empty)
    assert err.value.path == empty
    odd = tmp_path / "odd"
    odd.mkdir()
    (odd / "notes.txt").write_text("hello")
    with pytest.raises(InputError, match="unknown layout"):
        import_run(project, odd)
    (tmp_path / "scan.ply").write_text("ply")
    with pytest.raises(InputError, match="unknown layout"):
        import_run(project, tmp_path / "scan.ply")
    with pytest.raises(InputError, match="does not exist"):
        import_run(project, tmp_path / "nowhere")
    assert_unchanged(project)


def test_cli_reports_bad_input_in_one_line(tmp_path: Path, capsys) -> None:
    main(["new", str(tmp_path / "project")])
    (tmp_path / "empty").mkdir()
    assert main(["import", str(tmp_path / "project"), str(tmp_path / "empty")]) == 1
    err = capsys.readouterr().err.strip()
    assert err == f"barnlab: error: {tmp_path / 'empty'}: folder is empty"


def test_cli_format_and_option_errors(fr1_rpy: Path, tmp_path: Path, capsys) -> None:
    folder = tmp_path / "project"
    main(["new", str(folder)])
    assert main(["import", str(folder), str(fr1_rpy), "--format", "folders"]) == 1
    assert "depth image is missing for colour 1305031229.528748.png" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["import", str(folder), str(fr1_rpy), "--intrinsics", "517,516,318"])
    assert exit_.value.code == 2 and "expected four numbers fx,fy,cx,cy" in capsys.readouterr().err
    assert main(["import", str(folder), str(fr1_rpy), "--name", "fr1", "--camera", "tum-fr3", "--stride", "10",
                 "--depth-scale", "5208"]) == 0
    assert "imported run 'fr1': 120 frames, 12 for labeling (tum)" in capsys.readouterr().out
    assert main(["import", str(folder), str(fr1_rpy), "--name", "fr1"]) == 1
    assert f"a run named 'fr1' already exists in {folder}; choose another run name (--name)\n" in capsys.readouterr().err
    with Project.open(folder) as project:
        run = project.run("fr1")
    assert run.intrinsics.fx == 535.4 and run.depth_scale == 5208 and run.meta["camera"] == "tum-fr3"


# ----- image folders ------------------------------------------------------

def test_folder_pairs_with_camera_json(tmp_path: Path, project: Project) -> None:
    folder = tmp_path / "barn_pairs"
    write_pairs(folder, 12)
    (folder / "camera.json").write_text(json.dumps({"width": 64, "height": 48, "fx": 61.5, "fy": 62.0, "cx": 31.5,
                                                    "cy": 23.5, "depth_scale": 4000}))
    info = import_run(project, folder, stride=5, fps=30)
    run = project.run(info.name)
    assert (info.frame_count, info.labeling_count, info.source_format) == (12, 3, "folders")
    k = run.intrinsics
    assert (k.width, k.height, k.fx, k.fy, k.cx, k.cy) == (64, 48, 61.5, 62.0, 31.5, 23.5)
    assert run.depth_scale == 4000
    # frame2 sorts before frame10; timestamps are index / fps, shared by depth
    assert [f.color_path.name for f in run.frames[:3]] == ["frame0.png", "frame1.png", "frame2.png"]
    assert run.frames[10].color_path == folder / "color" / "frame10.png"
    assert run.frames[10].depth_path == folder / "depth" / "frame10.png"
    assert [f.timestamp for f in run.frames] == pytest.approx([i / 30 for i in range(12)])
    assert all(f.depth_timestamp == f.timestamp for f in run.frames)
    assert run.meta["timestamps"] == "index / 30 fps"
    assert project.run(import_run(project, folder, name="scaled", depth_scale=1000).name).depth_scale == 1000


def test_folder_timestamps_from_file_and_names(tmp_path: Path, project: Project) -> None:
    folder = tmp_path / "timed"
    write_pairs(folder, 4, color_dir="rgb")
    (folder / "timestamps.txt").write_text("# t name\n" + "".join(f"{10 + i * 0.1:.1f} rgb/frame{i}.png\n"
                                                                 for i in reversed(range(4))))
    run = project.run(import_run(project, folder, intrinsics=(60, 60, 32, 24)).name)
    assert [f.timestamp for f in run.frames] == [10.0, 10.1, 10.2, 10.3]
    assert run.depth_scale == 1000 and run.meta["intrinsics"] == "explicit"

    named = tmp_path / "named"
    write_pairs(named, 3, color_dir="images", depth=False)
    for i, path in enumerate(sorted((named / "images").iterdir())):
        path.rename(path.with_name(f"1305031229.{500 + 33 * i:06d}.png"))
    run = project.run(import_run(project, named).name)
    assert [f.timestamp for f in run.frames] == [1305031229.0005, 1305031229.000533, 1305031229.000566]
    assert not run.has_depth and run.meta["intrinsics"] == "guessed"


def test_colour_only_folder_without_subfolder(tmp_path: Path, project: Project) -> None:
    folder = tmp_path / "snapshots"
    write_pairs(folder, 3, color_dir="images", depth=False)
    flat = tmp_path / "flat"
    (folder / "images").rename(flat)
    info = import_run(project, flat)
    run = project.run(info.name)
    assert info.frame_count == 3 and not run.has_depth and run.intrinsics.width == 64


def test_folder_errors(tmp_path: Path, project: Project, capsys) -> None:
    folder = tmp_path / "pairs"
    write_pairs(folder, 3)
    needs = "camera.json: is missing: an RGB-D folder needs intrinsics from camera.json (width, height, fx, fy, " \
            "cx, cy, depth_scale) or given as fx, fy, cx, cy"
    with pytest.raises(InputError, match=re.escape(needs) + "$"):
        import_run(project, folder)
    assert main(["import", str(project.folder), str(folder)]) == 1
    assert capsys.readouterr().err.endswith(f"{needs} (--intrinsics)\n")
    (folder / "depth" / "frame1.png").unlink()
    with pytest.raises(InputError, match=r"frame1.png: depth image is missing for colour frame1.png \(1 of 3"):
        import_run(project, folder, intrinsics=(60, 60, 32, 24))
    (folder / "camera.json").write_text(json.dumps({"width": 640, "height": 480, "fx": 1, "fy": 1, "cx": 1, "cy": 1}))
    shutil.rmtree(folder / "depth")
    with pytest.raises(InputError, match="says 640x480 but frame0.png is 64x48"):
        import_run(project, folder)
    (folder / "camera.json").write_text('{"width": 64, "height": 48, "fx": "sixty"}')
    with pytest.raises(InputError, match="camera.json: lacks a number for fx, fy, cx, cy"):
        import_run(project, folder)
    (folder / "timestamps.txt").write_text("0.1\n0.2\n")
    with pytest.raises(InputError, match="lists 2 timestamps for 3 colour images"):
        import_run(project, folder, intrinsics=(60, 60, 32, 24))
    assert_unchanged(project)


# ----- video --------------------------------------------------------------

def test_video_frames_extracted_with_timestamps(tmp_path: Path, project: Project) -> None:
    path = tmp_path / "walkthrough.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (64, 48))
    rng = np.random.default_rng(5)
    written = [cv2.cvtColor(scene(rng)[0], cv2.COLOR_RGB2BGR) for _ in range(10)]
    for image in written:
        writer.write(image)
    writer.release()
    info = import_run(project, path, stride=3)
    run = project.run(info.name)
    assert (info.frame_count, info.labeling_count, info.source_format) == (10, 4, "video")
    assert not run.has_depth and run.meta["intrinsics"] == "guessed"
    assert [f.timestamp for f in run.frames] == pytest.approx([i / 10 for i in range(10)])
    assert run.frames[0].color_path.parent == project.folder / "runs" / "walkthrough" / "color"
    decoded = run.load(6).color
    assert np.abs(decoded.astype(int) - cv2.cvtColor(written[6], cv2.COLOR_BGR2RGB)).mean() < 12
    # the 6th frame looks like the 6th written frame, not its neighbours
    assert np.abs(decoded.astype(int) - cv2.cvtColor(written[5], cv2.COLOR_BGR2RGB)).mean() > 20


def test_unreadable_video(tmp_path: Path, project: Project) -> None:
    path = tmp_path / "broken.mp4"
    path.write_bytes(b"\x00" * 2048)
    with pytest.raises(InputError, match="cannot be opened as a video") as err:
        import_run(project, path)
    assert err.value.path == path
    assert_unchanged(project)


# ----- CLI start-up -------------------------------------------------------

def test_parser_imports_no_heavy_library() -> None:
    code = ("import sys, app.cli; app.cli.build_parser(); "
            "print([m for m in ('open3d', 'PySide6', 'vtk', 'onnxruntime') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_an_argument_that_is_no_command_opens_the_app(tmp_path: Path, monkeypatch) -> None:
    from app import cli
    from app.commands import project as project_commands

    opened = []
    monkeypatch.setattr(project_commands, "_gui", lambda args: opened.append(args.project) or 0)
    assert cli.main([str(tmp_path)]) == 0 and cli.main([]) == 0
    assert cli.main(["new", str(tmp_path / "made")]) == 0 and (tmp_path / "made" / "barnlab.sqlite").is_file()
    assert opened == [str(tmp_path), None]
