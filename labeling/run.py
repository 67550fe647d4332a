"""Runs: ordered RGB-D frames of one recording, with intrinsics and depth scale."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from labeling.errors import BarnlabError, InputError


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole camera; ``distortion`` holds OpenCV coefficients (k1, k2, p1, p2, k3) or is empty."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...] = ()

    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


class _DepthStamped:
    """``depth_stamp``: the depth image's timestamp (poses come from depth), else the colour one."""

    timestamp: float
    depth_timestamp: float | None

    @property
    def depth_stamp(self) -> float:
        return self.depth_timestamp if self.depth_timestamp is not None else self.timestamp


@dataclass(frozen=True)
class FrameRef(_DepthStamped):
    """Where one frame's images live; ``index`` is its position in the run (0-based)."""

    index: int
    timestamp: float
    color_path: Path
    depth_path: Path | None = None
    depth_timestamp: float | None = None
    labeling: bool = True


@dataclass
class Frame(_DepthStamped):
    """One decoded frame: H×W×3 uint8 RGB colour, H×W uint16 depth (or None)."""

    index: int
    timestamp: float
    color: np.ndarray
    depth: np.ndarray | None
    depth_timestamp: float | None = None


@dataclass
class Run:
    """An ordered recording. ``frames`` holds every frame; ``labeling`` ones are shown for labeling."""

    name: str
    intrinsics: Intrinsics
    depth_scale: float
    frames: list[FrameRef]
    groundtruth: Path | None = None
    source: str = ""
    source_format: str = ""
    meta: dict = field(default_factory=dict)

    @property
    def has_depth(self) -> bool:
        return any(f.depth_path is not None for f in self.frames)

    def labeling_frames(self) -> list[FrameRef]:
        return [f for f in self.frames if f.labeling]

    def check_index(self, index: int) -> None:
        """Raise BarnlabError unless ``index`` names a frame of this run."""
        if not 0 <= index < len(self.frames):
            raise BarnlabError(f"run {self.name!r} has no frame {index} (frames 0-{len(self.frames) - 1})")

    def load(self, index: int) -> Frame:
        """Decode frame ``index`` (colour as RGB, depth as stored uint16)."""
        ref = self.frames[index]
        color = read_color(ref.color_path)
        depth = read_depth(ref.depth_path) if ref.depth_path is not None else None
        if depth is not None and depth.shape != color.shape[:2]:
            raise InputError(ref.depth_path, f"depth is {depth.shape[1]}x{depth.shape[0]} but colour "
                             f"{ref.color_path.name} is {color.shape[1]}x{color.shape[0]}")
        return Frame(ref.index, ref.timestamp, color, depth, ref.depth_timestamp)


def read_color(path: Path) -> np.ndarray:
    """Read an 8-bit colour image as H×W×3 RGB, or raise InputError naming the file."""
    import cv2

    if not Path(path).is_file():
        raise InputError(path, "colour image is missing")
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise InputError(path, "colour image cannot be decoded (truncated or not an image)")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def read_depth(path: Path) -> np.ndarray:
    """Read a 16-bit depth PNG as H×W uint16, or raise InputError naming the file."""
    import cv2

    if not Path(path).is_file():
        raise InputError(path, "depth image is missing")
    depth = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if depth is None:
        raise InputError(path, "depth image cannot be decoded (truncated or not an image)")
    if depth.ndim != 2 or depth.dtype != np.uint16:
        raise InputError(path, f"depth must be a single-channel 16-bit image, got {depth.dtype} "
                         f"with {1 if depth.ndim == 2 else depth.shape[2]} channels")
    return depth
