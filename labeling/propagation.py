"""Carry the masks of one labeled frame over to another frame of the same run.

Each class's ``motion`` (see :data:`labeling.project.MOTIONS`) picks the method:

- ``moving`` (cows), one annotation per instance: the source mask is moved onto
  the target frame by dense optical flow (the prior), then the segmenter is
  prompted with the prior's slightly enlarged box, interior points (maxima of the
  distance transform) and the prior as previous proposal (GrabCut seed for the
  builtin segmenter, ``mask_input`` for SAM); the proposal is kept near the prior.
- ``static`` (silage): the mask is warped through depth and the relative camera
  pose: masked source pixels are back-projected with their depth, moved into the
  target camera, projected and splatted with a z-buffer; holes are closed, and a
  z-test against the target depth drops pixels where something else (a cow's
  head) now stands in front. Target pixels without depth keep the warped label.
  Where the target sees what the source could not (new view at the image edge,
  places a cow hid), the segmenter grows the warped mask into that region.

The relative pose is the caller's: a fixed ``target_from_source``, or an
``estimate_pose`` callable (the CLI and the GUI pass
:func:`reconstruction.odometry.relative_pose`, masked RGB-D odometry with the
moving objects masked out), so this layer needs no reconstruction code.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from labeling.depth_steps import nearest_fill
from labeling.errors import BarnlabError
from labeling.projection import back_project, project_points, transform_points
from labeling.run import Frame, Intrinsics, Run
from labeling.segmenters.base import Prompts, Proposal, Segmenter
from labeling.segmenters.evaluation import box_of

BOX_MARGIN = 0.1  # share of the box side added on each side (the object moved a little)
INTERIOR_POINTS = 3
FUSE_RADIUS = 0.01  # share of the image side: how far a moving object's proposal may leave its prior


@dataclass(frozen=True)
class WarpConfig:
    """Parameters of the static-class depth warp; depths in metres, sizes in pixels."""

    closing: int = 7  # closing kernel side: fills the gaps splatting leaves where the view magnifies
    depth_tolerance: float = 0.06  # z-test: |target depth - warped depth| allowed ...
    relative_tolerance: float = 0.03  # ... plus this share of the depth
    min_component: int = 40  # connected parts of the result smaller than this are dropped


# ----- moving classes ----------------------------------------------------


def prompts_from_mask(mask: np.ndarray, margin: float = BOX_MARGIN, points: int = INTERIOR_POINTS) -> Prompts:
    """The mask's box grown by ``margin`` of its size on each side, and up to ``points`` interior points.

    Points are maxima of the distance transform (the centres of the thickest
    parts), each at least twice the previous one's distance to the outline away from it.
    """
    import cv2

    h, w = mask.shape
    if not mask.any():
        return Prompts()
    x0, y0, x1, y1 = box_of(mask)
    dx, dy = margin * (x1 - x0) + 2, margin * (y1 - y0) + 2
    box = (float(max(0, x0 - dx)), float(max(0, y0 - dy)), float(min(w, x1 + dx)), float(min(h, y1 + dy)))
    distance = cv2.distanceTransform(np.pad(mask, 1).astype(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1]
    chosen: list[tuple[float, float]] = []
    first = float(distance.max())
    for _ in range(points):
        y, x = np.unravel_index(int(np.argmax(distance)), distance.shape)
        radius = float(distance[y, x])
        if radius < max(1.0, 0.3 * first):
            break
        chosen.append((float(x), float(y)))
        cv2.circle(distance, (int(x), int(y)), int(np.ceil(2 * radius)), 0.0, -1)
    return Prompts(positive=tuple(chosen), box=box)


class FlowWarp:
    """Dense optical flow (OpenCV DIS) from the target frame back to the source frame, for warping masks."""

    def __init__(self, source_color: np.ndarray, target_color: np.ndarray):
        import cv2

        source = cv2.cvtColor(source_color, cv2.COLOR_RGB2GRAY)
        target = cv2.cvtColor(target_color, cv2.COLOR_RGB2GRAY)
        flow = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM).calc(target, source, None)
        h, w = source.shape
        xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        self._map_x, self._map_y = xs + flow[..., 0], ys + flow[..., 1]

    def __call__(self, mask: np.ndarray) -> np.ndarray:
        """A source-frame mask moved to where the flow says its pixels went."""
        import cv2

        moved = cv2.remap(mask.astype(np.float32), self._map_x, self._map_y, cv2.INTER_LINEAR, borderValue=0.0)
        return moved > 0.5


def track_instance(segmenter: Segmenter, target_embedding, prior: np.ndarray) -> tuple[np.ndarray, Prompts]:
    """The object of ``prior`` (its mask moved onto the target frame) segmented on the target frame.

    The segmenter is prompted with the prior's box, interior points and the prior as
    previous proposal. Its answer is trusted near the prior's outline only: the
    result is the proposal within a few pixels of the prior, plus the prior's core,
    so a segmenter that bleeds into the background cannot run away over steps.
    """
    import cv2

    prompts = prompts_from_mask(prior)
    if not prior.any():
        return prior, prompts
    proposal = segmenter.propose(target_embedding, prompts, segmenter.as_previous(prior))
    radius = max(2, round(FUSE_RADIUS * max(prior.shape)))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    near = cv2.dilate(prior.astype(np.uint8), kernel).astype(bool)
    core = cv2.erode(prior.astype(np.uint8), kernel).astype(bool)
    return (proposal.mask & near) | core, prompts


# ----- static classes ----------------------------------------------------


def warp_static_mask(mask: np.ndarray, source_depth: np.ndarray, target_depth: np.ndarray | None,
                     intrinsics: Intrinsics, depth_scale: float, target_from_source: np.ndarray,
                     config: WarpConfig = WarpConfig()) -> np.ndarray:
    """The source ``mask`` as seen from the target camera (H×W bool); depths are uint16 images.

    Masked source pixels without depth take the depth of the nearest masked pixel
    that has one. ``target_from_source`` maps source-camera points into the target camera.
    """
    import cv2

    from labeling.mask_edit import remove_small_components

    h, w = mask.shape
    z = source_depth.astype(np.float32) / depth_scale
    measured = mask & (z > 0)
    if not measured.any():
        return np.zeros((h, w), bool)
    z = nearest_fill(z, measured)
    v, u = np.nonzero(mask)
    moved = transform_points(target_from_source, back_project(u, v, z[v, u], intrinsics))
    tu, tv, inside = project_points(moved, intrinsics, (h, w))
    warped_z = np.full((h, w), np.inf, np.float32)
    np.minimum.at(warped_z, (tv[inside], tu[inside]), moved[inside, 2].astype(np.float32))
    hit = np.isfinite(warped_z)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (config.closing, config.closing))
    warped = cv2.morphologyEx(hit.astype(np.uint8), cv2.MORPH_CLOSE, kernel).astype(bool)
    if target_depth is not None and hit.any():
        expected = nearest_fill(np.where(hit, warped_z, 0), hit)
        seen = target_depth.astype(np.float32) / depth_scale
        tolerance = config.depth_tolerance + config.relative_tolerance * expected
        warped &= (seen == 0) | (np.abs(seen - expected) <= tolerance)
        warped = cv2.morphologyEx(warped.astype(np.uint8), cv2.MORPH_CLOSE, kernel).astype(bool)
        warped &= (seen == 0) | (seen >= expected - tolerance)  # closing must not re-cover occluders
    return remove_small_components(warped, config.min_component)


def unseen_in_source(target_depth: np.ndarray, source_depth: np.ndarray, intrinsics: Intrinsics,
                     depth_scale: float, target_from_source: np.ndarray,
                     config: WarpConfig = WarpConfig()) -> np.ndarray:
    """Target pixels the source frame did not see: outside its view, or hidden there behind something nearer.

    Their label cannot be warped; pixels without target depth count as seen.
    """
    h, w = target_depth.shape
    v, u = np.nonzero(target_depth)
    z = target_depth[v, u].astype(np.float64) / depth_scale
    back = transform_points(np.linalg.inv(target_from_source), back_project(u, v, z, intrinsics))
    su, sv, inside = project_points(back, intrinsics, (h, w))
    seen_z = np.zeros(len(z))
    seen_z[inside] = source_depth[sv[inside], su[inside]] / depth_scale
    hidden = (seen_z > 0) & (seen_z < back[:, 2] - config.depth_tolerance - config.relative_tolerance * back[:, 2])
    unseen = np.zeros((h, w), bool)
    unseen[v, u] = ~inside | hidden
    return unseen


def extend_into_unseen(segmenter: Segmenter, target_embedding, warped: np.ndarray,
                       unseen: np.ndarray) -> np.ndarray:
    """``warped`` grown by the segmenter into the unseen parts that touch it (the part of a windrow that
    came into view); the segmenter is prompted with the box of both and the warped mask as previous proposal.
    """
    import cv2

    _, labels = cv2.connectedComponents(unseen.astype(np.uint8), connectivity=8)
    touching = np.unique(labels[cv2.dilate(warped.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)])
    reach = np.isin(labels, touching[touching > 0])
    if not reach.any() or not warped.any():
        return warped
    proposal = segmenter.propose(target_embedding, Prompts(box=box_of(warped | reach)),
                                 segmenter.as_previous(warped))
    return warped | (proposal.mask & reach)


PoseEstimate = Callable[[Run, Frame, Frame, np.ndarray, np.ndarray], np.ndarray]
"""(run, source, target, source_dynamic, target_dynamic) -> target_from_source; the dynamic masks are left out."""


# ----- the project-level operation ---------------------------------------


@dataclass(frozen=True)
class Propagated:
    """What :func:`propagate` did on the target frame."""

    created: list  # the new ``propagated`` annotations (labeling.project.Annotation)
    replaced: list  # earlier automatic annotations they replaced (for undo: Project.restore_annotation)
    skipped: list[str]  # classes left alone because a person already labeled them on the target frame
    warnings: tuple[str, ...] = ()  # problems that did not stop it (an embedding the full disk could not cache)

    def describe(self) -> str:
        """E.g. "3 masks, replacing 1 earlier; kept your cow", as the app's status bar shows it."""
        replaced = f", replacing {len(self.replaced)} earlier" if self.replaced else ""
        skipped = f"; kept your {', '.join(self.skipped)}" if self.skipped else ""
        return f"{len(self.created)} masks{replaced}{skipped}" + "".join(f"; {w}" for w in self.warnings)


