"""Finding reconstructions kept in a project's cache (``reconstructions/<run>/<key>``, see results.py)."""

from __future__ import annotations

from typing import Sequence

from labeling.errors import InputError
from reconstruction.mask_sources import build_mask_sources
from reconstruction.pipeline import select_frames
from reconstruction.results import Reconstruction, cache_folder, load_result, result_key
from reconstruction.tracker import TrackerConfig


def cached_results(project, run: str) -> list[Reconstruction]:
    """The complete cached results of ``run``, newest first (half-written or damaged folders are skipped)."""
    root = cache_folder(project, run, "")
    found = []
    for folder in sorted(root.iterdir()) if root.is_dir() else ():
        if folder.name.startswith("."):
            continue
        try:
            found.append(load_result(folder))
        except InputError:
            continue
    return sorted(found, key=lambda r: r.created, reverse=True)


def cached_result(project, run: str, config: TrackerConfig = TrackerConfig(), mask_source: str = "annotations",
                  classes: Sequence[str] = ("cow",), missing: str = "skip", model_file=None,
                  frames: str = "all") -> Reconstruction | None:
    """The cached result that :func:`reconstruction.pipeline.reconstruct` with these settings wrote, if any."""
    names = [s.name for s in build_mask_sources(mask_source, project, run, classes, missing, model_file)]
    folder = cache_folder(project, run, result_key(config.as_dict(), names, select_frames(project, run, frames)))
    try:
        return load_result(folder)
    except InputError:
        return None


def latest_result(project, run: str, masked: bool = True) -> Reconstruction | None:
    """The newest cached result of ``run`` that used mask sources (``masked``) or none."""
    for result in cached_results(project, run):
        if bool(result.mask_sources) == masked:
            return result
    return None
