"""What every run source shares: import options, frame numbering, cheap validation."""

from __future__ import annotations

import os
import re
import struct
from dataclasses import dataclass
from pathlib import Path

from labeling.errors import InputError
from labeling.progress import Progress, silent
from labeling.run import FrameRef, Intrinsics, Run, read_color, read_depth

COLOR_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
DEPTH_SUFFIXES = (".png", ".tif", ".tiff")
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_END = b"IEND\xaeB`\x82"
_JPEG_END = b"\xff\xd9"


@dataclass(frozen=True)
class ImportOptions:
    """The user's choices for one import; ``None`` means "take it from the source or the format's default"."""

    stride: int = 1
    camera: str | None = None
    intrinsics: tuple[float, float, float, float] | None = None
    depth_scale: float | None = None
    fps: float | None = None
    start: float = 0.0
    duration: float | None = None

    def check(self, source: Path) -> None:
        """Refuse values no source can use (none may silently become a default): InputError naming ``source``, the
        first unusable setting (``setting``, as the import dialog calls it) and its value."""
        problems = [("stride", f"stride must be at least 1, got {self.stride}")] if self.stride < 1 else []
        if self.intrinsics is not None:
            problems += [("intrinsics", p) for p in _focal_problems(*self.intrinsics[:2], "intrinsics")]
        for setting, value in (("depth scale", self.depth_scale), ("frame rate", self.fps),
                               ("duration", self.duration)):
            if value is not None and not value > 0:
                problems.append((setting, f"{setting} must be positive, got {value:g}"))
        if not self.start >= 0:
            problems.append(("start", f"start must be 0 or more seconds, got {self.start:g}"))
        if problems:
            setting, problem = problems[0]
            raise InputError(source, problem, setting=setting)


@dataclass(frozen=True)
class RawFrame:
    """One frame as a source lists it, before numbering."""

    timestamp: float
    color_path: Path
    depth_path: Path | None = None
    depth_timestamp: float | None = None


def number_frames(raw: list[RawFrame], stride: int) -> list[FrameRef]:
    """Index frames 0..n-1 and mark every ``stride``-th one (from the first) for labeling."""
    return [FrameRef(i, f.timestamp, f.color_path, f.depth_path, f.depth_timestamp, i % stride == 0)
            for i, f in enumerate(raw)]


def check_increasing(timestamps: list[float], where: Path, names: list[str] | None = None) -> None:
    """Raise InputError at the first timestamp that does not come after the previous one."""
    for i in range(1, len(timestamps)):
        if timestamps[i] <= timestamps[i - 1]:
            item = f" ({names[i]})" if names else ""
            raise InputError(where, f"timestamps are not increasing: entry {i + 1}{item} has {timestamps[i]:.6f} "
                             f"after {timestamps[i - 1]:.6f}")


def pinhole(values: tuple[float, float, float, float], width: int, height: int,
            distortion: tuple[float, ...] = ()) -> Intrinsics:
    fx, fy, cx, cy = values
    return Intrinsics(width, height, float(fx), float(fy), float(cx), float(cy), tuple(distortion))


def check_camera(k: Intrinsics, depth_scale: float, where: Path, origin: str) -> None:
    """InputError naming ``where`` when the camera from ``origin`` (a file, a recording) cannot be used."""
    problems = _focal_problems(k.fx, k.fy, origin)
    if k.width <= 0 or k.height <= 0:
        problems.append(f"{origin} gives the image size {k.width}x{k.height}")
    if not depth_scale > 0:
        problems.append(f"{origin} gives the depth scale {depth_scale:g}; it must be positive")
    if problems:
        raise InputError(where, "; ".join(problems))


def _focal_problems(fx: float, fy: float, origin: str) -> list[str]:
    return [f"{origin} gives {name} = {value:g}; focal lengths must be positive"
            for name, value in (("fx", fx), ("fy", fy)) if not value > 0]


def guessed_intrinsics(width: int, height: int) -> Intrinsics:
    """A pinhole guess (about 62 degrees horizontal field of view) for colour-only sources without a calibration."""
    return Intrinsics(width, height, 0.83 * width, 0.83 * width, (width - 1) / 2, (height - 1) / 2)


def image_size(path: Path, depth: bool = False) -> tuple[int, int]:
    """``(width, height)`` of a decoded colour or depth image; InputError names the file if it fails."""
    image = read_depth(path) if depth else read_color(path)
    return image.shape[1], image.shape[0]


def validate_run(run: Run, progress: Progress = silent) -> None:
    """Check a run cheaply before it is stored.

    Every file must exist and be non-empty; PNG and JPEG files must end with
    their end marker (this catches truncated copies without decoding), and PNG
    headers give each image's size, so colour, depth and camera sizes are
    compared on every PNG frame. The first and last frames are decoded fully.
    A frame in between that is corrupt in another way fails with a clear
    InputError when it is decoded (``Run.load``).
    """
    total = len(run.frames)
    for done, frame in enumerate(run.frames):
        color = frame.color_path, inspect_file(frame.color_path, "colour")
        depth = (frame.depth_path, inspect_file(frame.depth_path, "depth")) if frame.depth_path else None
        _check_sizes(run.intrinsics, color, depth)
        if done % 500 == 0:
            progress(done, total, "checking files")
    check_camera(run.intrinsics, run.depth_scale, Path(run.source), "the source")
    for frame in (run.frames[0], run.frames[-1]):
        _check_sizes(run.intrinsics, (frame.color_path, image_size(frame.color_path)),
                     (frame.depth_path, image_size(frame.depth_path, depth=True)) if frame.depth_path else None)
    progress(total, total, "checking files")


def _check_sizes(k: Intrinsics, color: tuple[Path, tuple[int, int] | None],
                 depth: tuple[Path, tuple[int, int] | None] | None) -> None:
    """Compare ``(path, (width, height) or None if unknown)`` of colour and depth with the camera."""
    color_path, color_size = color
    if color_size is not None and color_size != (k.width, k.height):
        raise InputError(color_path, f"colour image is {color_size[0]}x{color_size[1]} but the camera is "
                         f"{k.width}x{k.height}")
    if depth is not None and depth[1] is not None and depth[1] != (k.width, k.height):
        raise InputError(depth[0], f"depth image is {depth[1][0]}x{depth[1][1]} but colour {color_path.name} "
                         f"is {k.width}x{k.height}")


def inspect_file(path: Path, kind: str) -> tuple[int, int] | None:
    """``(width, height)`` from a PNG header (None for other formats), without decoding.

    Raises InputError when ``path`` is missing, empty, or a PNG/JPEG without its end marker.
    """
    try:
        size = os.path.getsize(path)
    except OSError:
        raise InputError(path, f"{kind} image is missing") from None
    if size == 0:
        raise InputError(path, f"{kind} image is empty")
    suffix = path.suffix.lower()
    marker = _PNG_END if suffix == ".png" else _JPEG_END if suffix in (".jpg", ".jpeg") else None
    if marker is None:
        return None
    with open(path, "rb") as f:
        head = f.read(24)
        f.seek(max(0, size - 64))
        tail = f.read()
    if marker not in tail:
        raise InputError(path, f"{kind} image is truncated (no {suffix[1:].upper()} end marker)")
    if head[:8] == _PNG_SIGNATURE and head[12:16] == b"IHDR":
        return struct.unpack(">II", head[16:24])
    return None


def natural_key(path: Path) -> tuple:
    """Sort key that orders ``frame2`` before ``frame10``."""
    return tuple(int(part) if part.isdigit() else part for part in re.split(r"(\d+)", path.stem))
