"""Reconstruct one run of a project end to end: checks, mask sources, tracking, result folder.

The CLI (`barnlab reconstruct`, `barnlab volume`) and the app's 3D tab call :func:`reconstruct`.
Settings and the run are checked before any work (:meth:`TrackerConfig.check`); a
model into which no frame was integrated is an error and writes nothing.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from labeling.errors import BarnlabError
from labeling.progress import Progress, silent
from reconstruction.block_budget import sized_for_run
from reconstruction.choices import FRAME_SELECTIONS
from reconstruction.mask_sources import build_mask_sources
from reconstruction.results import Reconstruction, cache_folder, result_key, write_result
from reconstruction.tracker import Tracker, TrackerConfig


def select_frames(project, run: str, selection: str) -> list[int] | None:
    """``"all"`` -> None (every frame); ``"annotated"`` -> the indices of the frames with annotations."""
    if selection == "all":
        return None
    if selection == "annotated":
        frames = project.labeled_frames(run)
        if not frames:
            raise BarnlabError(f"run {run!r} has no annotated frames; use all frames instead", setting="frames")
        return frames
    raise BarnlabError(f"unknown frame selection {selection!r}; use one of {', '.join(FRAME_SELECTIONS)}")


def reconstruct(project, run: str, config: TrackerConfig = TrackerConfig(), mask_source: str = "annotations",
                classes: Sequence[str] = ("cow",), missing: str = "skip", model_file=None, frames: str = "all",
                out: str | Path | None = None, progress: Progress = silent) -> Reconstruction:
    """Track ``run`` with the given masks and write the result to ``out`` (default: the project cache); the
    result is what :func:`reconstruction.results.load_result` reads back from there.

    Raises :class:`reconstruction.tracker_config.SettingError` before any work when the
    settings or the run cannot work, :class:`reconstruction.tracking_result.EmptyModelError`
    (naming the share of frames tracked) when nothing was integrated.
    """
    stored = project.run(run)
    config.check(stored)
    sources = build_mask_sources(mask_source, project, run, classes, missing, model_file)
    names = [s.name for s in sources]
    indices = select_frames(project, run, frames)
    result = Tracker(sized_for_run(config, stored, indices)).run(stored, sources, indices, progress)
    result.require_model(run)
    folder = Path(out) if out is not None else cache_folder(project, run, result_key(config.as_dict(), names, indices))
    return write_result(result, folder, run, [g.describe() for g in result.growths])