def propagate(project, run: str, from_index: int, to_index: int, classes: list[str] | None = None,
              segmenter_name: str = "builtin", models_dir=None,
              target_from_source: np.ndarray | None = None, warp: WarpConfig = WarpConfig(),
              overwrite: bool = False, estimate_pose: PoseEstimate | None = None) -> Propagated:
    """Propagate the annotations of frame ``from_index`` to ``to_index``.

    ``classes`` limits the classes (default: all on the source frame). Results
    replace the target's earlier ``propagated`` annotations of those classes in one
    transaction; their prompts record the source frame and annotation, the method,
    and the segmenter prompts or the pose used. A class a person already labeled
    on the target (source ``prompt`` or ``manual``) is skipped, unless ``overwrite``:
    then ``propagated`` and ``model`` annotations are replaced and the person's kept.
    Static classes need ``target_from_source`` or ``estimate_pose`` (which is given the moving objects'
    masks on both frames, to leave out).
    """
    from labeling.project import HUMAN_SOURCES
    from labeling.segmenters.cache import EmbeddingCache
    from labeling.segmenters.catalog import load_segmenter, models_dir as resolve_models_dir

    if from_index == to_index:
        raise BarnlabError(f"the source and target frame are both frame {from_index}; propagation needs two frames",
                           setting="source and target frames")
    the_run = project.run(run)
    for index in (from_index, to_index):
        the_run.check_index(index)
    motion = {c.name: c.motion for c in project.classes()}
    for name in classes or ():
        if name not in motion:
            project.class_info(name)  # raises, naming the known classes
    on_source = project.annotations(run, from_index)
    selected = [a for a in on_source if classes is None or a.class_name in classes]
    if not selected:
        raise BarnlabError(f"frame {from_index} of run {run!r} has no annotations"
                           + (f" of class {', '.join(classes)}" if classes else "") + " to propagate")
    human = {a.class_name for a in project.annotations(run, to_index) if a.source in HUMAN_SOURCES}
    skipped = [] if overwrite else sorted(human & {a.class_name for a in selected})
    selected = [a for a in selected if a.class_name not in skipped]
    if not selected:
        return Propagated([], [], skipped)
    source, target = the_run.load(from_index), the_run.load(to_index)
    segmenter = load_segmenter(segmenter_name, resolve_models_dir(models_dir))
    warnings: list[str] = []
    embedding = EmbeddingCache(project.cache_dir, segmenter, on_write_error=warnings.append).get(run, target)
    origin = lambda a: {"from": {"frame": from_index, "annotation": a.id}}  # noqa: E731

    rows = []
    target_dynamic = np.zeros(target.color.shape[:2], bool)
    moving = [a for a in selected if motion[a.class_name] == "moving"]
    flow = FlowWarp(source.color, target.color) if moving else None
    for annotation in moving:
        mask, prompts = track_instance(segmenter, embedding, flow(annotation.mask()))
        if mask.any():
            target_dynamic |= mask
            rows.append((annotation.class_name, mask,
                         {**origin(annotation), "method": "segmenter", "segmenter": segmenter.name,
                          "prompts": prompts.to_json()}))
    static = [a for a in selected if motion[a.class_name] == "static"]
    if static:
        if source.depth is None or target.depth is None:
            raise BarnlabError(f"run {run!r} has no depth on frame {from_index if source.depth is None else to_index}"
                               "; static classes are propagated through depth")
        pose = target_from_source
        if pose is None and estimate_pose is None:
            raise BarnlabError("static classes are propagated through the camera pose, and none was given "
                               "(no pose and no pose estimate)")
        if pose is None:
            source_dynamic = np.zeros(source.color.shape[:2], bool)
            for annotation in on_source:
                if motion[annotation.class_name] == "moving":
                    source_dynamic |= annotation.mask()
            pose = estimate_pose(the_run, source, target, source_dynamic, target_dynamic)
        k, scale = the_run.intrinsics, the_run.depth_scale
        unseen = unseen_in_source(target.depth, source.depth, k, scale, pose, warp)
        for annotation in static:
            warped = warp_static_mask(annotation.mask(), source.depth, target.depth, k, scale, pose, warp)
            mask = extend_into_unseen(segmenter, embedding, warped, unseen)
            if mask.any():
                rows.append((annotation.class_name, mask,
                             {**origin(annotation), "method": "depth_warp", "segmenter": segmenter.name,
                              "target_from_source": np.asarray(pose).round(6).tolist()}))
    replaced, created = project.replace_annotations(
        run, to_index, {a.class_name for a in selected}, ("propagated", "model") if overwrite else ("propagated",),
        [(name, mask, "propagated", prompts) for name, mask, prompts in rows])
    return Propagated(created, replaced, skipped, tuple(warnings))
