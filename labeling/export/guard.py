"""Which folder an export may write or replace, so that no export ever destroys a user's data.

An export folder may never be, hold or lie inside the project, a run's source
(folder or file), a folder of a run's frames or its ground truth. An existing
non-empty folder is replaced only with ``force``, and only when it is an
earlier barnlab export that nobody changed since (its manifest says so and its
content hash still matches). Paths are compared resolved, so a symlink points
at what it protects.
"""

from __future__ import annotations

from pathlib import Path

from labeling.errors import InputError
from labeling.export.folder import MANIFEST, content_hash, read_manifest
from labeling.progress import Progress, silent

RELATIONS = ("is", "holds", "lies inside")
REPLACEABLE = "only an unchanged earlier barnlab export or an empty folder is replaced"


def protected_paths(project) -> list[tuple[Path, str]]:
    """Resolved paths of the project's data, each with what it is: the project, run sources, frames, ground truth."""
    found = {project.folder.resolve(): "the project"}
    for info in project.runs():
        run = project.run(info.name)
        paths = [(Path(run.source), "the source")] if run.source and Path(run.source).is_absolute() else []
        folders = {p.parent for f in run.frames for p in (f.color_path, f.depth_path) if p is not None}
        paths += [(folder, "a frames folder") for folder in sorted(folders)]
        paths += [(run.groundtruth, "the ground truth")] if run.groundtruth is not None else []
        for path, what in paths:
            found.setdefault(path.resolve(), f"{what} of run {info.name!r}")
    return list(found.items())


def check_target(out: str | Path, protected: list[tuple[Path, str]], force: bool = False,
                 progress: Progress = silent) -> Path:
    """The resolved export folder ``out``, or InputError naming it and why it may not be written."""
    out = Path(out).expanduser().resolve()
    if out.exists() and not out.is_dir():
        raise InputError(out, "exists and is a file; choose a folder for the export")
    clashes = [(relation, path, what) for path, what in protected for relation in [_relation(out, path)] if relation]
    if clashes:  # the closest one: "is the source of run 'demo'" before "lies inside the project"
        relation, path, what = min(clashes, key=lambda clash: RELATIONS.index(clash[0]))
        where = "" if out == path else f" ({path})"
        raise InputError(out, f"{relation} {what}{where}; export to a folder outside projects and recordings")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise InputError(out, "exists and is not empty; choose another folder or replace it", setting="replace")
        _check_replaceable(out, progress)
    return out


def _relation(out: Path, path: Path) -> str | None:
    if out == path:
        return "is"
    return "holds" if path.is_relative_to(out) else "lies inside" if out.is_relative_to(path) else None


def _check_replaceable(out: Path, progress: Progress) -> None:
    """InputError unless ``out`` is an earlier barnlab export whose files are as barnlab wrote them."""
    try:
        manifest = read_manifest(out)
    except InputError as exc:
        raise InputError(out, f"{exc.problem}; {REPLACEABLE}") from None
    if content_hash(out, progress, "checking the earlier export") != manifest["content_hash"]:
        raise InputError(out, f"has changed since barnlab exported it (files were added, removed or edited, "
                         f"so its content hash differs from {MANIFEST}'s); {REPLACEABLE}; move what you want "
                         f"to keep and delete the folder yourself")
