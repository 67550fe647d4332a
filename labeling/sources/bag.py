"""Intel RealSense ``.bag`` recordings through ``open3d.t.io.RSBagReader``.

The reader yields colour/depth pairs with depth aligned to colour; intrinsics
and depth scale come from the bag's metadata (``--intrinsics`` and
``--depth-scale`` override them). Frames are decoded once into
``color/NNNNNN.png`` and ``depth/NNNNNN.png`` (16-bit). The conversion works on
any object with RSBagReader's interface (``open``, ``metadata``, ``is_eof``,
``next_frame``, ``get_timestamp``, ``close``), which is how it is tested
without a real recording.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from labeling.atomic import write_image
from labeling.errors import InputError
from labeling.progress import Progress, silent
from labeling.run import Intrinsics, Run
from labeling.sources.common import ImportOptions, RawFrame, check_increasing, number_frames, pinhole


def detect(path: Path) -> bool:
    return path.is_file() and path.suffix.lower() == ".bag"


def make_reader():
    """A fresh Open3D RealSense bag reader."""
    import open3d as o3d

    return o3d.t.io.RSBagReader()


def extract(path: Path, options: ImportOptions, folder: Path, progress: Progress = silent) -> Run:
    """Decode every frame pair of ``path`` into ``folder`` and return the run."""
    reader = make_reader()
    if not reader.open(str(path)):
        raise InputError(path, "cannot be read as a RealSense .bag (not a bag, truncated, or without "
                         "colour and depth streams)")
    try:
        meta = reader.metadata
        intrinsics = _intrinsics(path, meta, options)
        depth_scale = options.depth_scale or float(meta.depth_scale)
        if depth_scale <= 0:
            raise InputError(path, "bag metadata has no depth scale; pass --depth-scale")
        bgr = str(meta.color_format).upper().startswith("BGR")
        raw = _write_frames(path, reader, intrinsics, bgr, folder, _expected_frames(meta), progress)
    finally:
        reader.close()
    if not raw:
        raise InputError(path, "holds no colour/depth frame pairs")
    check_increasing([f.timestamp for f in raw], path, [f.color_path.name for f in raw])
    return Run(name=path.stem, intrinsics=intrinsics, depth_scale=depth_scale,
               frames=number_frames(raw, options.stride), source=str(path), source_format="bag",
               meta={"device": str(meta.device_name), "serial": str(meta.serial_number), "fps": float(meta.fps)})


def _intrinsics(path: Path, meta, options: ImportOptions) -> Intrinsics:
    width, height = int(meta.width), int(meta.height)
    if width <= 0 or height <= 0:
        raise InputError(path, f"bag metadata gives an invalid image size {width}x{height}")
    if options.intrinsics is not None:
        return pinhole(options.intrinsics, width, height)
    k = np.asarray(meta.intrinsics.intrinsic_matrix, dtype=float)
    return pinhole((k[0, 0], k[1, 1], k[0, 2], k[1, 2]), width, height)


def _expected_frames(meta) -> int:
    return max(int(round(float(meta.stream_length_usec) * 1e-6 * float(meta.fps))), 0)


def _write_frames(path: Path, reader, intrinsics: Intrinsics, bgr: bool, folder: Path, total: int,
                  progress: Progress) -> list[RawFrame]:
    import cv2

    color_dir, depth_dir = folder / "color", folder / "depth"
    color_dir.mkdir()
    depth_dir.mkdir()
    raw: list[RawFrame] = []
    size = (intrinsics.height, intrinsics.width)
    while not reader.is_eof():
        frame = reader.next_frame()
        if frame.is_empty():
            break
        timestamp = reader.get_timestamp() * 1e-6
        color, depth = np.asarray(frame.color), np.asarray(frame.depth)
        depth = depth[..., 0] if depth.ndim == 3 else depth
        if color.shape != (*size, 3) or color.dtype != np.uint8:
            raise InputError(path, f"frame {len(raw)}: colour is {color.dtype} {color.shape}, "
                             f"expected uint8 {(*size, 3)}")
        if depth.shape != size or depth.dtype != np.uint16:
            raise InputError(path, f"frame {len(raw)}: depth is {depth.dtype} {depth.shape}, expected uint16 {size} "
                             "(aligned to colour)")
        name = f"{len(raw):06d}.png"
        write_image(color_dir / name, color if bgr else cv2.cvtColor(color, cv2.COLOR_RGB2BGR))
        write_image(depth_dir / name, depth)
        raw.append(RawFrame(timestamp, color_dir / name, depth_dir / name, timestamp))
        progress(len(raw), max(total, len(raw)), "extracting .bag frames")
    return raw
