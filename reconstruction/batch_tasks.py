"""The per-run work of ``barnlab batch``: reconstruct, volume, embed, prelabel.

A :class:`BatchTask` names the project folder, the run and the command's
options (plain values, so it travels to a worker process or a Ray node). Each
kind has ``is_current`` (its result in the project cache matches the inputs and
config, using the single-run commands' cache keys) and ``execute`` (the
single-run core function, writing where that command writes). Both open the
project themselves: a worker shares nothing with the caller but the folder.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from labeling.atomic import atomic_file
from labeling.errors import BarnlabError
from labeling.progress import Progress, silent
from labeling.project import Project

if TYPE_CHECKING:
    from reconstruction.results import Reconstruction

KINDS = ("reconstruct", "volume", "embed", "prelabel")


@dataclass(frozen=True)
class BatchTask:
    kind: str
    project: str  # the project folder, the same path on every node
    run: str
    options: dict = field(default_factory=dict)

    def needs_gpu(self) -> bool:
        """Whether the task runs on CUDA (reconstruction with ``device="cuda"``)."""
        return self.kind in ("reconstruct", "volume") and self.options.get("device") == "cuda"


def is_current(task: BatchTask) -> bool:
    """Whether the project cache already holds this task's result for the current inputs and config."""
    with Project.open(task.project) as project:
        return _KINDS[task.kind][0](project, task.run, task.options)


def execute(task: BatchTask, progress: Progress = silent) -> str:
    """Do the task; returns one line saying what it made. Errors propagate."""
    with Project.open(task.project) as project:
        return _KINDS[task.kind][1](project, task.run, task.options, progress)


def _tracker_options(options: dict) -> tuple:
    """(TrackerConfig, mask_source, classes, missing, model_file, frames) of a reconstruct/volume task."""
    from reconstruction.tracker import TrackerConfig

    fields = {k: tuple(v) if isinstance(v, list) else v for k, v in options.get("config", {}).items()}
    config = TrackerConfig(**fields)
    return (config, options.get("mask_source", "annotations"), tuple(options.get("classes", ("cow",))),
            options.get("missing", "skip"), options.get("model_file"), options.get("frames", "all"))


def _reconstruction(project, run: str, options: dict):
    from reconstruction.cache import cached_result

    return cached_result(project, run, *_tracker_options(options))


def _reconstruct_current(project, run: str, options: dict) -> bool:
    return _reconstruction(project, run, options) is not None


def _reconstruct(project, run: str, options: dict, progress: Progress) -> str:
    from reconstruction.pipeline import reconstruct

    return reconstruct(project, run, *_tracker_options(options), None, progress).describe()


def _volume_options(options: dict) -> dict:
    """Volume tasks reconstruct like ``barnlab volume`` does: cows masked, gaps by the nearest labeled frame."""
    return {"missing": "nearest", **options}


def volume_file(project, run: str, options: dict, reconstruction: Reconstruction) -> Path:
    """Where the volume of ``reconstruction`` for these options is kept."""
    text = json.dumps({"classes": list(options.get("volume_classes", ("silage",))),
                       "voxel": options.get("volume_voxel")}, sort_keys=True)
    key = hashlib.sha1(text.encode()).hexdigest()[:8]
    return project.cache_dir / "volumes" / run / f"{reconstruction.folder.name}-{key}.json"


def _volume_current(project, run: str, options: dict) -> bool:
    options = _volume_options(options)
    found = _reconstruction(project, run, options)
    return found is not None and volume_file(project, run, options, found).is_file()


def _volume(project, run: str, options: dict, progress: Progress) -> str:
    from reconstruction.pipeline import reconstruct
    from reconstruction.silage import measure_silage

    options = _volume_options(options)
    found = _reconstruction(project, run, options)
    if found is None:
        found = reconstruct(project, run, *_tracker_options(options), None, progress)
    classes = list(options.get("volume_classes", ("silage",)))
    volume = measure_silage(project, run, found, classes, options.get("volume_voxel"))
    summary = {"run": run, "reconstruction": str(found.folder), "classes": classes, **volume.summary()}
    with atomic_file(volume_file(project, run, options, found)) as temporary:
        temporary.write_text(json.dumps(summary, indent=1))
    return (f"{volume.volume_m3:.3f} m^3 over {volume.length_m:.2f} m = {volume.volume_per_m:.3f} m^3/m")


def _segmenter(options: dict):
    from labeling.segmenters.catalog import load_segmenter

    return load_segmenter(options.get("model", "builtin"), options.get("models_dir"))


def _embed_frames(project, run: str) -> list[int]:
    return [f.index for f in project.run(run).labeling_frames()]


def _embed_current(project, run: str, options: dict) -> bool:
    from labeling.segmenters.cache import EmbeddingCache

    cache = EmbeddingCache(project.cache_dir, _segmenter(options), memory_items=0)
    return all(cache.has(run, index) for index in _embed_frames(project, run))


def _embed(project, run: str, options: dict, progress: Progress) -> str:
    from labeling.segmenting import embed_run

    computed, skipped = embed_run(project, run, _segmenter(options), progress)
    return f"{computed} embedded, {skipped} already cached"


def prelabel_marker(project, run: str, options: dict) -> Path:
    """The file that records a finished pre-labeling of ``run`` with this model (bytes and class file) and options."""
    model = Path(options["model_file"])
    digest = hashlib.sha1()
    for path in (model, model.with_suffix(".json")):
        digest.update(path.read_bytes() if path.is_file() else b"")
    digest.update(json.dumps({"frames": options.get("frames"), "overwrite": bool(options.get("overwrite"))},
                             sort_keys=True).encode())
    return project.cache_dir / "prelabel" / run / f"{digest.hexdigest()[:12]}.json"


def _prelabel_current(project, run: str, options: dict) -> bool:
    return prelabel_marker(project, run, options).is_file()


def _prelabel(project, run: str, options: dict, progress: Progress) -> str:
    from labeling.prelabel import prelabel

    if not options.get("model_file"):
        raise BarnlabError("batch prelabel needs a model file (a semantic ONNX model)", setting="model file")
    frames = options.get("frames")  # None: the labeling frames; "all": every frame
    if frames == "all":
        frames = list(range(len(project.run(run).frames)))
    done = prelabel(project, run, options["model_file"], frames, progress,
                    bool(options.get("overwrite")))
    with atomic_file(prelabel_marker(project, run, options)) as temporary:
        temporary.write_text(json.dumps({"stored": done.stored, "replaced": done.replaced}))
    return f"stored {done.stored} masks, replaced {done.replaced}, skipped {len(done.skipped)} labeled by a person"


_KINDS = {
    "reconstruct": (_reconstruct_current, _reconstruct),
    "volume": (_volume_current, _volume),
    "embed": (_embed_current, _embed),
    "prelabel": (_prelabel_current, _prelabel),
}
