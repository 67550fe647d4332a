"""Videos (.mp4, .avi, ...) through OpenCV: colour only, frames extracted once as JPEG (quality 95).

Timestamps are frame index / the video's frame rate (``--fps`` when the video
states none). Intrinsics come from ``--intrinsics`` or are guessed
(``meta["intrinsics"] == "guessed"``); a video run has no depth, so it is for
labeling only.
"""

from __future__ import annotations

import math
from pathlib import Path

from labeling.atomic import write_image
from labeling.errors import InputError
from labeling.progress import Progress, silent
from labeling.run import Run
from labeling.sources.common import ImportOptions, RawFrame, guessed_intrinsics, number_frames, pinhole

SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg")
JPEG_QUALITY = 95


def detect(path: Path) -> bool:
    return path.is_file() and path.suffix.lower() in SUFFIXES


def extract(path: Path, options: ImportOptions, folder: Path, progress: Progress = silent) -> Run:
    """Decode every frame of ``path`` into ``folder/color/NNNNNN.jpg`` and return the run."""
    import cv2

    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise InputError(path, "cannot be opened as a video (not a video, truncated, or an unsupported codec)")
    raw: list[RawFrame] = []
    try:
        fps = capture.get(cv2.CAP_PROP_FPS)
        if not fps or math.isnan(fps) or fps <= 0:
            if not options.fps:
                raise InputError(path, "video does not state its frame rate; give one", setting="frame rate")
            fps = options.fps
        total = max(int(capture.get(cv2.CAP_PROP_FRAME_COUNT)), 0)
        color_dir = folder / "color"
        color_dir.mkdir()
        size = None
        while True:
            ok, image = capture.read()
            if not ok:
                break
            size = size or (image.shape[1], image.shape[0])
            color_path = color_dir / f"{len(raw):06d}.jpg"
            write_image(color_path, image, (cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY))
            raw.append(RawFrame(len(raw) / fps, color_path))
            progress(len(raw), max(total, len(raw)), "extracting video frames")
    finally:
        capture.release()
    if not raw:
        raise InputError(path, "video has no decodable frames")
    width, height = size
    intrinsics = pinhole(options.intrinsics, width, height) if options.intrinsics else guessed_intrinsics(width, height)
    return Run(name=path.stem, intrinsics=intrinsics, depth_scale=options.depth_scale or 1000.0,
               frames=number_frames(raw, options.stride), source=str(path), source_format="video",
               meta={"intrinsics": "explicit" if options.intrinsics else "guessed", "fps": fps})
