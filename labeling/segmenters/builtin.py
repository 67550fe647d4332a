"""The built-in segmenter: GrabCut on colour plus depth, seeded by the prompts; needs no model file.

``embed`` downsizes the frame once to 480 px (Lab colour, log depth without
holes and where it was unmeasured), finds the neck rails and their posts, and keeps the full-size grey image.
``propose`` first finds where the object probably is from depth alone: the
depth surfaces (regions without depth steps) that fill the box, or the surface
under a click (seen through the rails, without the floor strips seen edge-on that
join everything standing on them, and cut down to the smooth piece under the
click, then to the click's colour cluster, when it is too large). Rails
are certain background unless clicked. The second choice for a first prompt
reads a box as what depth encloses in it and a click as its smooth piece.
It then runs OpenCV's GrabCut in a region around the prompts on a three-channel
feature image (the region's two main colour axes and its depth), so a depth
step is as strong an edge as a colour edge and the colour models also see how
far each pixel is. The trimap: outside the box certain background, the depth
seed probable foreground, a disk at each click certain and the similar-looking
area around it probable. ``previous`` replaces the depth seed with the last
mask, so extra clicks refine it: each click the last mask disagrees with first
changes the region geodesically near it (in colour and depth), which GrabCut
keeps; with a box, the mask changes only near the clicks. At the frame's size a
guided filter snaps the mask's edge to the image's edges.
"""

from __future__ import annotations

import numpy as np

from labeling.depth_steps import DEPTH_STEP, bends, creases, far_side_of_steps, nearest_fill
from labeling.run import Frame
from labeling.segmenters.base import Embedding, Prompts, Proposal
from labeling.segmenters.geodesic import colour_steps, distance, step_costs

Box = tuple[int, int, int, int]  # x0, y0, x1, y1 (exclusive) in working pixels
FAR = 1.5  # wide unmeasured areas (out of range) are placed this many times beyond the farthest measurement
DEPTH_LEVELS = 6.0  # grey levels of the depth feature per DEPTH_STEP
SPILL = 0.5  # an object's surface has at most this much of its area in the margin around its box
HOLE = 0.15  # an unmeasured area inside the frame this large (share of the box) is out of range, not the object
MIN_FILL = 0.25  # the kept surfaces must fill this much of the box
BIG_SURFACE = 0.3  # a surface under a click larger than this share of the frame is more than the object
STRIP = 0.045  # parts of a click's surface lower than this share of the frame's height are floor seen edge-on
COLOUR_SMOOTH = 4.0  # a colour region is found in Lab smoothed over this sigma
CLICK_RADIUS = 0.01  # radius of the certain disk at a click, as a share of the region size
SIMILAR = 6  # largest feature step between neighbouring pixels of the similar-looking area around a click
EDGE = 2  # width of the region's edge that is background when there is no box
LOST_SEED = 0.3  # when GrabCut keeps less of the seed than this, it failed and the seed is taken
LOCAL = 4.0  # with a box, refining changes the mask only this many times a click's reach around it
SMALL_SURFACE = 0.03  # a positive click's depth surface up to this share of the frame is added whole (near it)
GROW = 3.0  # a positive click adds what lies geodesically within this many times its distance to the mask
GROW_NEGATIVE = 6.0  # without positive clicks, a negative click competes with the mask beyond this many times its reach
CERTAIN_REMOVAL = 1.5  # what a negative click removes is certainly background within this many times its reach
COLOUR_WEIGHT, COLOUR_FLOOR = 0.5, 3.0  # geodesic cost per Lab unit of colour change above the floor
DEPTH_WEIGHT, DEPTH_FLOOR = 1000.0, 0.012  # geodesic cost per log-depth unit of depth change above the floor
GUIDE_RADIUS, GUIDE_EPS = 3, 1e-4  # the guided filter's window radius (frame pixels) and regularisation
ENTRY_SPATIAL, ENTRY_COLOUR = 0.05, 0.3  # the enclosed reading: cost per step into the box, per Lab unit
BEND_WEIGHT, BEND_FLOOR, BEND_SMOOTH = 3000.0, 0.002, 1.5  # cost per unit of log-depth slope change, its floor, blur
ENCLOSED, REACHED = 7.0, 5.0  # the enclosed reading: seed beyond this path cost, certain background below that
ENCLOSED_ITERATIONS = 2  # GrabCut rounds for the enclosed reading, whose seed is the better part of the answer
RAIL_REACH, RAIL_STEP = (3, 6, 10, 14), 0.04  # rails: px to the sides that are farther, by this log depth
RAIL_LENGTH, POST_LENGTH = 0.2, 0.12  # a rail runs straight over this share of the width, a post of the height
PIECE_BEND, PIECE_BAND = 0.004, 3  # a click's piece ends at this slope change; boundary px this near join it
LOGIT = 4.0  # magnitude of the low-res logits handed back as ``previous``


