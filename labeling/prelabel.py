"""A semantic segmentation ONNX model as pre-labeler: propose every mask of a frame at once.

The model takes ``[1, 3, H, W]`` float32 RGB normalised with the ImageNet mean and
std and returns logits ``[1, C, h, w]`` (any output size; logits are resized to
the frame before the arg-max). ``model.json`` beside ``model.onnx`` names the
classes by output index and may fix the input size::

    {"classes": ["background", "cow", "silage"], "input_size": [512, 640]}

``input_size`` is ``[height, width]``; without it a model with a fixed input shape
is fed that size and a model with dynamic height and width the frame's own size.
A class named ``background`` is never stored.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from labeling import masks as rle
from labeling.depth_steps import far_side_of_steps, log_depth
from labeling.errors import Cancelled, InputError
from labeling.progress import Progress, silent
from labeling.run import Frame
from labeling.segmenters.sam_contract import IMAGENET_MEAN, IMAGENET_STD, open_session

BACKGROUND = "background"
MIN_INSTANCE_AREA = 50  # pixels; smaller components of a moving class are dropped as noise
MIN_PIECE_SHARE = 0.15  # a piece cut off by depth steps is an instance if it holds this share of its component


class SemanticModel:
    """An ONNX semantic segmentation model and its class list (``classes[i]`` names output channel i)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_file():
            raise InputError(self.path, "model file is missing")
        self.classes, json_size = _read_class_file(self.path)
        self._session = open_session(self.path)
        inputs, outputs = self._session.get_inputs(), self._session.get_outputs()
        shape = inputs[0].shape
        if len(inputs) != 1 or len(shape) != 4 or shape[1] != 3:
            found = ", ".join(f"{i.name} {i.shape}" for i in inputs)
            raise InputError(self.path, f"expected one input of shape [1, 3, H, W], found {found}")
        out_shape = outputs[0].shape
        if len(out_shape) != 4 or (isinstance(out_shape[1], int) and out_shape[1] != len(self.classes)):
            raise InputError(self.path, f"expected logits [1, {len(self.classes)}, H, W] (one channel per class "
                             f"in {self.path.with_suffix('.json').name}), found {out_shape}")
        self._input = inputs[0].name
        fixed = tuple(shape[2:]) if all(isinstance(d, int) for d in shape[2:]) else None
        self.input_size: tuple[int, int] | None = json_size or fixed

    def predict(self, frame: Frame | np.ndarray) -> np.ndarray:
        """H×W uint8 map of class indices into :attr:`classes` for a frame (or an H×W×3 RGB array)."""
        import cv2

        color = frame.color if isinstance(frame, Frame) else frame
        height, width = color.shape[:2]
        image = color
        if self.input_size is not None and self.input_size != (height, width):
            image = cv2.resize(color, (self.input_size[1], self.input_size[0]), interpolation=cv2.INTER_AREA)
        tensor = ((image.astype(np.float32) / 255.0 - IMAGENET_MEAN) / IMAGENET_STD).transpose(2, 0, 1)[None]
        logits = self._session.run(None, {self._input: np.ascontiguousarray(tensor)})[0]
        if logits.ndim != 4 or logits.shape[1] != len(self.classes):
            raise InputError(self.path, f"returned logits of shape {list(logits.shape)}, expected "
                             f"[1, {len(self.classes)}, H, W]")
        scores = logits[0].transpose(1, 2, 0)
        if scores.shape[:2] != (height, width):
            scores = cv2.resize(scores, (width, height), interpolation=cv2.INTER_LINEAR)
            scores = scores.reshape(height, width, len(self.classes))
        return np.argmax(scores, axis=2).astype(np.uint8)

    def masks(self, frame: Frame | np.ndarray) -> dict[str, np.ndarray]:
        """Bool mask per predicted non-background class present in the frame."""
        labels = self.predict(frame)
        return {name: labels == index for index, name in enumerate(self.classes)
                if name != BACKGROUND and (labels == index).any()}


def _read_class_file(model_path: Path) -> tuple[list[str], tuple[int, int] | None]:
    path = model_path.with_suffix(".json")
    if not path.is_file():
        raise InputError(path, f"class file is missing; put a JSON like {{\"classes\": [\"background\", \"cow\", "
                         f"\"silage\"]}} beside {model_path.name}")
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(path, f"is not readable JSON ({exc})") from None
    classes = data.get("classes") if isinstance(data, dict) else None
    if not isinstance(classes, list) or not classes or not all(isinstance(c, str) for c in classes):
        raise InputError(path, "needs \"classes\": a list of class names, one per model output channel")
    size = data.get("input_size")
    if size is not None and not (isinstance(size, list) and len(size) == 2 and all(isinstance(v, int) and v > 0
                                                                                   for v in size)):
        raise InputError(path, "\"input_size\" must be [height, width] in pixels")
    return classes, tuple(size) if size else None


@dataclass(frozen=True)
class Prelabeled:
    """What :func:`prelabel` did."""

    stored: int  # new ``model`` annotations
    replaced: int  # earlier automatic annotations they replaced
    skipped: list[tuple[int, str]]  # (frame, class) a person already labeled, left alone


