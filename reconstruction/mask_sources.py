"""Where the dynamic-object masks for tracking come from.

A mask source answers ``mask(context) -> H×W bool or None`` (True = dynamic,
left out of tracking and integration). Two kinds:

* image sources (``needs_raycast = False``: annotations, a semantic model) see the
  raw frame; their masks are in the recorded image's geometry and the tracker
  undistorts them together with the frame;
* model sources (``needs_raycast = True``: residual) run after the frame is
  tracked: they see, on the prepared frame's pixel grid (undistorted, image
  masks already removed), each pixel's depth moved into the camera the model
  was rendered from and the rendered depth there, both in metres; the tracker
  drops what they mask and tracks the frame again before integrating it.

Several sources are combined by union (:func:`build_mask_sources` returns a list,
the tracker ORs their masks).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np

from labeling.errors import BarnlabError
from labeling.run import Frame
from reconstruction.choices import MISSING_POLICIES

SOURCE_NAMES = ("annotations", "model", "residual", "none")


@dataclass
class MaskContext:
    """What a source may look at for one frame. ``depth`` and ``raycast_depth`` are metres, 0 = no data.

    Both are set for model sources only (see the module doc) and are compared pixel by pixel.
    """

    frame: Frame
    depth: np.ndarray | None = None
    raycast_depth: np.ndarray | None = None


class MaskSource(Protocol):
    name: str
    needs_raycast: bool

    def mask(self, context: MaskContext) -> np.ndarray | None: ...


class AnnotationMasks:
    """Union of the project's annotations of ``classes`` on each frame.

    ``missing`` says what a frame without annotations gets: ``"skip"`` no mask;
    ``"nearest"`` the mask of the nearest annotated frame (at most ``max_gap``
    frames away), dilated by ``growth`` pixels per frame of distance to cover the
    object's motion in between.
    """

    needs_raycast = False

    def __init__(self, project, run: str, classes: Sequence[str] = ("cow",), missing: str = "skip",
                 max_gap: int = 15, growth: int = 2):
        if missing not in MISSING_POLICIES:
            raise BarnlabError(f"unknown missing-mask policy {missing!r}; use one of {', '.join(MISSING_POLICIES)}")
        known = {c.name for c in project.classes()}
        unknown = [c for c in classes if c not in known]
        if unknown:
            raise BarnlabError(f"{project.label}: no class named {', '.join(unknown)} "
                               f"(classes: {', '.join(sorted(known))})")
        self.name = f"annotations({'+'.join(classes)},{missing})"
        self.missing, self.max_gap, self.growth = missing, max_gap, growth
        self._rles: dict[int, list[dict]] = {}
        for name in classes:
            for annotation in project.iter_annotations(run=run, class_name=name):
                self._rles.setdefault(annotation.frame_index, []).append(annotation.rle)
        self._labeled = np.array(sorted(self._rles), dtype=int)

    @property
    def labeled_frames(self) -> list[int]:
        return self._labeled.tolist()

    def _union(self, index: int) -> np.ndarray:
        from labeling import masks

        return np.logical_or.reduce([masks.decode(rle) for rle in self._rles[index]])

    def mask(self, context: MaskContext) -> np.ndarray | None:
        from reconstruction.rgbd import dilate

        index = context.frame.index
        if index in self._rles:
            return self._union(index)
        if self.missing == "skip" or not len(self._labeled):
            return None
        nearest = int(self._labeled[np.argmin(np.abs(self._labeled - index))])
        gap = abs(nearest - index)
        return dilate(self._union(nearest), gap * self.growth) if gap <= self.max_gap else None


class ModelMasks:
    """Per-frame masks of ``classes`` predicted by a semantic ONNX model (:class:`labeling.prelabel.SemanticModel`)."""

    needs_raycast = False

    def __init__(self, model_file, classes: Sequence[str] = ("cow",)):
        from labeling.prelabel import SemanticModel

        self.model = SemanticModel(model_file)
        missing = [c for c in classes if c not in self.model.classes]
        if missing:
            raise BarnlabError(f"{model_file}: the model does not predict {', '.join(missing)} "
                               f"(it knows {', '.join(self.model.classes)})")
        self.name = f"model({self.model.path.name},{'+'.join(classes)})"
        self._indices = [self.model.classes.index(c) for c in classes]

    def mask(self, context: MaskContext) -> np.ndarray | None:
        labels = self.model.predict(context.frame)
        return np.isin(labels, self._indices)


class FixedMasks:
    """Masks known in advance, by frame index (exact masks of a synthetic run, masks computed elsewhere)."""

    needs_raycast = False

    def __init__(self, masks: dict[int, np.ndarray], name: str = "fixed"):
        self.masks, self.name = masks, name

    def mask(self, context: MaskContext) -> np.ndarray | None:
        return self.masks.get(context.frame.index)


class ResidualMasks:
    """Pixels in front of the model's raycast by more than ``threshold`` metres (ReFusion style).

    Only connected regions of at least ``min_area`` (a fraction of the image)
    count, so thin slivers along depth edges and sensor noise are ignored. Only
    the near side counts: something in front of the static model is an object
    that moved in, while a pixel behind the model mostly means the model holds
    surfaces this view does not see (the far side of an edge, an unfinished
    region); masking those would starve tracking on a static scene. Like ReFusion,
    it also masks surfaces seen for the first time in front of known background
    (the side of a box the camera starts to see); being masked, they enter the
    model only from views without known background behind them.
    """

    needs_raycast = True

    def __init__(self, threshold: float = 0.1, min_area: float = 0.01):
        self.threshold, self.min_area = threshold, min_area
        self.name = f"residual({threshold:g},{min_area:g})"

    def mask(self, context: MaskContext) -> np.ndarray | None:
        import cv2

        depth, model = context.depth, context.raycast_depth
        if depth is None or model is None:
            return None
        outlier = ((depth > 0) & (model > 0) & (model - depth > self.threshold)).astype(np.uint8)
        outlier = cv2.morphologyEx(outlier, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
        count, labels, stats, _ = cv2.connectedComponentsWithStats(outlier, connectivity=8)
        keep = np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] >= self.min_area * depth.size) + 1
        return np.isin(labels, keep) if len(keep) else None


def build_mask_sources(spec: str, project=None, run: str | None = None, classes: Sequence[str] = ("cow",),
                       missing: str = "skip", model_file=None) -> list[MaskSource]:
    """Sources named in a comma list such as ``"annotations,residual"``; ``"none"`` gives no source."""
    sources: list[MaskSource] = []
    for name in (part.strip() for part in spec.split(",") if part.strip()):
        if name == "none":
            continue
        if name == "annotations":
            if project is None or run is None:
                raise BarnlabError("the annotations mask source needs a project and a run")
            sources.append(AnnotationMasks(project, run, classes, missing))
        elif name == "model":
            if model_file is None:
                raise BarnlabError("the model mask source needs a model file (a semantic ONNX model)",
                                   setting="model file")
            sources.append(ModelMasks(model_file, classes))
        elif name == "residual":
            sources.append(ResidualMasks())
        else:
            raise BarnlabError(f"unknown mask source {name!r}; use a comma list of {', '.join(SOURCE_NAMES)}")
    return sources


def union(masks: Sequence[np.ndarray | None]) -> np.ndarray | None:
    """OR of the given masks (None entries are ignored); None when there is none."""
    present = [m for m in masks if m is not None]
    return np.logical_or.reduce(present) if present else None