class BuiltinSegmenter:
    """Colour- and depth-aware GrabCut. ``work_side`` is the longest side of the working image."""

    name = "builtin"
    cache_key = "builtin-5"  # bump when ``embed`` changes what it stores

    def __init__(self, work_side: int = 480, iterations: int = 4):
        self.work_side = work_side
        self.iterations = iterations

    def embed(self, frame: Frame) -> Embedding:
        import cv2

        h, w = frame.color.shape[:2]
        scale = min(1.0, self.work_side / max(h, w))
        size = (max(1, round(w * scale)), max(1, round(h * scale)))
        lab = cv2.cvtColor(cv2.resize(frame.color, size, interpolation=cv2.INTER_AREA), cv2.COLOR_RGB2LAB)
        arrays = {"lab": lab, "grey": cv2.cvtColor(frame.color, cv2.COLOR_RGB2GRAY)}
        if frame.depth is not None and np.any(frame.depth):
            depth, arrays["unmeasured"] = _filled_depth(cv2.resize(frame.depth, size, interpolation=cv2.INTER_NEAREST))
            arrays["log_depth"] = np.log(depth).astype(np.float32)
            arrays["rails"] = _rails(arrays["log_depth"])
        return Embedding(self.name, (h, w), arrays)

    def propose(self, embedding: Embedding, prompts: Prompts, previous: Proposal | None = None) -> Proposal:
        import cv2

        h, w = embedding.image_size
        lab = embedding.arrays["lab"]
        log_depth = embedding.arrays.get("log_depth")
        wh, ww = lab.shape[:2]
        sx, sy = ww / w, wh / h
        positive = [(x * sx, y * sy) for x, y in prompts.positive]
        negative = [(x * sx, y * sy) for x, y in prompts.negative]
        box = None if prompts.box is None else _clip_box(
            (prompts.box[0] * sx, prompts.box[1] * sy, prompts.box[2] * sx, prompts.box[3] * sy), ww, wh)
        rails = _unclicked(embedding.arrays.get("rails"), positive, wh, ww)
        # for clicks, the depth behind the rails (each rail pixel takes the nearest depth beside it): a cow the
        # rail crosses is one surface
        surfaces = None if log_depth is None else nearest_fill(log_depth, ~rails)
        seed, occluders, edited, choices, enclosed = None, np.zeros((wh, ww), bool), None, 1, False
        if previous is not None and previous.low_res_logits is not None:
            seed = cv2.resize(previous.low_res_logits.astype(np.float32), (ww, wh)) > 0
        if seed is None or not seed.any():
            if box is None and not positive:
                return Proposal(np.zeros((h, w), bool), 0.0, np.full((wh, ww), -LOGIT, np.float32))
            choices = 1 if log_depth is None else 2  # the second reading: what depth encloses
            enclosed = prompts.choice % choices == 1
            seed, occluders = _seed_region(log_depth, surfaces, embedding.arrays.get("unmeasured"), lab, box,
                                           positive, ww, wh, enclosed)
        else:
            edited = _edited(seed, lab, surfaces, positive, negative)
            if edited is not None:
                seed = edited[0]

        seed &= ~rails
        occluders |= rails
        x0, y0, x1, y1 = _roi(box, positive, negative, seed, ww, wh)
        local = lambda pts: [(x - x0, y - y0) for x, y in pts]  # noqa: E731
        lbox = None if box is None else (box[0] - x0, box[1] - y0, box[2] - x0, box[3] - y0)
        seed = seed[y0:y1, x0:x1]
        feat = _features(lab[y0:y1, x0:x1], None if log_depth is None else log_depth[y0:y1, x0:x1], seed)
        trimap = _trimap(feat, lbox, local(positive), local(negative), seed, occluders[y0:y1, x0:x1],
                         grow_clicks=edited is None)
        if box is None:  # without a box the object ends inside the region: its edges inside the frame are background
            for inner, edge in ((y0 > 0, np.s_[:EDGE]), (y1 < wh, np.s_[-EDGE:]),
                                (x0 > 0, np.s_[:, :EDGE]), (x1 < ww, np.s_[:, -EDGE:])):
                if inner:
                    trimap[edge] = cv2.GC_BGD
        initial = np.isin(trimap, (cv2.GC_FGD, cv2.GC_PR_FGD))
        fg = initial
        if initial.any() and not initial.all():
            bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
            cv2.setRNGSeed(0)  # GrabCut seeds its colour models by k-means on OpenCV's global RNG: be repeatable
            try:
                iterations = ENCLOSED_ITERATIONS if enclosed else self.iterations
                cv2.grabCut(feat, trimap, None, bgd, fgd, iterations, cv2.GC_INIT_WITH_MASK)
                fg = np.isin(trimap, (cv2.GC_FGD, cv2.GC_PR_FGD))
            except cv2.error:  # a colour model with too few samples: keep the seed
                pass
        if np.count_nonzero(fg & seed) < LOST_SEED * np.count_nonzero(seed):  # colour models collapsed
            fg = initial
        if edited is not None:  # the regions around the clicks stay as the clicks say
            fg = (fg | edited[1][y0:y1, x0:x1]) & ~edited[2][y0:y1, x0:x1]
        fg = _keep_prompted(fg, local(positive))

        work = np.zeros((wh, ww), bool)
        work[y0:y1, x0:x1] = fg
        if edited is not None and box is not None:  # a boxed mask is good already: clicks change it near them
            work = np.where(edited[3], work, edited[0])
        work &= ~rails
        return _proposal(work, embedding.arrays.get("grey"), h, w, _agreement(fg, initial), choices,
                         int(enclosed))


