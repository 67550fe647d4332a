"""Image folders: ``color/`` (or ``rgb/``, ``images/``) with an optional ``depth/`` of matching file stems,
or colour images directly in the folder.

Intrinsics and depth scale come from the options, else ``camera.json``
(``width, height, fx, fy, cx, cy, depth_scale``), else depth scale 1000. A run
with depth needs intrinsics; a colour-only run without them gets a guess
(``meta["intrinsics"] == "guessed"``), enough for labeling.

Timestamps, first rule that applies: ``timestamps.txt`` (one ``timestamp`` or
``timestamp filename`` line per colour image, ``#`` comments allowed); file
stems that are decimal numbers such as ``1305031229.528748`` (seconds); else
frame position / fps (``--fps``, default 15). Depth shares its colour frame's
timestamp (folder pairs are already aligned).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from labeling.errors import InputError
from labeling.progress import Progress, silent
from labeling.run import Run
from labeling.sources.common import (COLOR_SUFFIXES, DEPTH_SUFFIXES, ImportOptions, RawFrame, check_increasing,
                                     guessed_intrinsics, image_size, natural_key, number_frames, pinhole)

COLOR_FOLDERS = ("color", "rgb", "images")
DEPTH_FOLDER = "depth"
DEPTH_SCALE = 1000.0
FPS = 15.0
CAMERA_KEYS = ("width", "height", "fx", "fy", "cx", "cy")
_DECIMAL = re.compile(r"^\d+\.\d+$")


def detect(folder: Path) -> bool:
    return folder.is_dir() and (_color_folder(folder) is not None or bool(_images(folder, COLOR_SUFFIXES)))


def read(folder: Path, options: ImportOptions, progress: Progress = silent) -> Run:
    """The run of an image folder; frames are referenced in place."""
    color_dir = _color_folder(folder) or folder
    colors = _images(color_dir, COLOR_SUFFIXES)
    if not colors:
        raise InputError(color_dir, f"holds no colour images ({', '.join(COLOR_SUFFIXES)})")
    depth_dir = folder / DEPTH_FOLDER
    depths = _depth_partners(colors, depth_dir) if depth_dir.is_dir() else None
    timestamps, timing = _timestamps(folder, colors, options.fps)
    check_increasing(timestamps, folder / "timestamps.txt" if timing == "timestamps.txt" else color_dir,
                     [p.name for p in colors])
    raw = [RawFrame(t, c, d, t if d else None)
           for t, c, d in zip(timestamps, colors, depths or [None] * len(colors))]
    camera = _camera_json(folder)
    width, height = image_size(colors[0])
    values = options.intrinsics or (tuple(camera[k] for k in CAMERA_KEYS[2:]) if camera else None)
    if values is not None:
        intrinsics, source = pinhole(values, width, height), "explicit" if options.intrinsics else "camera.json"
    elif depths is None:
        intrinsics, source = guessed_intrinsics(width, height), "guessed"
    else:
        raise InputError(folder / "camera.json", "is missing: an RGB-D folder needs intrinsics from camera.json "
                         "(width, height, fx, fy, cx, cy, depth_scale) or given as fx, fy, cx, cy",
                         setting="intrinsics")
    if camera and (camera["width"], camera["height"]) != (width, height):
        raise InputError(folder / "camera.json", f"says {camera['width']}x{camera['height']} but "
                         f"{colors[0].name} is {width}x{height}")
    depth_scale = options.depth_scale or (camera or {}).get("depth_scale") or DEPTH_SCALE
    return Run(name=folder.name, intrinsics=intrinsics, depth_scale=float(depth_scale),
               frames=number_frames(raw, options.stride), source=str(folder), source_format="folders",
               meta={"intrinsics": source, "timestamps": timing})


def _color_folder(folder: Path) -> Path | None:
    return next((folder / n for n in COLOR_FOLDERS if (folder / n).is_dir()), None)


def _images(folder: Path, suffixes: tuple[str, ...]) -> list[Path]:
    return sorted((p for p in folder.iterdir() if p.suffix.lower() in suffixes and p.is_file()), key=natural_key)


def _depth_partners(colors: list[Path], depth_dir: Path) -> list[Path]:
    by_stem = {p.stem: p for p in _images(depth_dir, DEPTH_SUFFIXES)}
    missing = [c for c in colors if c.stem not in by_stem]
    if missing:
        raise InputError(depth_dir / f"{missing[0].stem}.png", f"depth image is missing for colour "
                         f"{missing[0].name} ({len(missing)} of {len(colors)} colour images have no depth)")
    return [by_stem[c.stem] for c in colors]


def _timestamps(folder: Path, colors: list[Path], fps: float | None) -> tuple[list[float], str]:
    listing = folder / "timestamps.txt"
    if listing.is_file():
        return _listed_timestamps(listing, colors), "timestamps.txt"
    if all(_DECIMAL.match(p.stem) for p in colors):
        return [float(p.stem) for p in colors], "file names"
    rate = fps or FPS  # ImportOptions.check refused a rate that is not positive
    return [i / rate for i in range(len(colors))], f"index / {rate:g} fps"


def _listed_timestamps(listing: Path, colors: list[Path]) -> list[float]:
    rows = [line.split() for line in listing.read_text(errors="replace").splitlines()
            if line.strip() and not line.lstrip().startswith("#")]
    if len(rows) != len(colors):
        raise InputError(listing, f"lists {len(rows)} timestamps for {len(colors)} colour images")
    try:
        if not all(len(r) > 1 for r in rows):
            return [float(r[0]) for r in rows]
        times = {Path(r[1]).stem: float(r[0]) for r in rows}
    except ValueError as exc:
        raise InputError(listing, f"holds a line that is not 'timestamp [filename]' ({exc})") from None
    missing = [c.name for c in colors if c.stem not in times]
    if missing:
        raise InputError(listing, f"has no timestamp for {missing[0]}")
    return [times[c.stem] for c in colors]


def _camera_json(folder: Path) -> dict | None:
    path = folder / "camera.json"
    if not path.is_file():
        return None
    try:
        camera = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(path, f"is not valid JSON ({exc})") from None
    if not isinstance(camera, dict):
        raise InputError(path, "must hold a JSON object with width, height, fx, fy, cx, cy, depth_scale")
    missing = [k for k in CAMERA_KEYS if not isinstance(camera.get(k), (int, float))]
    if not isinstance(camera.get("depth_scale", DEPTH_SCALE), (int, float)):
        missing.append("depth_scale")
    if missing:
        raise InputError(path, f"lacks a number for {', '.join(missing)}")
    bad = [f"{key} = {camera[key]:g}" for key in (*CAMERA_KEYS[:4], "depth_scale")
           if key in camera and not camera[key] > 0]
    if bad:
        raise InputError(path, f"gives {', '.join(bad)}; width, height, fx, fy and depth_scale must be positive")
    return camera
