"""Import parameters no source can use (issue 14, items 12 and 17): refused before any work, for every source
type, with the value and the file named; the project stays unchanged."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.cli import SETTING_OPTIONS, main
from labeling.errors import BarnlabError, InputError
from labeling.project import Project
from labeling.sources import import_run

from tests.support.import_project import assert_unchanged, project  # noqa: E402, F401 (fixture)

RECORDING = Path(__file__).parents[1] / "data" / "realsense" / "with_imu.bag"
# (import_run's options, the CLI's arguments (None: argparse refuses them), the core's message as the import dialog
# shows it, the CLI's message)
BAD_OPTIONS = [
    ({"depth_scale": 0.0}, ["--depth-scale", "0"], "depth scale must be positive, got 0",
     "--depth-scale must be positive, got 0"),
    ({"depth_scale": -5000.0}, ["--depth-scale=-5000"], "depth scale must be positive, got -5000",
     "--depth-scale must be positive, got -5000"),
    ({"intrinsics": (0.0, 525.0, 319.5, 239.5)}, ["--intrinsics", "0,525,319.5,239.5"],
     "intrinsics gives fx = 0; focal lengths must be positive",
     "--intrinsics gives fx = 0; focal lengths must be positive"),
    ({"intrinsics": (525.0, -1.0, 319.5, 239.5)}, ["--intrinsics=525,-1,319.5,239.5"],
     "intrinsics gives fy = -1; focal lengths must be positive",
     "--intrinsics gives fy = -1; focal lengths must be positive"),
    ({"fps": 0.0}, ["--fps", "0"], "frame rate must be positive, got 0", "--fps must be positive, got 0"),
    ({"fps": -30.0}, ["--fps=-30"], "frame rate must be positive, got -30", "--fps must be positive, got -30"),
    ({"stride": 0}, None, "stride must be at least 1, got 0", "--stride must be at least 1, got 0"),
    ({"duration": 0.0}, ["--duration", "0"], "duration must be positive, got 0", "--duration must be positive, got 0"),
    ({"start": -1.0}, ["--start=-1"], "start must be 0 or more seconds, got -1",
     "--start must be 0 or more seconds, got -1"),
]
IDS = [core.split(",")[0] for _, _, core, _ in BAD_OPTIONS]
CLI_OPTIONS = [case for case in BAD_OPTIONS if case[1] is not None]


def rgbd_pairs(color_dir: Path, depth_dir: Path, names: list[str], seed: int) -> None:
    """Random 64×48 colour and 16-bit depth PNGs under the same names."""
    rng = np.random.default_rng(seed)
    color_dir.mkdir(parents=True)
    depth_dir.mkdir()
    for name in names:
        cv2.imwrite(str(color_dir / name), rng.integers(0, 255, (48, 64, 3), np.uint8))
        cv2.imwrite(str(depth_dir / name), rng.integers(500, 4000, (48, 64), np.uint16))


def tum_folder(root: Path) -> Path:
    folder = root / "rgbd_dataset_freiburg1_tiny"
    rgbd_pairs(folder / "rgb", folder / "depth", [f"{i}.png" for i in range(3)], 0)
    (folder / "rgb.txt").write_text("".join(f"{10 + i * 0.03:.6f} rgb/{i}.png\n" for i in range(3)))
    (folder / "depth.txt").write_text("".join(f"{10.001 + i * 0.03:.6f} depth/{i}.png\n" for i in range(3)))
    return folder


def image_folder(root: Path) -> Path:
    folder = root / "pairs"
    rgbd_pairs(folder / "color", folder / "depth", [f"{i:04d}.png" for i in range(3)], 1)
    (folder / "camera.json").write_text(json.dumps({"width": 64, "height": 48, "fx": 60.0, "fy": 60.0,
                                                    "cx": 32.0, "cy": 24.0, "depth_scale": 1000.0}))
    return folder


def video(root: Path) -> Path:
    path = root / "walk.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (64, 48))
    rng = np.random.default_rng(2)
    for _ in range(3):
        writer.write(rng.integers(0, 255, (48, 64, 3), np.uint8))
    writer.release()
    return path


def realsense(root: Path) -> Path:
    pytest.importorskip("pyrealsense2")
    return RECORDING


SOURCES = {"tum": tum_folder, "folders": image_folder, "video": video, "realsense": realsense}


@pytest.mark.parametrize("kind", SOURCES)
@pytest.mark.parametrize("options, arguments, message, cli_message", BAD_OPTIONS, ids=IDS)
def test_unusable_option_refused_for_every_source(tmp_path: Path, project: Project, kind: str, options: dict,
                                                  arguments: list, message: str, cli_message: str) -> None:
    source = SOURCES[kind](tmp_path)
    calls = []
    with pytest.raises(InputError) as err:
        import_run(project, source, progress=lambda *a: calls.append(a), **options)
    assert str(err.value) == f"{source.resolve()}: {message}"  # the words the import dialog shows
    assert err.value.naming(SETTING_OPTIONS[err.value.setting]) == f"{source.resolve()}: {cli_message}"
    assert err.value.path == source.resolve()
    assert calls == []  # refused before any work
    assert_unchanged(project)
    assert import_run(project, source).frame_count >= 3  # the same source with sound options imports


@pytest.mark.parametrize("key, value", [("fx", 0), ("fy", -2.5), ("width", 0), ("height", -48), ("depth_scale", 0)])
def test_camera_json_with_unusable_values(tmp_path: Path, project: Project, key: str, value: float) -> None:
    folder = image_folder(tmp_path)
    camera = json.loads((folder / "camera.json").read_text())
    (folder / "camera.json").write_text(json.dumps({**camera, key: value}))
    with pytest.raises(InputError, match=f"gives {key} = {value:g};") as err:
        import_run(project, folder)
    assert err.value.path == folder.resolve() / "camera.json"
    assert_unchanged(project)


@pytest.mark.parametrize("options, arguments, message, cli_message", CLI_OPTIONS,
                         ids=[core.split(",")[0] for _, _, core, _ in CLI_OPTIONS])
def test_cli_names_the_option_in_one_line(tmp_path: Path, project: Project, capsys, options: dict, arguments: list,
                                          message: str, cli_message: str) -> None:
    source = tum_folder(tmp_path)
    assert main(["import", str(project.folder), str(source), *arguments]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == f"barnlab: error: {source}: {cli_message}"
    assert_unchanged(project)


def test_tum_folder_without_its_lists_names_them(tmp_path: Path, project: Project) -> None:
    folder = tum_folder(tmp_path)
    (folder / "rgb.txt").unlink()
    with pytest.raises(InputError, match="has no associations.txt and no rgb.txt: it needs rgb.txt and depth.txt"):
        import_run(project, folder)
    (folder / "depth.txt").unlink()
    (folder / "groundtruth.txt").write_text("# nothing\n")
    with pytest.raises(InputError, match="no rgb.txt or depth.txt"):
        import_run(project, folder, format="tum")
    assert_unchanged(project)


def test_import_never_replaces_a_run_folder_another_import_made_meanwhile(tmp_path: Path, project: Project,
                                                                          monkeypatch) -> None:
    """Two imports of one name at once: the one that renames its frames into ``runs/<name>`` second fails and
    leaves the first one's frames alone (it used to replace them, then delete them when its run was refused)."""
    from labeling.sources import video as video_source

    extract = video_source.extract
    winner = project.folder / "runs" / "clip"

    def extract_while_another_import_finishes(*args, **kwargs):
        run = extract(*args, **kwargs)
        winner.mkdir(parents=True)
        (winner / "000000.png").write_bytes(b"the other import's frame")
        return run

    monkeypatch.setattr(video_source, "extract", extract_while_another_import_finishes)
    with pytest.raises(BarnlabError, match="already exists"):
        import_run(project, video(tmp_path), name="clip")
    assert sorted(p.name for p in winner.iterdir()) == ["000000.png"]
    assert (winner / "000000.png").read_bytes() == b"the other import's frame"
    assert not [p for p in winner.parent.iterdir() if p.name.startswith(".")]  # no staging left
    assert project.runs() == []
