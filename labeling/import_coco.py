"""Import instance masks from a COCO JSON written by another tool (CVAT, Label Studio, barnlab itself).

Segmentations may be RLE with uncompressed counts (CVAT), compressed RLE, or
polygons. Images are matched to project frames by the file name of the colour
image: the basename of ``file_name``, looked up in the run the image names (a
``run`` field, a folder of its path, or a ``<run>_`` prefix of the basename)
or in every run (``run`` restricts it to one). Categories are matched to
classes by name. Whatever cannot be matched is counted and reported, never
dropped silently; everything matched is inserted in one transaction with
source ``imported``.

A file that is not what it claims is refused whole, naming the entry: missing
or duplicate image and category ids, and segmentations that do not describe
their frame (see :mod:`labeling.mask_check`); with ``skip_invalid`` such
segmentations are skipped and listed in the report instead.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path, PurePosixPath

from labeling.errors import InputError
from labeling.mask_check import MaskError, checked_mask, polygon_mask
from labeling.progress import Progress, silent


@dataclass
class ImportReport:
    """``skipped`` counts annotations left out per reason; ``unmatched_images`` names images with no frame."""

    imported: int = 0
    per_class: dict[str, int] = field(default_factory=dict)
    matched_images: int = 0
    unmatched_images: list[str] = field(default_factory=list)
    ambiguous_images: list[str] = field(default_factory=list)
    unknown_categories: dict[str, int] = field(default_factory=dict)
    skipped: dict[str, int] = field(default_factory=dict)
    invalid: list[str] = field(default_factory=list)  # with skip_invalid: each skipped segmentation and why

    def to_dict(self) -> dict:
        return asdict(self)


def import_coco(project, json_path: str | Path, run: str | None = None, progress: Progress = silent,
                skip_invalid: bool = False) -> ImportReport:
    """Add the annotations of ``json_path`` to ``project``; see the module docstring for the rules."""
    json_path = Path(json_path)
    coco = _load(json_path)
    runs = [project.run_info(run).name] if run else [r.name for r in project.runs()]
    frames = _frames_by_name(project, runs)
    classes = {c.name: c.name for c in project.classes()}
    classes.update({name.lower(): name for name in list(classes)})
    categories = {c["id"]: str(c.get("name", c["id"])) for c in coco["categories"]}
    report = ImportReport()
    matched = {}
    for image in coco["images"]:
        found = _match(image, frames, restricted=run is not None)
        if len(found) == 1:
            matched[image["id"]] = (image, found[0])
        else:
            (report.ambiguous_images if found else report.unmatched_images).append(str(image.get("file_name")))
    report.matched_images = len(matched)
    existing = {(a.run, a.frame_index, a.class_name, json.dumps(a.rle["counts"])) for a in project.iter_annotations()}
    skipped, unknown, items = Counter(), Counter(), []
    for done, ann in enumerate(coco["annotations"]):
        progress(done, len(coco["annotations"]), "annotations")
        name = categories.get(ann.get("category_id"), f"id {ann.get('category_id')}")
        cls = classes.get(name, classes.get(name.lower()))
        if cls is None:
            unknown[name] += 1
            continue
        if ann.get("image_id") not in matched:
            skipped["image not matched"] += 1
            continue
        image, (frame_run, index, width, height) = matched[ann["image_id"]]
        if (image.get("width", width), image.get("height", height)) != (width, height):
            skipped["image size differs from the frame"] += 1
            continue
        try:
            rle, area = _rle(ann.get("segmentation"), height, width)
        except MaskError as exc:
            where = f"annotation {ann.get('id', '#' + str(done))} (image {ann['image_id']})"
            if not skip_invalid:
                raise InputError(json_path, f"{where}: {exc}; nothing was imported "
                                            "(skip invalid segmentations to import the rest)") from None
            skipped["invalid segmentation"] += 1
            report.invalid.append(f"{where}: {exc}")
            continue
        if rle is None:
            skipped["no segmentation"] += 1
        elif area == 0:
            skipped["empty mask"] += 1
        elif (frame_run, index, cls, json.dumps(rle["counts"])) in existing:
            skipped["already in the project"] += 1
        else:
            existing.add((frame_run, index, cls, json.dumps(rle["counts"])))
            items.append((frame_run, index, cls, rle, "imported", {}))
    progress(len(coco["annotations"]), len(coco["annotations"]), "annotations")
    if items:
        project.add_annotations(items)
    report.imported = len(items)
    report.per_class = dict(Counter(item[2] for item in items))
    report.unknown_categories = dict(unknown)
    report.skipped = dict(skipped)
    return report


def _load(path: Path) -> dict:
    """The parsed file, its images, annotations and categories checked for shape and unique ids."""
    try:
        coco = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(path, "COCO file is missing") from None
    except IsADirectoryError:
        raise InputError(path, "is a folder, not a COCO JSON file") from None
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise InputError(path, f"is not a JSON file ({str(exc)[:200]})") from None
    if not isinstance(coco, dict) or not isinstance(coco.get("images"), list) \
            or not isinstance(coco.get("annotations"), list):
        raise InputError(path, "is not a COCO instances file (needs 'images' and 'annotations' lists)")
    coco.setdefault("categories", [])
    for key, needed in (("images", ("id", "file_name")), ("annotations", ("image_id", "category_id")),
                        ("categories", ("id",))):
        if not isinstance(coco[key], list):
            raise InputError(path, f"'{key}' is not a list")
        for i, entry in enumerate(coco[key]):
            if not isinstance(entry, dict):
                raise InputError(path, f"{key}[{i}] is not an object")
            for name in needed:
                if name not in entry:
                    raise InputError(path, f"{key}[{i}] has no '{name}'")
                if not isinstance(entry[name], (int, str)) or isinstance(entry[name], bool):
                    raise InputError(path, f"{key}[{i}] has '{name}' {str(entry[name])[:40]}, not a number or text")
    for key, what in (("images", "image"), ("categories", "category")):
        seen = Counter(entry["id"] for entry in coco[key])
        repeated = [str(i) for i, n in seen.items() if n > 1]
        if repeated:
            raise InputError(path, f"{what} id {', '.join(repeated[:5])} is given to more than one {what}, so "
                                   "its annotations cannot be placed; nothing was imported")
    return coco


def _frames_by_name(project, runs: list[str]) -> dict[str, dict]:
    """Per run: colour-image basename -> [(run, index, width, height)], and index -> the same tuple."""
    table = {}
    for name in runs:
        run = project.run(name)
        k = run.intrinsics
        by_name: dict[str, list] = {}
        by_index = {}
        for f in run.frames:
            entry = (name, f.index, k.width, k.height)
            by_name.setdefault(f.color_path.name, []).append(entry)
            by_index[f.index] = entry
        table[name] = {"names": by_name, "indices": by_index}
    return table


def _match(image: dict, frames: dict[str, dict], restricted: bool) -> list[tuple]:
    """Frames the image may be: one for a match, none or several otherwise."""
    parts = PurePosixPath(str(image.get("file_name", "")).replace("\\", "/")).parts
    if not parts:
        return []
    base = parts[-1]
    runs = list(frames)
    if not restricted:
        named = [r for r in [image.get("run"), *reversed(parts[:-1])] if r in frames]
        runs = named[:1] or runs
    found = [e for r in runs for e in frames[r]["names"].get(base, [])]
    if not found:
        found = [e for r in runs if base.startswith(f"{r}_") for e in frames[r]["names"].get(base[len(r) + 1:], [])]
    if not found and image.get("run") in runs and image.get("frame_index") in frames[image["run"]]["indices"]:
        found = [frames[image["run"]]["indices"][image["frame_index"]]]
    return found


def _rle(segmentation, height: int, width: int) -> tuple[dict | None, int]:
    """Polygons, uncompressed or compressed RLE -> checked compressed RLE and area; None when absent."""
    if not segmentation:
        return None, 0
    if isinstance(segmentation, dict):
        return checked_mask(segmentation, height, width)
    return polygon_mask(segmentation, height, width)
