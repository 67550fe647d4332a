"""Write the demo run to disk, store it in a project, and read its exact masks back.

Layout of a rendered run folder::

    color/000000.png    RGB colour
    depth/000000.png    uint16 depth in millimetres (depth_scale 1000), 0 = no measurement
    labels/000000.png   uint16 label image: 0 background, 1 silage, 2+ one value per cow
    groundtruth.txt     TUM poses world_from_camera, stamped with the depth timestamps
    meta.json           seed, size, windrow volume, camera speed, label values
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from labeling import masks
from labeling.demo.render import intrinsics, render_frame
from labeling.demo.scene import FIRST_COW, FPS, FRAME_COUNT, LABEL_STRIDE, SILAGE, SPEED, DemoScene
from labeling.demo.sensor import DEPTH_SCALE
from labeling.atomic import atomic_folder, write_image, write_json
from labeling.errors import BarnlabError, InputError
from labeling.progress import Progress, silent
from labeling.project import DB_NAME, Project
from labeling.run import FrameRef, Run
from labeling.trajectory import Trajectory, write_tum

RUN_NAME = "demo"
SOURCE_FORMAT = "demo"
TIME0 = 1700000000.0  # timestamp of the first frame (seconds)


def write_demo_run(folder: str | Path, size: str = "small", seed: int = 0, progress: Progress = silent,
                   frames: int = FRAME_COUNT) -> Run:
    """Render the demo run of ``frames`` frames into ``folder`` (which must not exist) and return it as a :class:`Run`.

    More frames than the bundled run's drive the robot along a longer alley (:meth:`DemoScene.build`).

    The frames are written to a temporary sibling folder that is renamed when
    complete, so a cancelled or failed render leaves nothing behind.
    """
    folder = Path(folder).expanduser().resolve()
    if folder.exists():
        raise InputError(folder, "already exists; choose an empty place for the demo run")
    if frames < 2:
        raise BarnlabError(f"the demo run needs at least 2 frames, not {frames}")
    k = intrinsics(size)
    scene = DemoScene.build(seed, frames)
    with atomic_folder(folder) as temp:
        for sub in ("color", "depth", "labels"):
            (temp / sub).mkdir()
        poses = []
        for index in range(frames):
            progress(index, frames, f"rendering frame {index + 1}/{frames}")
            frame = render_frame(scene, index, size)
            _write_png(temp / "color" / _name(index), frame.color[..., ::-1])
            _write_png(temp / "depth" / _name(index), frame.depth)
            _write_png(temp / "labels" / _name(index), frame.labels)
            poses.append(frame.world_from_camera)
        timestamps = TIME0 + scene.times()
        write_tum(temp / "groundtruth.txt", Trajectory(timestamps, np.stack(poses)))
        meta = _meta(scene, size, seed)
        write_json(temp / "meta.json", meta, indent=2)
    progress(frames, frames, "rendered")
    frames = [FrameRef(i, float(ts), folder / "color" / _name(i), folder / "depth" / _name(i), float(ts),
                       labeling=i % LABEL_STRIDE == 0) for i, ts in enumerate(timestamps)]
    return Run(RUN_NAME, k, DEPTH_SCALE, frames, folder / "groundtruth.txt", str(folder), SOURCE_FORMAT, meta)


def create_demo_project(folder: str | Path, size: str = "small", with_labels: bool = False, seed: int = 0,
                        progress: Progress = silent, frames: int = FRAME_COUNT) -> Project:
    """Create a project in ``folder`` holding the demo run of ``frames`` frames (rendered into ``folder/runs/demo``).

    With ``with_labels`` every labeling frame also gets the exact masks as
    annotations (source ``groundtruth``): one per visible cow, one for the silage.
    The caller closes the returned project.
    """
    folder = Path(folder).expanduser().resolve()
    if (folder / DB_NAME).exists():
        raise InputError(folder, "already holds a barnlab project")
    made = [path for path in (folder, folder / "runs") if not path.exists()]
    try:
        run = write_demo_run(folder / "runs" / RUN_NAME, size, seed, progress, frames)
    except BaseException:
        if made:
            shutil.rmtree(made[0], ignore_errors=True)
        raise
    project = Project.create(folder)
    project.add_run(run)
    if with_labels:
        project.add_annotations(_groundtruth_annotations(run))
    return project


def exact_masks(run: Run, frame_index: int) -> dict[str, list[np.ndarray]]:
    """The exact H×W bool masks of a demo run's frame: ``{"cow": [one per visible cow], "silage": [0 or 1]}``."""
    labels = read_labels(run, frame_index)
    cows = [labels == value for value in np.unique(labels) if value >= FIRST_COW]
    silage = labels == SILAGE
    return {"cow": cows, "silage": [silage] if silage.any() else []}


def read_labels(run: Run, frame_index: int) -> np.ndarray:
    """The uint16 label image of a demo run's frame (0 background, 1 silage, 2+ cow instances)."""
    import cv2

    if run.source_format != SOURCE_FORMAT:
        raise BarnlabError(f"run {run.name!r} is not a demo run (format {run.source_format!r}); "
                           "exact masks exist only for demo runs")
    color_path = run.frames[frame_index].color_path
    path = color_path.parent.parent / "labels" / color_path.name
    labels = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if labels is None:
        raise InputError(path, "demo label image is missing or unreadable")
    return labels


def _groundtruth_annotations(run: Run):
    for ref in run.labeling_frames():
        labels = read_labels(run, ref.index)
        for value in np.unique(labels):
            if value == 0:
                continue
            name = "silage" if value == SILAGE else "cow"
            yield run.name, ref.index, name, masks.encode(labels == value), "groundtruth", {"instance": int(value)}


def _meta(scene: DemoScene, size: str, seed: int) -> dict:
    w = scene.windrow
    return {
        "seed": seed, "size": size, "fps": FPS, "frame_count": scene.frame_count, "label_stride": LABEL_STRIDE,
        "speed_mps": SPEED,
        "windrow_volume_m3": w.volume(), "alley_length_m": w.length,
        "windrow": {"x0": w.x0, "x1": w.x1, "y_front": w.y_front, "y_back": 0.0, "max_height_m": w.max_height()},
        "world": "x along the alley (robot drives +x), y towards the cows, z up; floor z = 0; curb face y = 0",
        "labels": {"0": "background", str(SILAGE): "silage", f"{FIRST_COW}+": "cow instances"},
    }


def _name(index: int) -> str:
    return f"{index:06d}.png"


def _write_png(path: Path, image: np.ndarray) -> None:
    import cv2

    write_image(path, image, (cv2.IMWRITE_PNG_COMPRESSION, 1))
