"""TUM RGB-D benchmark layout: ``rgb.txt``, ``depth.txt``, optional ``associations.txt`` and ``groundtruth.txt``.

Colour and depth are paired from ``associations.txt`` when it exists, otherwise
by nearest timestamp (at most 0.02 s apart, each depth used once, as the
benchmark's ``associate.py`` does). Colour frames without a depth partner are
left out, as in the benchmark's associated sequences.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from labeling.errors import InputError
from labeling.progress import Progress, silent
from labeling.run import Intrinsics, Run
from labeling.sources.common import ImportOptions, RawFrame, check_increasing, image_size, number_frames, pinhole

DEPTH_SCALE = 5000.0
MAX_DIFFERENCE = 0.02
ROS_DEFAULT = (525.0, 525.0, 319.5, 239.5)
CAMERAS: dict[str, tuple[tuple[float, float, float, float], tuple[float, ...]]] = {
    "tum-fr1": ((517.3, 516.5, 318.6, 255.3), (0.2624, -0.9531, -0.0054, 0.0026, 1.1633)),
    "tum-fr2": ((520.9, 521.0, 325.1, 249.7), (0.2312, -0.7849, -0.0033, -0.0001, 0.9172)),
    "tum-fr3": ((535.4, 539.2, 320.1, 247.6), ()),
}
_SEQUENCE_CAMERA = re.compile(r"(?:freiburg|fr)[_-]?([123])(?!\d)")


LISTS = ("rgb.txt", "depth.txt", "associations.txt")


def detect(folder: Path) -> bool:
    """A folder with any of the TUM lists (so that a folder missing some is told which)."""
    return folder.is_dir() and any((folder / name).is_file() for name in LISTS)


def read(folder: Path, options: ImportOptions, progress: Progress = silent) -> Run:
    """The run of a TUM sequence folder; frames are referenced in place."""
    associations = folder / "associations.txt"
    lacking = [name for name in LISTS[:2] if not (folder / name).is_file()]
    if not associations.is_file() and lacking:
        raise InputError(folder, f"TUM folder has no associations.txt and no {' or '.join(lacking)}: it needs "
                         "rgb.txt and depth.txt, or associations.txt")
    if associations.is_file():
        raw = _associations(associations)
        check_increasing([f.timestamp for f in raw], associations, [f.color_path.name for f in raw])
        paired_from = "associations.txt"
    else:
        colors = _list(folder / "rgb.txt")
        raw = associate(colors, _list(folder / "depth.txt"))
        paired_from = (f"nearest timestamp within {MAX_DIFFERENCE} s; {len(colors) - len(raw)} colour frames "
                       "without depth left out")
    if not raw:
        raise InputError(folder, "no colour frame has a depth frame within "
                         f"{MAX_DIFFERENCE} s (check rgb.txt and depth.txt)")
    width, height = image_size(raw[0].color_path)
    intrinsics, camera = _intrinsics(folder, options, width, height)
    groundtruth = folder / "groundtruth.txt"
    return Run(name=folder.name, intrinsics=intrinsics,
               depth_scale=options.depth_scale or DEPTH_SCALE,
               frames=number_frames(raw, options.stride),
               groundtruth=groundtruth if groundtruth.is_file() else None,
               source=str(folder), source_format="tum",
               meta={"camera": camera, "paired_from": paired_from})


def associate(colors: list[tuple[float, Path]], depths: list[tuple[float, Path]],
              max_difference: float = MAX_DIFFERENCE) -> list[RawFrame]:
    """Pair each colour with the nearest unused depth, closest pairs first, in colour order."""
    if not colors or not depths:
        return []
    d_times = np.array([t for t, _ in depths])
    candidates = []
    for ci, (t, _) in enumerate(colors):
        lo, hi = np.searchsorted(d_times, [t - max_difference, t + max_difference])
        candidates.extend((abs(d_times[di] - t), ci, di) for di in range(lo, hi)
                          if abs(d_times[di] - t) <= max_difference)
    candidates.sort()
    used_colors: dict[int, int] = {}
    used_depths: set[int] = set()
    for _, ci, di in candidates:
        if ci not in used_colors and di not in used_depths:
            used_colors[ci] = di
            used_depths.add(di)
    return [RawFrame(colors[ci][0], colors[ci][1], depths[di][1], depths[di][0])
            for ci, di in sorted(used_colors.items())]


def _list(path: Path) -> list[tuple[float, Path]]:
    """``timestamp filename`` lines of rgb.txt / depth.txt, checked to increase."""
    rows = [(float(cols[0]), path.parent / cols[1]) for cols in _rows(path, 2)]
    check_increasing([t for t, _ in rows], path, [p.name for _, p in rows])
    return rows


def _associations(path: Path) -> list[RawFrame]:
    return [RawFrame(float(c[0]), path.parent / c[1], path.parent / c[3], float(c[2])) for c in _rows(path, 4)]


def _rows(path: Path, columns: int) -> list[list[str]]:
    """Non-comment lines of a TUM list file split into columns, with the timestamps checked to be numbers."""
    if not path.is_file():
        raise InputError(path, "is missing (a TUM folder needs rgb.txt and depth.txt, or associations.txt)")
    rows = []
    for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
        cols = line.split()
        if not cols or cols[0].startswith("#"):
            continue
        try:
            if len(cols) < columns:
                raise ValueError
            for i in range(0, columns, 2):
                float(cols[i])
        except ValueError:
            raise InputError(path, f"line {number} is not 'timestamp filename"
                             f"{' timestamp filename' if columns == 4 else ''}': {line.strip()!r}") from None
        rows.append(cols)
    if not rows:
        raise InputError(path, "lists no frames")
    return rows


def _intrinsics(folder: Path, options: ImportOptions, width: int, height: int) -> tuple[Intrinsics, str]:
    """Explicit intrinsics, else the named camera, else the camera in the folder name, else the ROS default."""
    if options.intrinsics is not None:
        return pinhole(options.intrinsics, width, height), "explicit"
    camera = options.camera or camera_from_name(folder.name)
    if camera is None:
        return pinhole(ROS_DEFAULT, width, height), "ros-default"
    if camera not in CAMERAS:
        raise InputError(folder, f"unknown camera {camera!r}; use one of {', '.join(CAMERAS)}")
    values, distortion = CAMERAS[camera]
    return pinhole(values, width, height, distortion), camera


def camera_from_name(name: str) -> str | None:
    """``tum-frN`` when the folder name says freiburgN / frN, else None."""
    match = _SEQUENCE_CAMERA.search(name.lower())
    return f"tum-fr{match.group(1)}" if match else None
