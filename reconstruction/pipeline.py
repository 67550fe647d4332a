"""Reconstruct one run of a project end to end: mask sources, tracking, result folder.

The CLI (`barnlab reconstruct`) and the app call :func:`reconstruct`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from labeling.errors import BarnlabError
from labeling.progress import Progress, silent
from reconstruction.mask_sources import build_mask_sources
from reconstruction.results import cache_folder, result_key, write_result
from reconstruction.tracker import Tracker, TrackerConfig, TrackingResult

FRAME_SELECTIONS = ("all", "annotated")


@dataclass
class Reconstruction:
    folder: Path
    result: TrackingResult
    mask_sources: list[str]


def select_frames(project, run: str, selection: str) -> list[int] | None:
    """``"all"`` -> None (every frame); ``"annotated"`` -> the indices of the frames with annotations."""
    if selection == "all":
        return None
    if selection == "annotated":
        frames = project.labeled_frames(run)
        if not frames:
            raise BarnlabError(f"run {run!r} has no annotated frames; use --frames all")
        return frames
    raise BarnlabError(f"unknown frame selection {selection!r}; use one of {', '.join(FRAME_SELECTIONS)}")


def reconstruct(project, run: str, config: TrackerConfig = TrackerConfig(), mask_source: str = "annotations",
                classes: Sequence[str] = ("cow",), missing: str = "skip", model_file=None, frames: str = "all",
                out: str | Path | None = None, progress: Progress = silent) -> Reconstruction:
    """Track ``run`` with the given masks and write the result to ``out`` (default: the project cache)."""
    stored = project.run(run)
    if not stored.has_depth:
        raise BarnlabError(f"run {run!r} has no depth images; reconstruction needs RGB-D frames "
                           f"(import a source with depth)")
    sources = build_mask_sources(mask_source, project, run, classes, missing, model_file)
    names = [s.name for s in sources]
    indices = select_frames(project, run, frames)
    result = Tracker(config).run(stored, sources, indices, progress)
    folder = Path(out) if out is not None else cache_folder(project, run, result_key(config.as_dict(), names, indices))
    return Reconstruction(write_result(result, folder, run, names), result, names)
