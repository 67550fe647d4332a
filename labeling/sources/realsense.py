"""RealSense SDK recordings (``.bag`` rosbag 1, ``.db3`` ROS 2) through pyrealsense2.

Every recorded colour frame is kept with its own timestamp; its depth frame (the
nearest within half a colour frame period) is aligned to colour by ``rs.align``
and keeps its own timestamp too. Intrinsics and distortion come from the colour
stream profile, the depth scale from the depth sensor's depth units
(``--intrinsics`` and ``--depth-scale`` override them). Left out, and counted in
the run's ``meta["dropped"]``: colour frames with no depth frame near them (in a
recording with depth), depth frames no colour frame takes, and every other
stream (infrared, IMU). ``--start``/``--duration`` (seconds from the first colour
frame) import part of a recording. Frames are written one at a time to
``color/NNNNNN.png`` and ``depth/NNNNNN.png`` (16-bit) as they are played.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from labeling.atomic import write_image
from labeling.errors import InputError
from labeling.progress import Progress, silent
from labeling.run import Intrinsics, Run
from labeling.sources.common import ImportOptions, RawFrame, check_camera, check_increasing, number_frames, pinhole
from labeling.sources.realsense_playback import Playback, Recording, format_name

SUFFIXES = (".bag", ".db3")
DEFAULT_DEPTH_SCALE = 1000.0


def detect(path: Path) -> bool:
    return path.is_file() and path.suffix.lower() in SUFFIXES


def describe(path: Path) -> Recording:
    """Device, serial, streams and recorded duration of the recording at ``path``."""
    with Playback(path) as playback:
        return playback.recording()


def extract(path: Path, options: ImportOptions, folder: Path, progress: Progress = silent) -> Run:
    """Play ``path`` once and write its frames into ``folder``; return the run."""
    with Playback(path) as playback:
        recording = playback.recording()
        intrinsics, distortion_note = _intrinsics(playback, options)
        units = playback.depth_units()
        depth_scale = options.depth_scale or (1.0 / units if units else DEFAULT_DEPTH_SCALE)
        check_camera(intrinsics, depth_scale, path, "recording")
        raw, dropped = _write_frames(path, playback, options, folder, recording, progress)
    if not raw:
        window = f" between {options.start:g} s and {options.start + options.duration:g} s" \
            if options.duration is not None else f" after {options.start:g} s" if options.start else ""
        raise InputError(path, f"holds no colour frames{window} (recorded: {recording.duration:.1f} s)")
    check_increasing([f.timestamp for f in raw], path, [f.color_path.name for f in raw])
    meta = {"device": recording.device, "serial": recording.serial, "streams": list(recording.streams),
            "recorded_seconds": recording.duration, "depth_units": units, "dropped": dropped}
    if distortion_note:
        meta["distortion"] = distortion_note
    return Run(name=path.stem, intrinsics=intrinsics, depth_scale=depth_scale,
               frames=number_frames(raw, options.stride), source=str(path), source_format="realsense", meta=meta)


def notes(meta: dict) -> str:
    """The recording's device and streams, and what the import left out, from a run's ``meta``."""
    dropped = meta.get("dropped", {})
    left_out = [f"{dropped.get(key, 0)} {text}" for key, text in
                (("color_without_depth", "colour frames without depth"),
                 ("depth_without_color", "depth frames without colour")) if dropped.get(key)]
    others = [s for s in meta.get("streams", []) if not s.startswith(("color ", "depth "))]
    if others:
        left_out.append("streams " + ", ".join(others))
    return (f"{meta.get('device', 'unknown device')} #{meta.get('serial', '?')}: "
            f"{', '.join(meta.get('streams', []))}; {meta.get('recorded_seconds', 0.0):.1f} s recorded; "
            f"left out: {'; '.join(left_out) or 'nothing'}")


def _intrinsics(playback: Playback, options: ImportOptions) -> tuple[Intrinsics, str | None]:
    """The colour profile's pinhole model and, when its distortion is not OpenCV's, a note that it is left out."""
    rs = playback.rs
    k = playback.color[1].get_intrinsics()
    if options.intrinsics is not None:
        return pinhole(options.intrinsics, k.width, k.height), None
    values = (k.fx, k.fy, k.ppx, k.ppy)
    coeffs = tuple(float(c) for c in k.coeffs) if any(k.coeffs) else ()
    if coeffs and k.model != rs.distortion.brown_conrady:  # OpenCV's model is the SDK's Brown-Conrady
        return pinhole(values, k.width, k.height), f"{k.model} {list(coeffs)} not applied"
    return pinhole(values, k.width, k.height, coeffs), None


def _write_frames(path: Path, playback: Playback, options: ImportOptions, folder: Path, recording: Recording,
                  progress: Progress) -> tuple[list[RawFrame], dict[str, int]]:
    import cv2

    rgb = format_name(playback.color[1])
    conversions = _conversions()
    if rgb not in conversions:
        raise InputError(path, f"colour stream format {rgb} is not supported (use rgb8, bgr8, rgba8, bgra8 or yuyv)")
    convert = conversions[rgb]
    color_dir = folder / "color"
    color_dir.mkdir()
    depth_dir = None
    if playback.depth is not None:
        depth_dir = folder / "depth"
        depth_dir.mkdir()
    seconds = options.duration if options.duration is not None else max(recording.duration - options.start, 0.0)
    expected = max(int(round(seconds * playback.color[1].fps())), 1)
    raw: list[RawFrame] = []
    dropped = {"color_without_depth": 0, "depth_without_color": 0}
    first, began = None, time.monotonic()
    for pair in playback.pairs():
        stamp = pair.color.get_timestamp()
        first = stamp if first is None else first
        offset = (stamp - first) / 1000.0
        if offset < options.start:
            continue
        if options.duration is not None and offset > options.start + options.duration:
            break
        if depth_dir is not None and pair.depth is None:
            dropped["color_without_depth"] += 1
            continue
        name = f"{len(raw):06d}.png"
        if depth_dir is None:
            color, depth = np.asanyarray(pair.color.get_data()), None
        else:
            color, depth = playback.aligned(pair)
            write_image(depth_dir / name, depth)
        write_image(color_dir / name, color if convert is None else cv2.cvtColor(color, convert))
        raw.append(RawFrame(stamp / 1000.0, color_dir / name, depth_dir / name if depth is not None else None,
                            pair.depth.get_timestamp() / 1000.0 if depth is not None else None))
        rate = len(raw) / max(time.monotonic() - began, 1e-6)
        progress(len(raw), max(expected, len(raw)), f"extracting RealSense frames, {rate:.1f} frames/s")
    dropped["depth_without_color"] = playback.pairing.unpaired_depth
    return raw, dropped


def _conversions() -> dict[str, int | None]:
    """OpenCV's conversion from each supported colour format to BGR (None: already BGR)."""
    import cv2

    return {"rgb8": cv2.COLOR_RGB2BGR, "bgr8": None, "rgba8": cv2.COLOR_RGBA2BGR, "bgra8": cv2.COLOR_BGRA2BGR,
            "yuyv": cv2.COLOR_YUV2BGR_YUYV}
