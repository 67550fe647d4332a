"""COCO instances export: ``images/<run>/<file>`` plus one instances JSON per fold and role.

Files: ``fold<i>_train.json``, ``fold<i>_val.json`` and ``test.json`` for a
split, ``annotations.json`` without one. Image ``file_name`` is relative to the
export folder; images are hard-linked there (copied across file systems), so
the export is self-contained. Every annotation is one mask as compressed RLE;
``area`` and ``bbox`` come from the RLE without decoding it. Category ids are
the class indices of the semantic export (position in the class table + 1).
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

from labeling import masks
from labeling.atomic import write_text
from labeling.compositing import class_indices
from labeling.errors import BarnlabError
from labeling.export.folder import place_file
from labeling.export.training_set import ExportFrame, ExportPart, ExportSet
from labeling.progress import Progress, silent


def part_file(part: ExportPart) -> str:
    if part.role in ("all", "test"):
        return "annotations.json" if part.role == "all" else "test.json"
    return f"fold{part.fold}_{part.role}.json"


def image_names(frames: list[ExportFrame]) -> list[str]:
    """``images/<run>/<colour file name>``; a run whose file names repeat gets ``<index>_`` prefixes."""
    repeats = Counter((f.run, f.color_path.name) for f in frames)
    clashing = {run for (run, _), n in repeats.items() if n > 1}
    return [f"images/{f.run}/{f.index:06d}_{f.color_path.name}" if f.run in clashing
            else f"images/{f.run}/{f.color_path.name}" for f in frames]


def write(export: ExportSet, folder: Path, progress: Progress = silent) -> dict:
    """Write the COCO export into ``folder``; returns counts for the manifest."""
    names = image_names(export.frames)
    total = len(export.frames) + len(export.parts)
    for done, (frame, name) in enumerate(zip(export.frames, names)):
        progress(done, total, "images")
        place_file(frame.color_path, folder / name)
    images, annotations = _entries(export, names)
    categories = [{"id": i, "name": c.name, "supercategory": "", "color": c.color, "priority": c.priority}
                  for c, i in zip(export.classes, class_indices(export.classes).values())]
    counts = {}
    for done, part in enumerate(export.parts, start=len(export.frames)):
        progress(done, total, "json")
        keys = [(f.run, f.index) for f in part.frames]
        part_annotations = [a for key in keys for a in annotations[key]]
        head = json.dumps({"info": {"description": "barnlab export", "split": export.split_name,
                                    "fold": part.fold, "role": part.role},
                           "licenses": [], "categories": categories}, separators=(",", ":"))
        # Entries are serialised once and shared: a frame is in the train or val file of every fold.
        text = (f'{head[:-1]},"images":[{",".join(images[key] for key in keys)}],'
                f'"annotations":[{",".join(part_annotations)}]}}')
        write_text(folder / part_file(part), text)
        counts[part_file(part)] = {"images": len(keys), "annotations": len(part_annotations)}
    progress(total, total, "json")
    return counts


def _entries(export: ExportSet, names: list[str]) -> tuple[dict, dict]:
    """JSON text of the COCO image and annotation entries per ``(run, frame_index)``.

    Area and bbox are computed on the RLE, without decoding the mask.
    """
    category = class_indices(export.classes)
    images, annotations = {}, {}
    for image_id, (frame, name) in enumerate(zip(export.frames, names), start=1):
        key = (frame.run, frame.index)
        images[key] = _json({"id": image_id, "file_name": name, "width": frame.width, "height": frame.height,
                             "run": frame.run, "frame_index": frame.index, "timestamp": frame.timestamp})
        annotations[key] = []
        for a in frame.annotations:
            if list(a.rle["size"]) != [frame.height, frame.width]:
                raise BarnlabError(f"annotation {a.id} of run {a.run!r} frame {a.frame_index} is "
                                   f"{a.rle['size'][1]}x{a.rle['size'][0]}, the frame {frame.width}x{frame.height}")
            rle = a.rle if isinstance(a.rle["counts"], str) else masks.normalized(a.rle)
            annotations[key].append(_json({
                "id": a.id, "image_id": image_id, "category_id": category[a.class_name],
                "segmentation": {"size": list(rle["size"]), "counts": rle["counts"]},
                "area": masks.area(rle), "bbox": masks.bbox(rle), "iscrowd": 0, "source": a.source,
                **({"author": a.author} if a.author else {})}))
    return images, annotations


def _json(entry: dict) -> str:
    return json.dumps(entry, separators=(",", ":"))
