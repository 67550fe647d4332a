"""``rebase_export(out)``: rewrite a semantic export's image lists for where it lies now (after a move)."""

from __future__ import annotations

from pathlib import Path

from labeling.atomic import atomic_file, write_json, write_text
from labeling.errors import BarnlabError, InputError
from labeling.export.folder import MANIFEST, read_manifest
from labeling.export.lists import PATH_MODES, is_list, list_line, list_names


def rebase_export(out: str | Path, root: str | Path | None = None, paths: str | None = None) -> dict:
    """Rewrite the image lists of the semantic export ``out``; returns its updated manifest.

    ``paths`` is the new path mode (default: the one the manifest records);
    absolute lines start with ``root`` (default: ``out`` as it resolves now; give
    another to prepare an export for a machine that mounts it there). Every list
    is read and checked against the images in ``out`` before anything is
    written; then each list is replaced atomically and the manifest last, so an
    interrupted rewrite is completed by running it again. The content hash
    stays: lists are hashed in their relative form.
    """
    out = Path(out).expanduser().resolve()
    if not out.is_dir():
        raise InputError(out, "is not a folder")
    manifest = read_manifest(out)
    if manifest["format"] != "semantic":
        raise InputError(out, f"is a {manifest['format']} export; only semantic exports list image paths")
    mode = paths or manifest.get("paths", "relative")  # exports before path modes listed relative paths
    if mode not in PATH_MODES:
        raise BarnlabError(f"unknown path mode {mode!r}; use one of {', '.join(PATH_MODES)}")
    if root is not None and mode == "relative":
        raise BarnlabError("root folder applies to absolute paths only", setting="root folder")
    base = (Path(root).expanduser().absolute() if root is not None else out) if mode == "absolute" else None
    lists = sorted(n for n in (p.relative_to(out).as_posix() for p in out.rglob("*.txt")) if is_list(n))
    if not lists:
        raise InputError(out, "holds no image lists (train.txt, eval.txt, test.txt or all.txt)")
    texts = {name: "".join(list_line(image, base) + "\n" for image in _checked(out, name)) for name in lists}
    for name, text in texts.items():
        with atomic_file(out / name, min_size=0) as temporary:  # a list may be empty (no test runs)
            write_text(temporary, text)
    manifest = {**manifest, "paths": mode, "root": base.as_posix() if base else None}
    with atomic_file(out / MANIFEST) as temporary:
        write_json(temporary, manifest, indent=2)
    return manifest


def _checked(out: Path, name: str) -> list[str]:
    """The images list ``name`` holds, each present in ``out``, else InputError naming the first missing one."""
    images = list_names(out / name)
    missing = [image for image in images if not (out / image).is_file()]
    if missing:
        raise InputError(out / name, f"lists {len(missing)} images that {out} lacks, the first {missing[0]}")
    return images
