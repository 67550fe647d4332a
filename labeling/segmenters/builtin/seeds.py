"""The depth seed: where the object probably is from depth alone (surfaces filling a box, under a click, enclosed)."""

from __future__ import annotations

import numpy as np

from labeling.depth_steps import DEPTH_STEP, bends, creases, far_side_of_steps, nearest_fill
from labeling.segmenters.builtin.params import FLOOD_FLAGS, Box, BuiltinParams
from labeling.segmenters.geodesic import colour_steps, distance


def seed_region(p: BuiltinParams, log_depth: np.ndarray | None, surfaces: np.ndarray | None,
                unmeasured: np.ndarray | None,
                lab: np.ndarray, box: Box | None, positive, w: int, h: int, enclosed: bool = False
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Where the object probably is, from depth alone (the surfaces filling the box, and those under clicks
    found in ``surfaces``, the depth without the rails), and what is in front of it. ``enclosed`` reads the
    box as what depth encloses in it (``enclosed_region``, with the wide ``unmeasured`` areas outside) and a lone
    click as the smooth piece under it (``smooth_piece``)."""
    seed, occluders = np.zeros((h, w), bool), np.zeros((h, w), bool)
    if box is not None:
        if log_depth is None:
            seed[box[1]:box[3], box[0]:box[2]] = True
        else:
            seed, occluders = box_surface(p, log_depth, unmeasured, box)
            if enclosed:
                inside, reached = enclosed_region(p, lab, log_depth, unmeasured, box)
                seed = (seed | inside) & ~reached
                occluders |= reached
    for x, y in positive:
        if not seed[int(np.clip(y, 0, h - 1)), int(np.clip(x, 0, w - 1))]:
            seed |= click_surface(p, surfaces, lab, x, y, box, w, h, enclosed)
    return seed, occluders & ~seed


def box_surface(p: BuiltinParams, log_depth: np.ndarray, unmeasured: np.ndarray, box: Box
                ) -> tuple[np.ndarray, np.ndarray]:
    """The depth surfaces that make up the object in a tight box, and those in front of it.

    Surfaces are grown without crossing depth steps from a grid of seeds over
    the box, within the box and a margin around it. The object's surfaces lie in the box; background, floor and
    things in front of the object (a rail) continue into the margin. Surfaces
    with little of themselves in the margin are the object. When they fill too
    little of the box (the object stands on the floor without a depth step),
    the surface touching most box sides is taken, the larger one on a tie, and
    colour has to tell object from floor. Surfaces in front of the object that
    cross the box (into the margin on opposite sides) are occluders, such as
    rails and posts: certain background. Wide areas out of range (``out_of_range``) are no surface.
    """
    import cv2

    h, w = log_depth.shape
    x0, y0, x1, y1 = box
    (rx0, ry0, rx1, ry1), inside = box_window(p, box, w, h)
    roi = log_depth[ry0:ry1, rx0:rx1]
    claimed = out_of_range(unmeasured, (rx0, ry0, rx1, ry1), p.hole * np.count_nonzero(inside))
    kept, fallback, best = np.zeros(roi.shape, bool), inside, (-1, -1)
    for fy in np.linspace(*p.seed_grid):
        for fx in np.linspace(*p.seed_grid):
            x, y = int(x0 - rx0 + fx * (x1 - x0 - 1)), int(y0 - ry0 + fy * (y1 - y0 - 1))
            if claimed[y, x]:
                continue
            region = depth_surface(np.ascontiguousarray(roi), x, y)
            claimed |= region
            part = region & inside
            part_area = np.count_nonzero(part)
            if np.count_nonzero(region) - part_area <= p.spill * part_area:
                kept |= part
            sides = int(part[y0 - ry0].any()) + int(part[y1 - ry0 - 1].any()) + \
                int(part[:, x0 - rx0].any()) + int(part[:, x1 - rx0 - 1].any())
            if (sides, part_area) > best:
                fallback, best = part, (sides, part_area)
    seed = kept if np.count_nonzero(kept) >= p.min_fill * np.count_nonzero(inside) else fallback
    count, labels = cv2.connectedComponents((~far_side_of_steps(roi)).astype(np.uint8), connectivity=4)
    size = np.maximum(np.bincount(labels.ravel(), minlength=count), 1)
    level = np.bincount(labels.ravel(), roi.ravel(), minlength=count) / size
    object_level = float(np.median(roi[seed])) if seed.any() else float(np.median(roi[inside]))
    strips = [labels[:, :x0 - rx0], labels[:, x1 - rx0:], labels[:y0 - ry0], labels[y1 - ry0:]]
    reach = [np.bincount(np.unique(strip), minlength=count) > 0 for strip in strips]
    crossing = (reach[0] & reach[1]) | (reach[2] & reach[3])
    front = crossing & (level < object_level - p.front_steps * DEPTH_STEP)
    front[0] = False  # label 0: the far side of depth steps, no surface
    occluders = np.isin(labels, np.flatnonzero(front)) & inside
    out_seed, out_occluders = np.zeros((h, w), bool), np.zeros((h, w), bool)
    out_seed[ry0:ry1, rx0:rx1], out_occluders[ry0:ry1, rx0:rx1] = seed, occluders
    return out_seed, out_occluders


def out_of_range(unmeasured: np.ndarray, region: Box, min_area: float) -> np.ndarray:
    """The unmeasured areas of ``region`` (connected within it) of at least ``min_area`` pixels that do not
    reach the frame's edge: out of range, what lies behind an object (between a cow's legs). Smaller ones can
    be dropouts on the object itself (dark hair, black cloth) and those at the frame's edge the sensor's blind
    border, where anything can be."""
    import cv2

    h, w = unmeasured.shape
    x0, y0, x1, y1 = region
    _, parts, stats, _ = cv2.connectedComponentsWithStats(unmeasured[y0:y1, x0:x1].astype(np.uint8), connectivity=8)
    wide = stats[:, cv2.CC_STAT_AREA] >= min_area
    for reaches, line in ((x0 == 0, parts[:, 0]), (y0 == 0, parts[0]), (x1 == w, parts[:, -1]), (y1 == h, parts[-1])):
        if reaches:
            wide[line] = False
    wide[0] = False  # label 0: measured
    return wide[parts]


def enclosed_region(p: BuiltinParams, lab: np.ndarray, log_depth: np.ndarray, unmeasured: np.ndarray, box: Box
              ) -> tuple[np.ndarray, np.ndarray]:
    """What a path from outside the box must climb onto to reach (the object), and what it reaches freely.

    The geodesic distance from the box's surroundings and from unmeasured far pixels uses directed costs
    (``entry_costs``): stepping onto something nearer, over a bend or across a colour edge costs, stepping
    behind does not. Things that continue out of the box (a rail, a cow cut by the box, the floor) are
    reached cheaply; the boxed object, ringed by its silhouette, is not.
    """
    h, w = log_depth.shape
    (rx0, ry0, rx1, ry1), in_box = box_window(p, box, w, h)
    roi_depth = log_depth[ry0:ry1, rx0:rx1]
    outside = ~in_box | unmeasured[ry0:ry1, rx0:rx1].astype(bool)
    right, down, left, up = entry_costs(p, lab[ry0:ry1, rx0:rx1], roi_depth)
    near = distance(right, down, outside, left=left, up=up)
    inside, reached = np.zeros((h, w), bool), np.zeros((h, w), bool)
    inside[ry0:ry1, rx0:rx1], reached[ry0:ry1, rx0:rx1] = (near > p.enclosed) & in_box, (near < p.reached) & in_box
    return inside, reached


def entry_costs(p: BuiltinParams, lab: np.ndarray, log_depth: np.ndarray) -> tuple[np.ndarray, ...]:
    """Directed step costs (right, down, left, up) for ``geodesic.distance``: ``entry_spatial`` per step, plus
    ``entry_colour`` per Lab unit above ``colour_floor``, plus, unless the step goes behind (farther by more than
    DEPTH_STEP), ``depth_weight`` per log-depth unit nearer than DEPTH_STEP and ``bend_weight`` per unit of slope
    change along the step above ``bend_floor`` (where a leg meets the floor)."""
    forward, backward = [], []
    for axis, colour, slope_change in zip((1, 0), colour_steps(lab), bends(log_depth, p.bend_smooth)):
        base = p.entry_spatial + p.entry_colour * np.maximum(colour - p.colour_floor, 0.0)
        bend = p.bend_weight * np.maximum(slope_change - p.bend_floor, 0.0)
        step = np.diff(log_depth, axis=axis)  # the next pixel's log depth minus this one's
        for sign, out in ((1.0, forward), (-1.0, backward)):
            rise = -sign * step  # how much nearer the pixel stepped onto is
            out.append((base + np.where(rise < -DEPTH_STEP, 0.0, bend)
                        + p.depth_weight * np.maximum(rise - DEPTH_STEP, 0.0)).astype(np.float32))
    return forward[0], forward[1], backward[0], backward[1]


def click_surface(p: BuiltinParams, log_depth: np.ndarray | None, lab: np.ndarray, x: float, y: float, box: Box | None,
                  w: int, h: int, piece: bool = False) -> np.ndarray:
    """The depth surface under a click, within the box if any, without thin horizontal strips
    (``without_strips``). A surface too large to be one object (a cow
    standing on the floor, silage lying on it) is cut down to the smooth piece under the click (``smooth_piece``), then
    if need be to the part of the click's colour (``colour_region``); a window around the click without depth.
    With ``piece`` and no box, the smooth piece under the click (``smooth_piece``) where it is not too large."""
    bx0, by0, bx1, by1 = box if box is not None else (0, 0, w, h)
    cx, cy = int(np.clip(x, bx0, bx1 - 1)), int(np.clip(y, by0, by1 - 1))
    if piece and log_depth is not None and box is None:
        found = smooth_piece(p, log_depth, cx, cy)
        if p.min_surface <= np.count_nonzero(found) <= p.big_surface * w * h:
            return found
    out = np.zeros((h, w), bool)
    if log_depth is not None:
        out[by0:by1, bx0:bx1] = depth_surface(np.ascontiguousarray(log_depth[by0:by1, bx0:bx1]), cx - bx0, cy - by0)
        out = without_strips(p, out, cx, cy)
        if np.count_nonzero(out) > p.big_surface * w * h:  # cut where it bends, as where legs stand on the floor
            out &= smooth_piece(p, log_depth, cx, cy)
        if np.count_nonzero(out) > p.big_surface * w * h:
            out &= colour_region(p, lab, cx, cy, out)
        if p.min_surface <= np.count_nonzero(out) <= p.big_surface * w * h:
            return out
        out[:] = False
    half = p.click_window * max(w, h)
    x0, y0, x1, y1 = clip_box((cx - half, cy - half, cx + half, cy + half), w, h)
    out[y0:y1, x0:x1] = True
    return out


def depth_surface(log_depth: np.ndarray, x: int, y: int) -> np.ndarray:
    """Pixels connected to (x, y) with no depth step above DEPTH_STEP between neighbours."""
    import cv2

    h, w = log_depth.shape
    flood = np.zeros((h + 2, w + 2), np.uint8)
    cv2.floodFill(log_depth, flood, (x, y), 0, DEPTH_STEP, DEPTH_STEP, FLOOD_FLAGS)
    return flood[1:-1, 1:-1].astype(bool)


def without_strips(p: BuiltinParams, surface: np.ndarray, x: int, y: int) -> np.ndarray:
    """The part of a click's surface that holds the click once strips lower than ``strip`` of the frame's
    height are cut off: the floor seen edge-on, which joins everything that stands on it."""
    import cv2

    height = max(1, round(p.strip * surface.shape[0]))
    tall = cv2.morphologyEx(surface.astype(np.uint8), cv2.MORPH_OPEN, np.ones((height, 1), np.uint8))
    if not tall[y, x]:  # the click is on a strip: that is what was asked for
        return surface
    _, parts = cv2.connectedComponents(tall, connectivity=4)
    return parts == parts[y, x]


def smooth_piece(p: BuiltinParams, log_depth: np.ndarray, x: int, y: int) -> np.ndarray:
    """The smooth piece of surface under (x, y): bounded by depth steps and bends, with the boundary pixels
    next to it; a click on a boundary takes the nearest piece."""
    import cv2

    boundary = far_side_of_steps(log_depth) | creases(log_depth, p.piece_bend, p.bend_smooth)
    _, labels = cv2.connectedComponents((~boundary).astype(np.uint8), connectivity=4)
    if boundary.all():
        return np.zeros(log_depth.shape, bool)
    found = labels == (labels[y, x] or nearest_fill(labels, ~boundary)[y, x])
    band = cv2.dilate(found.astype(np.uint8), np.ones((2 * p.piece_band + 1,) * 2, np.uint8)).astype(bool)
    return found | (band & boundary)


def colour_region(p: BuiltinParams, lab: np.ndarray, x: float, y: float, within: np.ndarray) -> np.ndarray:
    """Pixels of ``within`` connected to the click that share its colour: ``within`` split into two colour
    clusters (k-means), as silage and the concrete it lies on, and the click's cluster taken.

    Smoothing over ``colour_smooth`` pixels evens out texture (silage), and the clusters follow the colours
    the frame has, so stained or wet silage stays whole where a fixed range around the click's colour stops.
    """
    import cv2

    h, w = lab.shape[:2]
    cx, cy = int(np.clip(x, 0, w - 1)), int(np.clip(y, 0, h - 1))
    smooth = cv2.GaussianBlur(lab, (0, 0), p.colour_smooth).astype(np.float32)
    cv2.setRNGSeed(0)  # k-means++ seeds from OpenCV's global RNG: be repeatable
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 20, 0.5)
    _, labels, centres = cv2.kmeans(smooth[within], 2, None, criteria, 2, cv2.KMEANS_PP_CENTERS)
    click = int(np.argmin(np.linalg.norm(centres - smooth[cy, cx], axis=1)))
    same = np.zeros((h, w), np.uint8)
    same[within] = labels.ravel() == click
    same[cy, cx] = 1
    _, parts = cv2.connectedComponents(same, connectivity=4)
    return parts == parts[cy, cx]


def box_window(p: BuiltinParams, box: Box, w: int, h: int) -> tuple[Box, np.ndarray]:
    """The box's working region (the box with a margin, ``roi``) and, within it, the box's pixels."""
    rx0, ry0, rx1, ry1 = region = roi(p, box, (), (), np.zeros((1, 1), bool), w, h)
    in_box = np.zeros((ry1 - ry0, rx1 - rx0), bool)
    in_box[box[1] - ry0:box[3] - ry0, box[0] - rx0:box[2] - rx0] = True
    return region, in_box


def roi(p: BuiltinParams, box: Box | None, positive, negative, seed: np.ndarray, w: int, h: int) -> Box:
    """The working region: the box, the seed and the clicks, with a margin of background."""
    xs, ys = [], []
    if box is not None:
        xs += [box[0], box[2]]
        ys += [box[1], box[3]]
    if seed.any():
        rows, cols = np.nonzero(seed)
        xs += [cols.min(), cols.max() + 1]
        ys += [rows.min(), rows.max() + 1]
    for x, y in (*positive, *negative):
        xs += [x, x + 1]
        ys += [y, y + 1]
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    margin = max(p.roi_margin, p.roi_margin_share * max(x1 - x0, y1 - y0))
    return clip_box((x0 - margin, y0 - margin, x1 + margin, y1 + margin), w, h)


def clip_box(box: tuple[float, float, float, float], w: int, h: int) -> Box:
    x0, x1 = sorted((box[0], box[2]))
    y0, y1 = sorted((box[1], box[3]))
    x0, y0 = int(np.clip(np.floor(x0), 0, w - 1)), int(np.clip(np.floor(y0), 0, h - 1))
    return x0, y0, int(np.clip(np.ceil(x1), x0 + 1, w)), int(np.clip(np.ceil(y1), y0 + 1, h))
