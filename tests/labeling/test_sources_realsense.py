"""RealSense recordings written by the SDK (``tests/support/realsense_recordings.py``): ``.bag`` (rosbag 1, committed,
SDK 2.55) and ``.db3`` (ROS 2, written here by the product's pyrealsense2), imported through pyrealsense2."""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.cli import main
from labeling.errors import Cancelled, InputError
from labeling.project import Project
from labeling.sources import describe_recording, import_run
from labeling.sources.realsense_playback import Pairing

pytest.importorskip("pyrealsense2")

from tests.conftest import REPO  # noqa: E402
from tests.support.import_project import assert_unchanged, project  # noqa: E402, F401 (fixture)
from tests.support.realsense_recordings import SPECS, SERIAL, Spec, color_image, depth_image, extrinsic_matrix, stamp_ms, write  # noqa: E402

BAGS = REPO / "tests" / "data" / "realsense"
FORMATS = ("bag", "db3")


@pytest.fixture(scope="session")
def db3_folder(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("db3")
    for name, spec in SPECS.items():
        write(spec, folder / f"{name}.db3")
    return folder


@pytest.fixture(params=FORMATS)
def recording(request, db3_folder):
    """``recording(name)``: the path of SPECS[name] in this test's format."""
    folder = BAGS if request.param == "bag" else db3_folder
    return lambda name: folder / f"{name}.{request.param}"


def reprojected(spec: Spec, n: int) -> tuple[np.ndarray, ...]:
    """Our own depth-to-colour reprojection of frame ``n``'s raw depth.

    Returns the colour pixel (u, v) and depth of each point that lands in the colour image,
    and whether it lies inside a surface (its 5×5 neighbourhood has one depth): at depth edges
    the SDK's pixel footprints overlap and either side may win.
    """
    depth = depth_image(spec, n)
    kernel = np.ones((5, 5), np.uint8)
    interior = (cv2.dilate(depth, kernel) == cv2.erode(depth, kernel)).ravel()
    raw = depth.astype(np.float64)
    width, height = spec.depth
    v, u = np.mgrid[0:height, 0:width]
    fx, fy, cx, cy = spec.depth_focal, spec.depth_focal * 1.002, width / 2 + 3.25, height / 2 - 1.75
    z = raw * spec.depth_units
    points = np.stack([(u - cx) / fx * z, (v - cy) / fy * z, z], axis=-1).reshape(-1, 3)
    transform = extrinsic_matrix(spec)
    cw, ch, _ = spec.color
    k = np.array([[spec.color_focal, 0, cw / 2 + 3.25], [0, spec.color_focal * 1.002, ch / 2 - 1.75], [0, 0, 1]])
    pixels, _ = cv2.projectPoints(points, cv2.Rodrigues(transform[:3, :3])[0], transform[:3, 3], k,
                                  np.array(spec.distortion))
    pixels = np.round(pixels.reshape(-1, 2)).astype(int)
    inside = (pixels[:, 0] >= 0) & (pixels[:, 0] < cw) & (pixels[:, 1] >= 0) & (pixels[:, 1] < ch)
    return pixels[inside, 0], pixels[inside, 1], raw.ravel()[inside], interior[inside]


def assert_aligned(spec: Spec, n: int, aligned: np.ndarray) -> None:
    """The SDK's aligned depth agrees with our reprojection inside surfaces, and a plain resize would not.

    Where depth pixels map to colour at about one to one, rounding leaves some colour pixels
    without depth (0): those are holes, not disagreement, but they must stay few.
    """
    u, v, z, interior = reprojected(spec, n)
    seen = aligned[v, u].astype(np.float64)
    filled = interior & (seen > 0)
    agree = np.abs(seen - z) <= 1
    assert filled.sum() > 0.9 * interior.sum(), f"frame {n}: {1 - filled.sum() / interior.sum():.3f} holes"
    assert agree[filled].mean() > 0.995, f"frame {n}: aligned depth agrees at {agree[filled].mean():.4f}"
    naive = cv2.resize(depth_image(spec, n), spec.color[:2], interpolation=cv2.INTER_NEAREST)
    assert (naive[v, u] == z)[interior].mean() < 0.97  # the extrinsic and intrinsics matter


def test_every_frame_with_its_own_stamps_intrinsics_and_pixels(recording, project: Project) -> None:
    spec = SPECS["d435_depth848_color1280"]
    info = import_run(project, recording(spec.name), stride=2)
    run = project.run(info.name)
    assert (info.frame_count, info.labeling_count, run.source_format) == (4, 2, "realsense")
    assert [f.timestamp for f in run.frames] == pytest.approx(
        [stamp_ms(spec, n, "color") / 1000 for n in range(4)], abs=1e-3)
    assert [f.depth_timestamp for f in run.frames] == pytest.approx(
        [stamp_ms(spec, n, "depth") / 1000 for n in range(4)], abs=1e-3)
    assert run.frames[1].depth_stamp == run.frames[1].depth_timestamp != run.frames[1].timestamp
    k = run.intrinsics
    assert (k.width, k.height) == (1280, 720)
    assert (k.fx, k.fy, k.cx, k.cy) == pytest.approx((910.0, 910.0 * 1.002, 643.25, 358.25), abs=1e-3)
    assert k.distortion == pytest.approx(spec.distortion, abs=1e-6)
    assert run.depth_scale == pytest.approx(1000.0, rel=1e-6)
    assert (run.meta["device"], run.meta["serial"]) == ("Intel RealSense D435I (software device)", SERIAL)
    for n in range(4):
        frame = run.load(n)
        np.testing.assert_array_equal(frame.color, color_image(spec, n))
        assert frame.depth.shape == (720, 1280)
        assert_aligned(spec, n, frame.depth)


def test_frame_set_with_a_stream_missing(recording, project: Project) -> None:
    spec = SPECS["missing_depth"]  # frame 2 has no depth, frame 4 no colour
    run = project.run(import_run(project, recording(spec.name)).name)
    kept = [0, 1, 3, 5]
    assert [f.timestamp for f in run.frames] == pytest.approx([stamp_ms(spec, n, "color") / 1000 for n in kept],
                                                               abs=1e-3)
    assert run.meta["dropped"] == {"color_without_depth": 1, "depth_without_color": 1}
    assert run.depth_scale == pytest.approx(10000.0, rel=1e-6)
    for index, n in enumerate(kept):
        frame = run.load(index)
        np.testing.assert_array_equal(frame.color, color_image(spec, n))
        assert_aligned(spec, n, frame.depth)


def test_colour_only_recording(recording, project: Project) -> None:
    spec = SPECS["color_only"]
    run = project.run(import_run(project, recording(spec.name)).name)
    assert len(run.frames) == 3 and not run.has_depth and run.depth_scale == 1000.0
    assert all(f.depth_timestamp is None for f in run.frames)
    np.testing.assert_array_equal(run.load(2).color, color_image(spec, 2))  # recorded as BGR8


def test_imu_streams_are_ignored(recording, project: Project, capsys) -> None:
    spec = SPECS["with_imu"]
    path = recording(spec.name)
    assert main(["import", str(project.folder), str(path), "--name", "imu", "--stride", "15"]) == 0
    out = capsys.readouterr().out
    assert "imported run 'imu': 4 frames, 1 for labeling (realsense)" in out
    assert "left out: streams" in out and "accel" in out and "gyro" in out
    run = project.run("imu")
    assert [f.depth_timestamp for f in run.frames] == pytest.approx(
        [stamp_ms(spec, n, "depth") / 1000 for n in range(4)], abs=1e-3)
    assert_aligned(spec, 3, run.load(3).depth)
    assert main(["info", str(project.folder)]) == 0
    info = capsys.readouterr().out
    assert SERIAL in info and "color 424x240 rgb8 30 fps" in info and "depth 424x240 z16 30 fps" in info
    assert "s recorded" in info
    described = describe_recording(path)
    assert described.startswith("Intel RealSense D435I") and "accel" in described


def test_part_of_a_recording_and_overrides(recording, project: Project) -> None:
    spec = SPECS["d435_depth848_color1280"]
    run = project.run(import_run(project, recording(spec.name), start=0.03, duration=0.04,
                                 intrinsics=(900.0, 901.0, 640.0, 360.0), depth_scale=999.0).name)
    assert [f.timestamp for f in run.frames] == pytest.approx([stamp_ms(spec, n, "color") / 1000 for n in (1, 2)],
                                                               abs=1e-3)
    k = run.intrinsics
    assert (k.width, k.height, k.fx, k.fy, k.cx, k.cy, k.distortion) == (1280, 720, 900.0, 901.0, 640.0, 360.0, ())
    assert run.depth_scale == 999.0
    with pytest.raises(InputError, match="holds no colour frames between 5 s and 6 s"):
        import_run(project, recording(spec.name), name="late", start=5.0, duration=1.0)


def test_cancel_leaves_nothing_behind(recording, project: Project) -> None:
    calls = []

    def cancel_at_two(done: int, total: int, text: str) -> None:
        calls.append(text)
        if done == 2:
            raise Cancelled("import")

    with pytest.raises(Cancelled):
        import_run(project, recording("d435_depth848_color1280"), progress=cancel_at_two)
    assert_unchanged(project)
    assert "frames/s" in calls[0]


@pytest.mark.parametrize("damage", ["truncated", "garbage"])
def test_damaged_recording_is_named_and_project_unchanged(recording, project: Project, tmp_path: Path,
                                                          damage: str) -> None:
    source = recording("with_imu")
    data = source.read_bytes()
    path = tmp_path / f"{damage}{source.suffix}"
    path.write_bytes(data[:len(data) * 2 // 3] if damage == "truncated" else np.random.default_rng(2).bytes(9000))
    with pytest.raises(InputError, match="cannot be read as a RealSense recording") as err:
        import_run(project, path)
    assert err.value.path == path
    assert_unchanged(project)


def test_without_pyrealsense2_recordings_are_refused_and_the_rest_works(project: Project, monkeypatch,
                                                                        tmp_path: Path) -> None:
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)
    source = BAGS / "color_only.bag"
    with pytest.raises(InputError, match="needs pyrealsense2, which is not installed") as err:
        import_run(project, source)
    assert err.value.path == source
    assert_unchanged(project)
    folder = tmp_path / "images"
    folder.mkdir()
    cv2.imwrite(str(folder / "0001.png"), color_image(SPECS["color_only"], 0))
    assert import_run(project, folder).frame_count == 1


def test_pairing_by_nearest_stamp_each_depth_once() -> None:
    pairing = Pairing(tolerance=16.0, stamp=lambda t: t, horizon=100.0)
    pairs = []
    # colour at 0, 33, 66, 100 (no depth near 66), depth early and late, an extra depth at 120 no colour takes
    for frame, is_color in [(1, False), (0, True), (33, True), (34, False), (35, False), (66, True),
                            (101, False), (100, True), (120, False)]:
        pairs += pairing.add(frame, is_color)
    pairs += pairing.finish()
    assert [(p.color, p.depth) for p in pairs] == [(0, 1), (33, 34), (66, None), (100, 101)]
    assert pairing.unpaired_depth == 2


def test_import_dialog_shows_the_recording_and_passes_stride_start_duration(qtbot) -> None:
    from app.import_dialog import ImportDialog

    dialog = ImportDialog()
    qtbot.addWidget(dialog)
    source = BAGS / "with_imu.bag"
    dialog.source.setText(str(source))
    dialog._describe()
    assert dialog.recording.isVisibleTo(dialog) and SERIAL in dialog.recording.text()
    assert "accel" in dialog.recording.text()
    dialog.stride.setValue(15)
    dialog.start.setValue(2.5)
    dialog.duration.setValue(10.0)
    options = dialog.options()
    assert (options["stride"], options["start"], options["duration"]) == (15, 2.5, 10.0)
    dialog.source.setText(str(source.with_suffix(".db3")))
    dialog._describe()
    assert "does not exist" in dialog.recording.text()


def test_colour_and_depth_from_one_sensor(recording, project: Project) -> None:
    spec = SPECS["d405_one_sensor"]
    run = project.run(import_run(project, recording(spec.name)).name)
    assert len(run.frames) == 3 and run.depth_scale == pytest.approx(10000.0, rel=1e-6)
    for n in range(3):
        np.testing.assert_array_equal(run.load(n).color, color_image(spec, n))
        assert_aligned(spec, n, run.load(n).depth)
