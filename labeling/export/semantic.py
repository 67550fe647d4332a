"""Semantic segmentation export, the layout the DeepLabV3+ training code reads.

``runs/<run>/images/<frame>.png`` (colour; ``<frame>`` is the frame index,
six digits), ``runs/<run>/masks/<frame>.png`` (uint8 class indices composited
by class priority, 0 = background, as a palette PNG), ``folds/<i>/train.txt``
and ``folds/<i>/eval.txt`` listing image paths (absolute, under the export's
final folder, or relative to it: :mod:`labeling.export.lists`), ``test.txt``
(without a split: ``all.txt``) and ``classes.json``.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from labeling.atomic import write_bytes, write_image, write_json, write_text
from labeling.compositing import class_table, label_map, palette
from labeling.export.folder import place_file
from labeling.export.lists import list_line
from labeling.export.training_set import ExportFrame, ExportPart, ExportSet
from labeling.progress import Progress, silent
from labeling.run import read_color


def list_file(part: ExportPart) -> str:
    if part.role in ("all", "test"):
        return f"{part.role}.txt"
    return f"folds/{part.fold}/{'train' if part.role == 'train' else 'eval'}.txt"


def image_name(frame: ExportFrame) -> str:
    return f"runs/{frame.run}/images/{frame.index:06d}.png"


def mask_name(frame: ExportFrame) -> str:
    return f"runs/{frame.run}/masks/{frame.index:06d}.png"


def write(export: ExportSet, folder: Path, progress: Progress = silent, root: Path | None = None) -> dict:
    """Write the semantic export into ``folder``, listing images under ``root`` (None: relative); returns counts."""
    colours = palette(export.classes)[: len(export.classes) + 1].tobytes()
    for done, frame in enumerate(export.frames):
        progress(done, len(export.frames), "images and masks")
        _write_image(frame.color_path, folder / image_name(frame))
        labels = label_map(frame.annotations, export.classes, (frame.height, frame.width))
        write_palette_png(folder / mask_name(frame), labels, colours)
    progress(len(export.frames), len(export.frames), "images and masks")
    counts = {}
    for part in export.parts:
        lines = [list_line(image_name(f), root) + "\n" for f in part.frames]
        path = folder / list_file(part)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text(path, "".join(lines))
        counts[list_file(part)] = len(lines)
    table = [{"index": 0, "name": "background", "color": "#000000"}, *class_table(export.classes)]
    write_json(folder / "classes.json", table, indent=2)
    return counts


def _write_image(source: Path, target: Path) -> None:
    """Link a PNG colour image; re-encode any other format as PNG."""
    if source.suffix.lower() == ".png":
        place_file(source, target)
        return
    import cv2

    target.parent.mkdir(parents=True, exist_ok=True)
    write_image(target, cv2.cvtColor(read_color(source), cv2.COLOR_RGB2BGR))


def write_palette_png(path: Path, labels: np.ndarray, colours: bytes) -> None:
    """An indexed (palette) PNG whose pixel values are ``labels``; OpenCV cannot write these, Pillow can."""
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    image = Image.fromarray(labels)
    image.putpalette(colours)
    encoded = io.BytesIO()
    image.save(encoded, format="PNG", compress_level=1)  # masks are small at any level; level 1 is twice as fast
    write_bytes(path, encoded.getvalue())