def _proposal(work: np.ndarray, grey: np.ndarray | None, h: int, w: int, score: float, choices: int,
              choice: int) -> Proposal:
    """The working-size mask as a proposal at the frame's size, with smooth logits to refine from.

    At the frame's size the mask's edge snaps to the grey image's edges (a guided filter), where there is one.
    """
    import cv2

    logits = (cv2.GaussianBlur(work.astype(np.float32), (0, 0), 0.7) * 2.0 - 1.0) * LOGIT
    soft = cv2.resize(logits, (w, h), interpolation=cv2.INTER_LINEAR)
    if grey is None:
        return Proposal(soft > 0, score, logits, choices, choice)
    mask = _guided_filter(grey.astype(np.float32) / 255.0, 1.0 / (1.0 + np.exp(-soft)), GUIDE_RADIUS, GUIDE_EPS) > 0.5
    work_size = (logits.shape[1], logits.shape[0])  # the logits follow the snapped mask, so clicks refine what is shown
    logits = (cv2.resize(mask.astype(np.float32), work_size, interpolation=cv2.INTER_AREA) * 2.0 - 1.0) * LOGIT
    return Proposal(mask, score, logits, choices, choice)


def _guided_filter(guide: np.ndarray, values: np.ndarray, radius: int, eps: float) -> np.ndarray:
    """``values`` smoothed within windows of ``radius`` but keeping the edges of ``guide`` (He et al. 2010)."""
    import cv2

    mean = lambda a: cv2.boxFilter(a, -1, (2 * radius + 1, 2 * radius + 1))  # noqa: E731
    mean_guide, mean_values = mean(guide), mean(values)
    slope = (mean(guide * values) - mean_guide * mean_values) / (mean(guide * guide) - mean_guide ** 2 + eps)
    return mean(slope) * guide + mean(mean_values - slope * mean_guide)