def prelabel(project, run: str, model_path: str | Path, frames: list[int] | None = None,
             progress: Progress = silent, overwrite: bool = False) -> Prelabeled:
    """Store the model's masks for ``frames`` of ``run`` (default: its labeling frames) as source ``model``.

    Static classes get one annotation per frame, moving classes one per instance
    (connected component, split along depth steps where the frame has depth, see
    :func:`instances`). On each frame they replace the earlier ``model``
    annotations of the model's classes; a class a person labeled there (source
    ``prompt`` or ``manual``) is skipped, unless ``overwrite``: then ``model`` and
    ``propagated`` annotations are replaced and the person's kept. Each frame is
    stored in one transaction as soon as it is predicted, so a cancelled run
    (``Cancelled`` from ``progress``, or Ctrl+C) keeps the frames done and raises
    :class:`PrelabelCancelled`, which says how many.
    """
    from labeling.project import HUMAN_SOURCES

    model = SemanticModel(model_path)
    known = {c.name: c for c in project.classes()}
    unknown = [c for c in model.classes if c != BACKGROUND and c not in known]
    if unknown:
        raise InputError(model.path.with_suffix(".json"), f"names classes the project lacks: {', '.join(unknown)} "
                         f"(project classes: {', '.join(known)})")
    source = project.run(run)
    indices = [f.index for f in source.labeling_frames()] if frames is None else list(frames)
    for index in indices:
        source.check_index(index)
    sources = ("model", "propagated") if overwrite else ("model",)
    named = [c for c in model.classes if c != BACKGROUND]
    skipped: list[tuple[int, str]] = []
    stored = replaced = done = 0
    try:
        for done, index in enumerate(indices):
            progress(done, len(indices), f"frame {index}")
            human = {a.class_name for a in project.annotations(run, index) if a.source in HUMAN_SOURCES}
            classes = [c for c in named if overwrite or c not in human]
            skipped += [(index, c) for c in named if c not in classes]
            frame = source.load(index) if classes else None
            found = model.masks(frame) if classes else {}
            items = [(name, rle.encode(part), "model", {"model": model.path.name})
                     for name in classes if name in found
                     for part in (instances(found[name], depth=frame.depth) if known[name].motion == "moving"
                                  else [found[name]])]
            removed, added = project.replace_annotations(run, index, classes, sources, items)
            stored, replaced = stored + len(added), replaced + len(removed)
        done = len(indices)
    except (Cancelled, KeyboardInterrupt):
        raise PrelabelCancelled(Prelabeled(stored, replaced, [s for s in skipped if s[0] in indices[:done]]),
                                done, len(indices)) from None
    progress(len(indices), len(indices), f"{stored} masks")
    return Prelabeled(stored, replaced, skipped)


class PrelabelCancelled(Cancelled):
    """:func:`prelabel` stopped part way; ``done`` is what the ``frames_done`` frames stored before it hold."""

    def __init__(self, done: Prelabeled, frames_done: int, frames: int):
        super().__init__("prelabel", f"the {frames_done} of {frames} frames done are kept ({done.stored} masks)")
        self.done, self.frames_done, self.frames = done, frames_done, frames


def instances(mask: np.ndarray, min_area: int = MIN_INSTANCE_AREA, depth: np.ndarray | None = None
              ) -> list[np.ndarray]:
    """Instances of a bool mask with at least ``min_area`` pixels, largest first.

    Without ``depth``: its connected components (8-connected). With an H×W depth
    image (any unit, 0 = unmeasured): each component is cut along depth steps and
    where depth is missing; the 4-connected pieces holding at least
    ``MIN_PIECE_SHARE`` of their component are instances, and the cut lines and
    smaller pieces go to the nearest instance within the mask. A component
    without such a piece stays whole.
    """
    import cv2

    if depth is None:
        count, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
        areas = stats[:, cv2.CC_STAT_AREA]
    else:
        labels = _depth_pieces(mask, depth, min_area)
        areas = np.bincount(labels.ravel())
    order = sorted(range(1, len(areas)), key=lambda i: -areas[i])
    return [labels == i for i in order if areas[i] >= min_area]


def _depth_pieces(mask: np.ndarray, depth: np.ndarray, min_area: int) -> np.ndarray:
    """uint16 label image of :func:`instances` with depth (0 outside the mask)."""
    import cv2

    log = log_depth(depth)
    cut = far_side_of_steps(log) | np.isnan(log)
    _, whole = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    count, pieces, stats, _ = cv2.connectedComponentsWithStats((mask & ~cut).astype(np.uint8), connectivity=4)
    area = stats[:, cv2.CC_STAT_AREA]
    component = np.zeros(count, np.int64)
    component[pieces.ravel()] = whole.ravel()
    kept = (area >= min_area) & (area >= MIN_PIECE_SHARE * np.bincount(whole.ravel())[component])
    kept[0] = False
    number = np.zeros(count, np.uint16)
    number[kept] = np.arange(1, np.count_nonzero(kept) + 1)
    labels = number[pieces]
    kernel = np.ones((3, 3), np.uint8)
    while True:  # grow the instances into the rest of the mask, one pixel a round
        grown = cv2.dilate(labels, kernel)
        taken = mask & (labels == 0) & (grown > 0)
        if not taken.any():
            break
        labels[taken] = grown[taken]
    _, rest = cv2.connectedComponents((mask & (labels == 0)).astype(np.uint8), connectivity=8)
    return np.where(rest > 0, rest + np.count_nonzero(kept), labels).astype(np.uint16)
