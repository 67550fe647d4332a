"""Run sources: turn a recording into a stored run.

One module per format (``tum``, ``folders``, ``realsense``, ``video``), each with
``detect(path)`` and either ``read(path, options, progress) -> Run`` (frames are
referenced where they lie) or ``extract(path, options, folder, progress) -> Run``
(frames are decoded once into ``folder``). :func:`import_run` picks the format,
extracts into ``<project>/runs/<name>/`` through a temporary folder, validates and
stores the run; a failed or cancelled import leaves the project as it was.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

from labeling.atomic import atomic_folder
from labeling.choices import SOURCE_FORMATS
from labeling.errors import BarnlabError, InputError, RunExists
from labeling.progress import Progress, silent
from labeling.run import Run
from labeling.sources import folders, realsense, tum, video
from labeling.sources.common import ImportOptions, validate_run

FORMATS = dict(zip(SOURCE_FORMATS, (tum, folders, realsense, video), strict=True))
RUNS_FOLDER = "runs"


def detect_format(source: Path) -> str:
    """The format name of ``source``, or InputError when no format fits."""
    if not source.exists():
        raise InputError(source, "does not exist")
    if source.is_dir() and not any(source.iterdir()):
        raise InputError(source, "folder is empty")
    for name, module in FORMATS.items():
        if module.detect(source):
            return name
    if source.is_dir():
        raise InputError(source, "unknown layout: expected a TUM folder (rgb.txt, depth.txt), colour images in "
                         "color/, rgb/ or images/ (with depth/ for RGB-D), or images directly in the folder")
    raise InputError(source, f"unknown layout: {source.suffix or 'this file'} is neither a RealSense recording "
                     f"({', '.join(realsense.SUFFIXES)}) nor a video ({', '.join(video.SUFFIXES)})")


def import_run(project, source: str | Path, *, name: str | None = None, format: str | None = None,
               stride: int = 1, camera: str | None = None,
               intrinsics: tuple[float, float, float, float] | None = None, depth_scale: float | None = None,
               fps: float | None = None, start: float = 0.0, duration: float | None = None,
               progress: Progress = silent):
    """Import ``source`` into ``project`` as run ``name`` (default: the source's name) and return its RunInfo.

    ``stride`` marks every Nth frame for labeling; ``start`` and ``duration`` (seconds) take part of a
    RealSense recording. Options are checked before any work.
    """
    source = Path(source).expanduser().resolve()
    fmt = format or detect_format(source)
    if fmt not in FORMATS:
        raise BarnlabError(f"unknown format {fmt!r}; use one of {', '.join(FORMATS)}")
    if not source.exists():
        raise InputError(source, "does not exist")
    options = ImportOptions(stride, camera, intrinsics, depth_scale, fps, start, duration)
    options.check(source)
    if (start or duration is not None) and fmt != "realsense":
        raise InputError(source, "the start and duration apply to RealSense recordings only",
                         setting="start and duration")
    name = name or (source.name if source.is_dir() else source.stem)
    check_run_name(project, name)
    module = FORMATS[fmt]
    if not hasattr(module, "extract"):
        run = dataclasses.replace(module.read(source, options, progress), name=name)
        validate_run(run, progress)
        return project.add_run(run)
    return _extract_and_add(project, module, source, name, options, progress)


def describe_recording(source: str | Path) -> str | None:
    """Device, streams and duration of a RealSense recording, for a user choosing what to import; else None."""
    source = Path(source).expanduser()
    if source.suffix.lower() not in realsense.SUFFIXES:
        return None
    if not source.is_file():
        raise InputError(source, "does not exist")
    return realsense.describe(source).describe()


def import_summary(run: Run) -> str:
    """What an import stored, as the user reads it after the import (and, for a recording, what it left out)."""
    text = (f"imported run {run.name!r}: {len(run.frames)} frames, {len(run.labeling_frames())} for labeling "
            f"({run.source_format})")
    return text + ("\n" + realsense.notes(run.meta) if run.source_format == "realsense" else "")


def _extract_and_add(project, module, source: Path, name: str, options: ImportOptions, progress: Progress):
    """Decode into a temporary folder, validate, rename it to ``runs/<name>`` and store the run."""
    final = project.folder / RUNS_FOLDER / name
    exists = RunExists(name, final.parent)
    if final.exists():
        raise exists
    try:  # never replaces: a concurrent import of the same name keeps its frames, this one fails
        with atomic_folder(final, replace=False) as staging:
            run = dataclasses.replace(module.extract(source, options, staging, progress), name=name)
            validate_run(run, progress)
    except FileExistsError:
        raise exists from None
    except BaseException:
        _remove_if_empty(final.parent)
        raise
    try:  # the folder is this import's own from here on
        return project.add_run(_moved(run, staging, final))
    except BaseException:
        _remove(final)
        raise


def _remove(folder: Path) -> None:
    """Delete a run folder, and ``runs/`` too when that leaves it empty."""
    shutil.rmtree(folder, ignore_errors=True)
    _remove_if_empty(folder.parent)


def _remove_if_empty(folder: Path) -> None:
    try:
        folder.rmdir()
    except OSError:
        pass


def _moved(run: Run, old: Path, new: Path) -> Run:
    def move(path: Path | None) -> Path | None:
        return None if path is None else new / path.relative_to(old)

    frames = [dataclasses.replace(f, color_path=move(f.color_path), depth_path=move(f.depth_path))
              for f in run.frames]
    return dataclasses.replace(run, frames=frames)


def check_run_name(project, name: str) -> None:
    """Refuse a run name that is not a plain folder name or that the project already has."""
    if not name or name.startswith(".") or "/" in name or "\\" in name:
        raise BarnlabError(f"run name {name!r} must be non-empty, hold no path separator and not start with '.'")
    if any(info.name == name for info in project.runs()):
        raise RunExists(name, project.label)