def _edited(mask: np.ndarray, lab: np.ndarray, log_depth: np.ndarray | None, positive, negative
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """The previous mask changed around each click it disagrees with, what was added, what certainly
    removed and the neighbourhood of the clicks (LOCAL times their reach); None when the mask agrees with
    all clicks.

    Distances are geodesic on colour and depth (labeling.segmenters.geodesic), so the changed region
    looks and lies like the click. A positive click adds what is nearer to it than GROW times its
    distance to the mask, and the depth surface under it where that is small (a leg); a negative click
    removes the part of the mask nearer to it than to any positive click (for certain within CERTAIN_REMOVAL
    times its reach; GrabCut may take back the rest where it fits the object, as the legs of a cow whose
    floor was clicked away): each changes about as much as the error it marks.
    """
    import cv2

    h, w = mask.shape
    pixel = lambda p: (int(np.clip(round(p[1]), 0, h - 1)), int(np.clip(round(p[0]), 0, w - 1)))  # noqa: E731
    new = [(pixel(p), True) for p in positive if not mask[pixel(p)]] + \
          [(pixel(p), False) for p in negative if mask[pixel(p)]]
    if not new:
        return None
    right, down = step_costs(lab, log_depth, COLOUR_WEIGHT, COLOUR_FLOOR, DEPTH_WEIGHT, DEPTH_FLOOR)
    mask, added, removed = mask.copy(), np.zeros_like(mask), np.zeros_like(mask)
    near_clicks = np.zeros((h, w), np.uint8)
    for (y, x), is_positive in new:
        same = ~mask if is_positive else mask
        # the distance to the other side; the frame's edge is none
        reach = max(float(cv2.distanceTransform(np.pad(same, 1, mode="edge").astype(np.uint8), cv2.DIST_L2, 5)
                          [1 + y, 1 + x]), 1.0)
        limit = GROW * reach if is_positive else float(h + w)
        y0, y1 = max(0, int(y - limit)), min(h, int(y + limit) + 1)
        x0, x1 = max(0, int(x - limit)), min(w, int(x + limit) + 1)
        seeds = np.zeros((y1 - y0, x1 - x0), bool)
        seeds[y - y0, x - x0] = True
        roi_right, roi_down = right[y0:y1, x0:x1 - 1], down[y0:y1 - 1, x0:x1]
        near = distance(roi_right, roi_down, seeds)
        region = (near < limit) & same[y0:y1, x0:x1]
        if is_positive and log_depth is not None:  # a small surface under the click (a leg, a head) joins whole
            found = _click_surface(log_depth, lab, x, y, None, w, h)
            if np.count_nonzero(found) <= SMALL_SURFACE * h * w:
                region |= found[y0:y1, x0:x1] & same[y0:y1, x0:x1]
        others = np.zeros_like(seeds)
        for px, py in (negative if is_positive else positive):
            oy, ox = pixel((px, py))
            if y0 <= oy < y1 and x0 <= ox < x1:
                others[oy - y0, ox - x0] = True
        if not is_positive and not positive:  # without positive clicks the mask far from the click competes
            rows, cols = np.ogrid[y0:y1, x0:x1]
            others |= mask[y0:y1, x0:x1] & ((rows - y) ** 2 + (cols - x) ** 2 > (GROW_NEGATIVE * reach) ** 2)
        if others.any():
            region &= near < distance(roi_right, roi_down, others)
        certain = region
        if not is_positive:  # far from the click, GrabCut may keep what fits the object (legs on a clicked floor)
            rows, cols = np.ogrid[y0:y1, x0:x1]
            certain = region & ((rows - y) ** 2 + (cols - x) ** 2 <= (CERTAIN_REMOVAL * reach) ** 2)
        (added if is_positive else removed)[y0:y1, x0:x1] |= certain
        (removed if is_positive else added)[y0:y1, x0:x1] &= ~region
        window = mask[y0:y1, x0:x1]
        window[:] = (window | region) if is_positive else (window & ~region)
        cv2.circle(near_clicks, (x, y), int(np.ceil(LOCAL * reach)), 1, -1)
    return mask, added, removed, near_clicks.astype(bool) | added | removed


def _rails(log_depth: np.ndarray) -> np.ndarray:
    """Neck rails and the posts holding them: thin things in front of what lies on both sides of them
    (within RAIL_REACH pixels, by more than RAIL_STEP in log depth) that run straight across much of the
    frame (RAIL_LENGTH of its width), with the upright ones (POST_LENGTH of its height) that meet them.
    Legs are thin and in front too, but short and not joined to a rail."""
    import cv2

    h, w = log_depth.shape
    pad = max(RAIL_REACH)
    padded = np.pad(log_depth, pad, mode="edge")
    farther = lambda dy, dx: padded[pad + dy:pad + dy + h, pad + dx:pad + dx + w] - log_depth > RAIL_STEP  # noqa: E731
    thin = np.zeros((h, w), bool)
    for reach in RAIL_REACH:
        for dy, dx in ((reach, 0), (0, reach)):
            thin |= farther(dy, dx) & farther(-dy, -dx)
    thin = cv2.morphologyEx(thin.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    rails = cv2.morphologyEx(thin, cv2.MORPH_OPEN, np.ones((1, max(1, int(RAIL_LENGTH * w))), np.uint8))
    _, uprights = cv2.connectedComponents(
        cv2.morphologyEx(thin, cv2.MORPH_OPEN, np.ones((max(1, int(POST_LENGTH * h)), 1), np.uint8)))
    meeting = np.unique(uprights[cv2.dilate(rails, np.ones((5, 5), np.uint8)).astype(bool)])
    return rails.astype(bool) | np.isin(uprights, meeting[meeting > 0])


def _unclicked(rails: np.ndarray | None, positive, h: int, w: int) -> np.ndarray:
    """The rails, less any rail a positive click is on (then the rail is what the user wants)."""
    import cv2

    if rails is None or not rails.any():
        return np.zeros((h, w), bool)
    rails = rails.astype(bool)
    _, parts = cv2.connectedComponents(rails.astype(np.uint8), connectivity=8)
    clicked = {parts[int(np.clip(y, 0, h - 1)), int(np.clip(x, 0, w - 1))] for x, y in positive} - {0}
    return rails & ~np.isin(parts, list(clicked)) if clicked else rails


def _agreement(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else 0.0


def _filled_depth(depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Depth as float32 without holes (wide unmeasured areas become far, specks take the nearest depth),
    and what became far (the wide areas and the specks beside them)."""
    import cv2

    depth = depth.astype(np.float32)
    holes = depth == 0
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
    wide = cv2.morphologyEx(holes.astype(np.uint8), cv2.MORPH_OPEN, kernel).astype(bool)
    far = FAR * depth.max()
    depth[wide] = far
    filled = nearest_fill(depth, ~holes | wide)
    return filled, filled == far


def _clip_box(box: tuple[float, float, float, float], w: int, h: int) -> Box:
    x0, x1 = sorted((box[0], box[2]))
    y0, y1 = sorted((box[1], box[3]))
    x0, y0 = int(np.clip(np.floor(x0), 0, w - 1)), int(np.clip(np.floor(y0), 0, h - 1))
    return x0, y0, int(np.clip(np.ceil(x1), x0 + 1, w)), int(np.clip(np.ceil(y1), y0 + 1, h))


def _roi(box: Box | None, positive, negative, seed: np.ndarray, w: int, h: int) -> Box:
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
    margin = max(4.0, 0.1 * max(x1 - x0, y1 - y0))
    return _clip_box((x0 - margin, y0 - margin, x1 + margin, y1 + margin), w, h)


def _box_window(box: Box, w: int, h: int) -> tuple[Box, np.ndarray]:
    """The box's working region (the box with a margin, ``_roi``) and, within it, the box's pixels."""
    rx0, ry0, rx1, ry1 = region = _roi(box, (), (), np.zeros((1, 1), bool), w, h)
    in_box = np.zeros((ry1 - ry0, rx1 - rx0), bool)
    in_box[box[1] - ry0:box[3] - ry0, box[0] - rx0:box[2] - rx0] = True
    return region, in_box


def _seed_region(log_depth: np.ndarray | None, surfaces: np.ndarray | None, unmeasured: np.ndarray | None,
                 lab: np.ndarray, box: Box | None, positive, w: int, h: int, enclosed: bool = False
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Where the object probably is, from depth alone (the surfaces filling the box, and those under clicks
    found in ``surfaces``, the depth without the rails), and what is in front of it. ``enclosed`` reads the
    box as what depth encloses in it (``_enclosed``, with the wide ``unmeasured`` areas outside) and a lone
    click as the smooth piece under it (``_piece``)."""
    seed, occluders = np.zeros((h, w), bool), np.zeros((h, w), bool)
    if box is not None:
        if log_depth is None:
            seed[box[1]:box[3], box[0]:box[2]] = True
        else:
            seed, occluders = _box_surface(log_depth, unmeasured, box)
            if enclosed:
                inside, reached = _enclosed(lab, log_depth, unmeasured, box)
                seed = (seed | inside) & ~reached
                occluders |= reached
    for x, y in positive:
        if not seed[int(np.clip(y, 0, h - 1)), int(np.clip(x, 0, w - 1))]:
            seed |= _click_surface(surfaces, lab, x, y, box, w, h, enclosed)
    return seed, occluders & ~seed


def _enclosed(lab: np.ndarray, log_depth: np.ndarray, unmeasured: np.ndarray, box: Box
              ) -> tuple[np.ndarray, np.ndarray]:
    """What a path from outside the box must climb onto to reach (the object), and what it reaches freely.

    The geodesic distance from the box's surroundings and from unmeasured far pixels uses directed costs
    (``_entry_costs``): stepping onto something nearer, over a bend or across a colour edge costs, stepping
    behind does not. Things that continue out of the box (a rail, a cow cut by the box, the floor) are
    reached cheaply; the boxed object, ringed by its silhouette, is not.
    """
    h, w = log_depth.shape
    (rx0, ry0, rx1, ry1), in_box = _box_window(box, w, h)
    roi_depth = log_depth[ry0:ry1, rx0:rx1]
    outside = ~in_box | unmeasured[ry0:ry1, rx0:rx1].astype(bool)
    right, down, left, up = _entry_costs(lab[ry0:ry1, rx0:rx1], roi_depth)
    near = distance(right, down, outside, left=left, up=up)
    inside, reached = np.zeros((h, w), bool), np.zeros((h, w), bool)
    inside[ry0:ry1, rx0:rx1], reached[ry0:ry1, rx0:rx1] = (near > ENCLOSED) & in_box, (near < REACHED) & in_box
    return inside, reached


def _entry_costs(lab: np.ndarray, log_depth: np.ndarray) -> tuple[np.ndarray, ...]:
    """Directed step costs (right, down, left, up) for ``geodesic.distance``: ENTRY_SPATIAL per step, plus
    ENTRY_COLOUR per Lab unit above COLOUR_FLOOR, plus, unless the step goes behind (farther by more than
    DEPTH_STEP), DEPTH_WEIGHT per log-depth unit nearer than DEPTH_STEP and BEND_WEIGHT per unit of slope
    change along the step above BEND_FLOOR (where a leg meets the floor)."""
    forward, backward = [], []
    for axis, colour, slope_change in zip((1, 0), colour_steps(lab), bends(log_depth, BEND_SMOOTH)):
        base = ENTRY_SPATIAL + ENTRY_COLOUR * np.maximum(colour - COLOUR_FLOOR, 0.0)
        bend = BEND_WEIGHT * np.maximum(slope_change - BEND_FLOOR, 0.0)
        step = np.diff(log_depth, axis=axis)  # the next pixel's log depth minus this one's
        for sign, out in ((1.0, forward), (-1.0, backward)):
            rise = -sign * step  # how much nearer the pixel stepped onto is
            out.append((base + np.where(rise < -DEPTH_STEP, 0.0, bend)
                        + DEPTH_WEIGHT * np.maximum(rise - DEPTH_STEP, 0.0)).astype(np.float32))
    return forward[0], forward[1], backward[0], backward[1]


def _surface(log_depth: np.ndarray, x: int, y: int) -> np.ndarray:
    """Pixels connected to (x, y) with no depth step above DEPTH_STEP between neighbours."""
    import cv2

    h, w = log_depth.shape
    flood = np.zeros((h + 2, w + 2), np.uint8)
    cv2.floodFill(log_depth, flood, (x, y), 0, DEPTH_STEP, DEPTH_STEP, 4 | cv2.FLOODFILL_MASK_ONLY | (1 << 8))
    return flood[1:-1, 1:-1].astype(bool)


def _click_surface(log_depth: np.ndarray | None, lab: np.ndarray, x: float, y: float, box: Box | None,
                   w: int, h: int, piece: bool = False) -> np.ndarray:
    """The depth surface under a click, within the box if any, without thin horizontal strips
    (``_without_strips``). A surface too large to be one object (a cow
    standing on the floor, silage lying on it) is cut down to the smooth piece under the click (``_piece``), then
    if need be to the part of the click's colour (``_colour_region``); a window around the click without depth.
    With ``piece`` and no box, the smooth piece under the click (``_piece``) where it is not too large."""
    bx0, by0, bx1, by1 = box if box is not None else (0, 0, w, h)
    cx, cy = int(np.clip(x, bx0, bx1 - 1)), int(np.clip(y, by0, by1 - 1))
    if piece and log_depth is not None and box is None:
        found = _piece(log_depth, cx, cy)
        if 9 <= np.count_nonzero(found) <= BIG_SURFACE * w * h:
            return found
    out = np.zeros((h, w), bool)
    if log_depth is not None:
        out[by0:by1, bx0:bx1] = _surface(np.ascontiguousarray(log_depth[by0:by1, bx0:bx1]), cx - bx0, cy - by0)
        out = _without_strips(out, cx, cy)
        if np.count_nonzero(out) > BIG_SURFACE * w * h:  # cut where it bends, as where legs stand on the floor
            out &= _piece(log_depth, cx, cy)
        if np.count_nonzero(out) > BIG_SURFACE * w * h:
            out &= _colour_region(lab, cx, cy, out)
        if 9 <= np.count_nonzero(out) <= BIG_SURFACE * w * h:
            return out
        out[:] = False
    half = 0.1 * max(w, h)
    x0, y0, x1, y1 = _clip_box((cx - half, cy - half, cx + half, cy + half), w, h)
    out[y0:y1, x0:x1] = True
    return out


def _without_strips(surface: np.ndarray, x: int, y: int) -> np.ndarray:
    """The part of a click's surface that holds the click once strips lower than STRIP of the frame's
    height are cut off: the floor seen edge-on, which joins everything that stands on it."""
    import cv2

    height = max(1, round(STRIP * surface.shape[0]))
    tall = cv2.morphologyEx(surface.astype(np.uint8), cv2.MORPH_OPEN, np.ones((height, 1), np.uint8))
    if not tall[y, x]:  # the click is on a strip: that is what was asked for
        return surface
    _, parts = cv2.connectedComponents(tall, connectivity=4)
    return parts == parts[y, x]


def _piece(log_depth: np.ndarray, x: int, y: int) -> np.ndarray:
    """The smooth piece of surface under (x, y): bounded by depth steps and bends, with the boundary pixels
    next to it; a click on a boundary takes the nearest piece."""
    import cv2

    boundary = far_side_of_steps(log_depth) | creases(log_depth, PIECE_BEND, BEND_SMOOTH)
    _, labels = cv2.connectedComponents((~boundary).astype(np.uint8), connectivity=4)
    if boundary.all():
        return np.zeros(log_depth.shape, bool)
    found = labels == (labels[y, x] or nearest_fill(labels, ~boundary)[y, x])
    band = cv2.dilate(found.astype(np.uint8), np.ones((2 * PIECE_BAND + 1,) * 2, np.uint8)).astype(bool)
    return found | (band & boundary)


def _box_surface(log_depth: np.ndarray, unmeasured: np.ndarray, box: Box) -> tuple[np.ndarray, np.ndarray]:
    """The depth surfaces that make up the object in a tight box, and those in front of it.

    Surfaces are grown without crossing depth steps from a grid of seeds over
    the box, within the box and a margin around it. The object's surfaces lie in the box; background, floor and
    things in front of the object (a rail) continue into the margin. Surfaces
    with little of themselves in the margin are the object. When they fill too
    little of the box (the object stands on the floor without a depth step),
    the surface touching most box sides is taken, the larger one on a tie, and
    colour has to tell object from floor. Surfaces in front of the object that
    cross the box (into the margin on opposite sides) are occluders, such as
    rails and posts: certain background. Wide areas out of range (``_out_of_range``) are no surface.
    """
    import cv2

    h, w = log_depth.shape
    x0, y0, x1, y1 = box
    (rx0, ry0, rx1, ry1), inside = _box_window(box, w, h)
    roi = log_depth[ry0:ry1, rx0:rx1]
    claimed = _out_of_range(unmeasured, (rx0, ry0, rx1, ry1), HOLE * np.count_nonzero(inside))
    kept, fallback, best = np.zeros(roi.shape, bool), inside, (-1, -1)
    for fy in np.linspace(0.1, 0.9, 5):
        for fx in np.linspace(0.1, 0.9, 5):
            x, y = int(x0 - rx0 + fx * (x1 - x0 - 1)), int(y0 - ry0 + fy * (y1 - y0 - 1))
            if claimed[y, x]:
                continue
            region = _surface(np.ascontiguousarray(roi), x, y)
            claimed |= region
            part = region & inside
            part_area = np.count_nonzero(part)
            if np.count_nonzero(region) - part_area <= SPILL * part_area:
                kept |= part
            sides = int(part[y0 - ry0].any()) + int(part[y1 - ry0 - 1].any()) + \
                int(part[:, x0 - rx0].any()) + int(part[:, x1 - rx0 - 1].any())
            if (sides, part_area) > best:
                fallback, best = part, (sides, part_area)
    seed = kept if np.count_nonzero(kept) >= MIN_FILL * np.count_nonzero(inside) else fallback
    count, labels = cv2.connectedComponents((~far_side_of_steps(roi)).astype(np.uint8), connectivity=4)
    size = np.maximum(np.bincount(labels.ravel(), minlength=count), 1)
    level = np.bincount(labels.ravel(), roi.ravel(), minlength=count) / size
    object_level = float(np.median(roi[seed])) if seed.any() else float(np.median(roi[inside]))
    strips = [labels[:, :x0 - rx0], labels[:, x1 - rx0:], labels[:y0 - ry0], labels[y1 - ry0:]]
    reach = [np.bincount(np.unique(strip), minlength=count) > 0 for strip in strips]
    crossing = (reach[0] & reach[1]) | (reach[2] & reach[3])
    front = crossing & (level < object_level - 2 * DEPTH_STEP)
    front[0] = False  # label 0: the far side of depth steps, no surface
    occluders = np.isin(labels, np.flatnonzero(front)) & inside
    out_seed, out_occluders = np.zeros((h, w), bool), np.zeros((h, w), bool)
    out_seed[ry0:ry1, rx0:rx1], out_occluders[ry0:ry1, rx0:rx1] = seed, occluders
    return out_seed, out_occluders


def _out_of_range(unmeasured: np.ndarray, region: Box, min_area: float) -> np.ndarray:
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


def _features(lab: np.ndarray, log_depth: np.ndarray | None, seed: np.ndarray) -> np.ndarray:
    """uint8 H×W×3: the region's two main Lab axes stretched to 0-255, and its depth around the seed's.

    DEPTH_STEP of depth spans DEPTH_LEVELS grey levels, so a depth step is as strong an edge as a colour edge.
    """
    pixels = lab.reshape(-1, 3).astype(np.float32)
    centred = pixels - pixels.mean(axis=0)
    _, vectors = np.linalg.eigh(np.cov(centred.T) + 1e-3 * np.eye(3))
    axes = centred @ vectors[:, ::-1][:, :2]
    out = np.empty((pixels.shape[0], 3), np.uint8)
    for i in range(2):
        lo, hi = np.percentile(axes[:, i], (1, 99))
        out[:, i] = np.clip((axes[:, i] - lo) * (255.0 / max(hi - lo, 1e-6)), 0, 255)
    if log_depth is None:
        out[:, 2] = out[:, 0]
    else:
        level = float(np.median(log_depth[seed] if seed.any() else log_depth))
        out[:, 2] = np.clip(128 + (log_depth.reshape(-1) - level) * (DEPTH_LEVELS / DEPTH_STEP), 0, 255)
    return out.reshape(lab.shape[0], lab.shape[1], 3)


def _trimap(feat: np.ndarray, box: Box | None, positive, negative, seed: np.ndarray,
            occluders: np.ndarray, grow_clicks: bool) -> np.ndarray:
    """GrabCut's seed mask: outside the box and occluders certain background, the seed probable
    foreground, clicks on top (with the similar-looking area around them when ``grow_clicks``)."""
    import cv2

    trimap = np.full(feat.shape[:2], cv2.GC_PR_BGD, np.uint8)
    if box is not None:
        trimap[:] = cv2.GC_BGD
        trimap[box[1]:box[3], box[0]:box[2]] = cv2.GC_PR_BGD
    trimap[(trimap != cv2.GC_BGD) & seed] = cv2.GC_PR_FGD
    trimap[occluders] = cv2.GC_BGD
    radius = max(1, round(CLICK_RADIUS * max(feat.shape[:2])))
    for points, probable, certain in ((positive, cv2.GC_PR_FGD, cv2.GC_FGD), (negative, cv2.GC_PR_BGD, cv2.GC_BGD)):
        for x, y in points if grow_clicks else ():
            trimap[_similar_region(feat, x, y)] = probable
        for x, y in points:
            cv2.circle(trimap, (int(round(x)), int(round(y))), radius, int(certain), -1)
    return trimap


def _colour_region(lab: np.ndarray, x: float, y: float, within: np.ndarray) -> np.ndarray:
    """Pixels of ``within`` connected to the click that share its colour: ``within`` split into two colour
    clusters (k-means), as silage and the concrete it lies on, and the click's cluster taken.

    Smoothing over COLOUR_SMOOTH pixels evens out texture (silage), and the clusters follow the colours
    the frame has, so stained or wet silage stays whole where a fixed range around the click's colour stops.
    """
    import cv2

    h, w = lab.shape[:2]
    cx, cy = int(np.clip(x, 0, w - 1)), int(np.clip(y, 0, h - 1))
    smooth = cv2.GaussianBlur(lab, (0, 0), COLOUR_SMOOTH).astype(np.float32)
    cv2.setRNGSeed(0)  # k-means++ seeds from OpenCV's global RNG: be repeatable
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 20, 0.5)
    _, labels, centres = cv2.kmeans(smooth[within], 2, None, criteria, 2, cv2.KMEANS_PP_CENTERS)
    click = int(np.argmin(np.linalg.norm(centres - smooth[cy, cx], axis=1)))
    same = np.zeros((h, w), np.uint8)
    same[within] = labels.ravel() == click
    same[cy, cx] = 1
    _, parts = cv2.connectedComponents(same, connectivity=4)
    return parts == parts[cy, cx]


def _similar_region(feat: np.ndarray, x: float, y: float) -> np.ndarray:
    """Pixels connected to the click through small steps in the feature image."""
    import cv2

    h, w = feat.shape[:2]
    seed = (int(np.clip(x, 0, w - 1)), int(np.clip(y, 0, h - 1)))
    flood = np.zeros((h + 2, w + 2), np.uint8)
    step = (SIMILAR,) * 3
    cv2.floodFill(feat.copy(), flood, seed, (0, 0, 0), step, step, 4 | cv2.FLOODFILL_MASK_ONLY | (1 << 8))
    return flood[1:-1, 1:-1].astype(bool)


def _keep_prompted(fg: np.ndarray, positive) -> np.ndarray:
    """Keep the connected parts holding a positive click or the largest, and parts at least a fifth its size."""
    import cv2

    count, labels, stats, _ = cv2.connectedComponentsWithStats(fg.astype(np.uint8), connectivity=8)
    if count <= 2:
        return fg
    keep = {labels[int(np.clip(y, 0, fg.shape[0] - 1)), int(np.clip(x, 0, fg.shape[1] - 1))] for x, y in positive}
    keep.discard(0)
    if not keep:
        keep = {1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))}
    largest = max(stats[i, cv2.CC_STAT_AREA] for i in keep)
    keep |= {i for i in range(1, count) if stats[i, cv2.CC_STAT_AREA] >= 0.2 * largest}
    return np.isin(labels, list(keep))
