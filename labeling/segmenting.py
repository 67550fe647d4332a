"""Segmenting from a script: one prompted proposal saved as an annotation, and embedding a whole run ahead of time."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Callable

import numpy as np

from labeling.actions import accept_proposal
from labeling.atomic import atomic_file, write_image
from labeling.errors import BarnlabError, InputError
from labeling.progress import Progress, silent
from labeling.project import Annotation, Project
from labeling.segmenters.base import Prompts, Segmenter
from labeling.segmenters.cache import EmbeddingCache
from labeling.segmenters.throughput import Throughput


def label_frame(project: Project, run: str, frame_index: int, class_name: str, prompts: Prompts,
                segmenter_name: str = "builtin", models_dir: str | Path | None = None,
                write_mask: str | Path | None = None, segmenter: Segmenter | None = None,
                warn: Callable[[str], None] = logging.getLogger("barnlab").warning) -> Annotation:
    """Propose a mask for ``prompts`` on one frame (embedding it first if it is not cached) and store it.

    The annotation is stored as the GUI stores it (:func:`labeling.actions.accept_proposal`); ``write_mask``
    also writes the mask as a PNG (uint8, 255 = object), atomically. An embedding that cannot be cached
    (full disk) does not stop the mask from being saved: ``warn`` gets the problem.
    """
    from labeling.segmenters.catalog import load_segmenter

    if prompts.is_empty():
        raise BarnlabError("no prompt given: give a box and/or points", setting="prompts")
    project.class_info(class_name)
    loaded = project.run(run)
    loaded.check_index(frame_index)
    frame = loaded.load(frame_index)
    h, w = frame.color.shape[:2]
    _check_inside(prompts, w, h)
    segmenter = segmenter or load_segmenter(segmenter_name, models_dir)
    embedding = EmbeddingCache(project.cache_dir, segmenter, on_write_error=warn).get(run, frame)
    proposal = segmenter.propose(embedding, prompts)
    if prompts.choice >= proposal.choices:
        raise BarnlabError(f"the {segmenter.name} segmenter offers {proposal.choices} mask(s) for these prompts on "
                           f"frame {frame_index}, so there is no choice {prompts.choice + 1}; nothing was saved",
                           setting="mask choice")
    if not proposal.mask.any():
        raise BarnlabError(f"the {segmenter.name} segmenter found nothing for these prompts on frame {frame_index}")
    if write_mask is not None:
        write_mask_png(Path(write_mask), proposal.mask)
    return accept_proposal(project, run, frame_index, class_name, proposal, prompts, segmenter.name).annotation


def embed_run(project: Project, run: str, segmenter: Segmenter, progress: Progress = silent,
              frames: list[int] | None = None) -> tuple[int, int]:
    """Embed every labeling frame of ``run`` (or ``frames``) into the project cache; returns (computed, skipped).

    Frames already cached are skipped, so a cancelled run resumes where it stopped. The progress
    text gives the frames per minute and the time left.
    """
    loaded = project.run(run)
    indices = frames if frames is not None else [f.index for f in loaded.labeling_frames()]
    cache = EmbeddingCache(project.cache_dir, segmenter, memory_items=1)
    missing = sum(not cache.has(run, index) for index in indices)
    rate = Throughput()
    computed = skipped = 0
    for done, index in enumerate(indices):
        progress(done, len(indices), f"frame {index} {rate.describe(missing - computed)}")
        if cache.has(run, index):
            skipped += 1
            continue
        rate.start()
        cache.get(run, loaded.load(index))
        rate.done()
        computed += 1
    progress(len(indices), len(indices), f"{computed} embedded, {skipped} cached {rate.describe(0)}")
    return computed, skipped


def write_mask_png(path: Path, mask: np.ndarray) -> None:
    """Write an H×W bool mask as a uint8 PNG (255 = object) via a temporary file and rename."""
    if path.suffix.lower() != ".png":
        raise InputError(path, "mask file must end in .png")
    with atomic_file(path) as temporary:
        write_image(temporary, mask.astype(np.uint8) * 255)


def _check_inside(prompts: Prompts, w: int, h: int) -> None:
    points = [*prompts.positive, *prompts.negative]
    if prompts.box is not None:
        points += [prompts.box[:2], prompts.box[2:]]
    for x, y in points:
        if not (0 <= x <= w and 0 <= y <= h):
            raise BarnlabError(f"prompt ({x:g}, {y:g}) lies outside the {w}x{h} frame")
