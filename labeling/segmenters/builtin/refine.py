"""Refining the last mask: each click it disagrees with changes it geodesically near the click."""

from __future__ import annotations

import numpy as np

from labeling.segmenters.builtin.params import BuiltinParams, Edit
from labeling.segmenters.builtin.seeds import click_surface
from labeling.segmenters.geodesic import distance, step_costs


def edited_mask(p: BuiltinParams, mask: np.ndarray, lab: np.ndarray, log_depth: np.ndarray | None, positive, negative,
                boxed: bool = False) -> Edit | None:
    """The previous mask changed around each click it disagrees with, what was added, what certainly
    removed and the neighbourhood of the clicks (``local`` times their reach); None when the mask agrees with
    all clicks.

    Distances are geodesic on colour and depth (labeling.segmenters.geodesic), so the changed region
    looks and lies like the click. A positive click adds what is nearer to it than ``grow`` times its
    distance to the mask, and the depth surface under it where that is small (a leg); a negative click
    removes the part of the mask nearer to it than to any positive click and, when the mask is ``boxed`` or
    there is no positive click, than to the mask geodesically past ``grow_negative`` times its reach (so a cow
    behind a depth step stays, and the body of a boxed cow whose neighbour's sliver was clicked away; a mask
    grown from clicks alone may have leaked far), for certain within ``certain_removal`` times its reach; GrabCut may
    take back the rest where it fits the object, as the legs of a cow whose floor was clicked away (with a
    box, only near the click). Each changes about as much as the error it marks.
    """
    import cv2

    h, w = mask.shape
    pixel = lambda p: (int(np.clip(round(p[1]), 0, h - 1)), int(np.clip(round(p[0]), 0, w - 1)))  # noqa: E731
    new = [(pixel(p), True) for p in positive if not mask[pixel(p)]] + \
          [(pixel(p), False) for p in negative if mask[pixel(p)]]
    if not new:
        return None
    right, down = step_costs(lab, log_depth, p.colour_weight, p.colour_floor, p.depth_weight, p.depth_floor)
    mask, added, removed = mask.copy(), np.zeros_like(mask), np.zeros_like(mask)
    near_positive, near_negative = np.zeros((h, w), np.uint8), np.zeros((h, w), np.uint8)  # around the clicks
    for (y, x), is_positive in new:
        same = ~mask if is_positive else mask
        # the distance to the other side; the frame's edge is none
        reach = max(float(cv2.distanceTransform(np.pad(same, 1, mode="edge").astype(np.uint8), cv2.DIST_L2, 5)
                          [1 + y, 1 + x]), 1.0)
        limit = p.grow * reach if is_positive else float(h + w)
        y0, y1 = max(0, int(y - limit)), min(h, int(y + limit) + 1)
        x0, x1 = max(0, int(x - limit)), min(w, int(x + limit) + 1)
        seeds = np.zeros((y1 - y0, x1 - x0), bool)
        seeds[y - y0, x - x0] = True
        roi_right, roi_down = right[y0:y1, x0:x1 - 1], down[y0:y1 - 1, x0:x1]
        cost = distance(roi_right, roi_down, seeds)
        region = (cost < limit) & same[y0:y1, x0:x1]
        if is_positive and log_depth is not None:  # a small surface under the click (a leg, a head) joins whole
            found = click_surface(p, log_depth, lab, x, y, None, w, h)
            if np.count_nonzero(found) <= p.small_surface * h * w:
                region |= found[y0:y1, x0:x1] & same[y0:y1, x0:x1]
        others = np.zeros_like(seeds)
        for px, py in (negative if is_positive else positive):
            oy, ox = pixel((px, py))
            if y0 <= oy < y1 and x0 <= ox < x1:
                others[oy - y0, ox - x0] = True
        if not is_positive and (boxed or not positive):  # the mask far from the click competes: far
            # geodesically, so a surface behind a depth step (the cow behind the one clicked away) stays
            others |= mask[y0:y1, x0:x1] & (cost > p.grow_negative * reach)
        if others.any():
            region &= cost < distance(roi_right, roi_down, others)
        certain = region
        if not is_positive:  # far from the click, GrabCut may keep what fits the object (legs on a clicked floor)
            rows, cols = np.ogrid[y0:y1, x0:x1]
            certain = region & ((rows - y) ** 2 + (cols - x) ** 2 <= (p.certain_removal * reach) ** 2)
        (added if is_positive else removed)[y0:y1, x0:x1] |= certain
        (removed if is_positive else added)[y0:y1, x0:x1] &= ~region
        window = mask[y0:y1, x0:x1]
        window[:] = (window | region) if is_positive else (window & ~region)
        cv2.circle(near_positive if is_positive else near_negative, (x, y), int(np.ceil(p.local * reach)), 1, -1)
    return Edit(mask, added, removed, near_positive.astype(bool) | added, near_negative.astype(bool) | removed)
