"""``export(project, out, format)``: a COCO or semantic training set, written atomically with a manifest.

``manifest.json`` holds ``"tool": "barnlab-export"``, the format, the split's
name, parameters and seed, the class table, counts, for the semantic format the
path mode of its image lists (and their root), and ``content_hash``: sha256 over
every other file of the export (see :func:`labeling.export.folder.content_hash`).
Where an export may be written is :func:`labeling.export.guard.check_target`'s call.

The package: ``training_set`` collects what goes in, ``coco`` and ``semantic``
write the two formats, ``folder`` the manifest and content hash, ``guard`` where
an export may go, ``lists`` and ``paths`` the semantic image lists and their path modes.
"""

from __future__ import annotations

import time
from collections import Counter
from pathlib import Path

from labeling.export import coco, semantic
from labeling.atomic import atomic_folder
from labeling.compositing import class_table
from labeling.errors import BarnlabError
from labeling.export.folder import FORMAT_NAMES, write_manifest
from labeling.export.guard import check_target, protected_paths
from labeling.export.lists import PATH_MODES
from labeling.export.training_set import collect
from labeling.progress import Progress, silent

FORMATS = dict(zip(FORMAT_NAMES, (coco, semantic)))


def export(project, out_dir: str | Path, format: str = "coco", split: str | None = None, force: bool = False,
           progress: Progress = silent, paths: str | None = None) -> dict:
    """Export the annotated frames (of ``split``, if given) to ``out_dir``; returns the manifest.

    ``paths`` (semantic format only): ``absolute`` (default) lists every image
    under the export's resolved folder, ``relative`` relative to it. Nothing is
    left behind on error or cancellation (``progress`` raising
    :class:`labeling.errors.Cancelled`); an existing non-empty ``out_dir`` is
    replaced only with ``force`` and only if it is an earlier export.
    """
    if format not in FORMATS:
        raise BarnlabError(f"unknown export format {format!r}; use one of {', '.join(FORMATS)}")
    if paths is not None and format != "semantic":
        raise BarnlabError(f"path mode applies to the semantic format only, not to {format}", setting="path mode")
    if paths is not None and paths not in PATH_MODES:
        raise BarnlabError(f"unknown path mode {paths!r}; use one of {', '.join(PATH_MODES)}")
    out = check_target(out_dir, protected_paths(project), force, progress)
    progress(0, 1, "reading project")
    export_set = collect(project, split)
    if not export_set.frames:
        raise BarnlabError(f"{project.label}: nothing to export, no frame has an annotation")
    root = out if format == "semantic" and paths != "relative" else None
    options = {"root": root} if format == "semantic" else {}
    lists = {"paths": "absolute" if root else "relative", "root": root.as_posix() if root else None} if options else {}
    with atomic_folder(out) as folder:
        files = FORMATS[format].write(export_set, folder, progress, **options)
        per_class = Counter(a.class_name for f in export_set.frames for a in f.annotations)
        params = export_set.split_params
        manifest = write_manifest(folder, {
            "format": format, "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "project": project.public_location, **lists,
            "split": export_set.split_name, "split_params": params, "seed": params["seed"] if params else None,
            "classes": class_table(export_set.classes),
            "counts": {"frames": len(export_set.frames), "annotations": dict(per_class), "files": files,
                       "annotated_frames_not_in_split": export_set.not_in_split},
        }, progress)
    return manifest
