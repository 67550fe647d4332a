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
keeps; with a box, a positive click only adds to the mask near itself and a
negative one only removes. At the frame's size a guided filter snaps the mask's
edge to the image's edges.

One module per stage: ``embed`` (depth without holes, the rails), ``seeds``
(the depth seed), ``refine`` (clicks on the last mask), ``grabcut`` (its input
and what is kept) and ``snap`` (the proposal at the frame's size); every number
they use is a field of :class:`BuiltinParams` (``params``).
"""

from __future__ import annotations

import numpy as np

from labeling.depth_steps import nearest_fill
from labeling.run import Frame
from labeling.segmenters.base import Embedding, Prompts, Proposal, Segmenter
from labeling.segmenters.builtin.embed import filled_depth, find_rails, unclicked
from labeling.segmenters.builtin.grabcut import agreement, feature_image, grabcut_trimap, keep_prompted
from labeling.segmenters.builtin.params import BuiltinParams, GMM_SIZE, embed_key
from labeling.segmenters.builtin.refine import edited_mask
from labeling.segmenters.builtin.seeds import clip_box, roi, seed_region
from labeling.segmenters.builtin.snap import to_proposal

__all__ = ["BuiltinParams", "BuiltinSegmenter"]


class BuiltinSegmenter(Segmenter):
    """Colour- and depth-aware GrabCut, tuned by ``params``; on the CPU, a mask fed back as full-size logits."""

    name = "builtin"

    def __init__(self, params: BuiltinParams = BuiltinParams()):
        self.params = params
        self._embed_key = embed_key(params)

    @property
    def cache_key(self) -> str:
        return self._embed_key  # changes with what ``embed`` stores

    def describe(self) -> str:
        return "the built-in colour + depth GrabCut, no model file"

    def embed(self, frame: Frame) -> Embedding:
        import cv2

        p = self.params
        h, w = frame.color.shape[:2]
        scale = min(1.0, p.work_side / max(h, w))
        size = (max(1, round(w * scale)), max(1, round(h * scale)))
        lab = cv2.cvtColor(cv2.resize(frame.color, size, interpolation=cv2.INTER_AREA), cv2.COLOR_RGB2LAB)
        arrays = {"lab": lab, "grey": cv2.cvtColor(frame.color, cv2.COLOR_RGB2GRAY)}
        if frame.depth is not None and np.any(frame.depth):
            depth = cv2.resize(frame.depth, size, interpolation=cv2.INTER_NEAREST)
            depth, arrays["unmeasured"] = filled_depth(p, depth)
            arrays["log_depth"] = np.log(depth).astype(np.float32)
            arrays["rails"] = find_rails(p, arrays["log_depth"])
        return Embedding(self.name, (h, w), arrays)

    def propose(self, embedding: Embedding, prompts: Prompts, previous: Proposal | None = None) -> Proposal:
        import cv2

        p = self.params
        h, w = embedding.image_size
        lab = embedding.arrays["lab"]
        log_depth = embedding.arrays.get("log_depth")
        wh, ww = lab.shape[:2]
        sx, sy = ww / w, wh / h
        positive = [(x * sx, y * sy) for x, y in prompts.positive]
        negative = [(x * sx, y * sy) for x, y in prompts.negative]
        box = None if prompts.box is None else clip_box(
            (prompts.box[0] * sx, prompts.box[1] * sy, prompts.box[2] * sx, prompts.box[3] * sy), ww, wh)
        rails = unclicked(embedding.arrays.get("rails"), positive, wh, ww)
        # for clicks, the depth behind the rails (each rail pixel takes the nearest depth beside it): a cow the
        # rail crosses is one surface
        surfaces = None if log_depth is None else nearest_fill(log_depth, ~rails)
        seed, occluders, edited, choices, enclosed = None, np.zeros((wh, ww), bool), None, 1, False
        if previous is not None and previous.low_res_logits is not None:
            seed = cv2.resize(previous.low_res_logits.astype(np.float32), (ww, wh)) > 0
        if seed is None or not seed.any():
            if box is None and not positive:
                return Proposal(np.zeros((h, w), bool), 0.0, np.full((wh, ww), -p.logit, np.float32))
            choices = 1 if log_depth is None else 2  # the second reading: what depth encloses
            enclosed = prompts.choice % choices == 1
            seed, occluders = seed_region(p, log_depth, surfaces, embedding.arrays.get("unmeasured"), lab, box,
                                          positive, ww, wh, enclosed)
        else:
            edited = edited_mask(p, seed, lab, surfaces, positive, negative, boxed=box is not None)
            if edited is not None:
                last, seed = seed, edited.mask

        seed &= ~rails
        occluders |= rails
        x0, y0, x1, y1 = roi(p, box, positive, negative, seed, ww, wh)
        local = lambda pts: [(x - x0, y - y0) for x, y in pts]  # noqa: E731
        lbox = None if box is None else (box[0] - x0, box[1] - y0, box[2] - x0, box[3] - y0)
        seed = seed[y0:y1, x0:x1]
        feat = feature_image(p, lab[y0:y1, x0:x1], None if log_depth is None else log_depth[y0:y1, x0:x1], seed)
        trimap = grabcut_trimap(p, feat, lbox, local(positive), local(negative), seed, occluders[y0:y1, x0:x1],
                                grow_clicks=edited is None)
        if box is None:  # without a box the object ends inside the region: its edges inside the frame are background
            for inner, edge in ((y0 > 0, np.s_[:p.edge]), (y1 < wh, np.s_[-p.edge:]),
                                (x0 > 0, np.s_[:, :p.edge]), (x1 < ww, np.s_[:, -p.edge:])):
                if inner:
                    trimap[edge] = cv2.GC_BGD
        initial = np.isin(trimap, (cv2.GC_FGD, cv2.GC_PR_FGD))
        fg = initial
        if initial.any() and not initial.all():
            bgd, fgd = np.zeros((1, GMM_SIZE), np.float64), np.zeros((1, GMM_SIZE), np.float64)
            cv2.setRNGSeed(0)  # GrabCut seeds its colour models by k-means on OpenCV's global RNG: be repeatable
            try:
                iterations = p.enclosed_iterations if enclosed else p.iterations
                cv2.grabCut(feat, trimap, None, bgd, fgd, iterations, cv2.GC_INIT_WITH_MASK)
                fg = np.isin(trimap, (cv2.GC_FGD, cv2.GC_PR_FGD))
            except cv2.error:  # a colour model with too few samples: keep the seed
                pass
        if np.count_nonzero(fg & seed) < p.lost_seed * np.count_nonzero(seed):  # colour models collapsed
            fg = initial
        if edited is not None:  # the regions around the clicks stay as the clicks say
            fg = (fg | edited.added[y0:y1, x0:x1]) & ~edited.removed[y0:y1, x0:x1]
        fg = keep_prompted(p, fg, local(positive))

        work = np.zeros((wh, ww), bool)
        work[y0:y1, x0:x1] = fg
        if edited is not None and box is not None:  # a boxed mask is good already: a click grows it (positive)
            work = (last | (work & edited.may_grow)) & ~(edited.may_shrink & ~work)  # or shrinks it near itself
        work &= ~rails
        return to_proposal(p, work, embedding.arrays.get("grey"), h, w, agreement(fg, initial), choices,
                           int(enclosed))
