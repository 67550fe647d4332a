"""The built-in segmenter's parameters (one frozen BuiltinParams), the cache key they give, and shared types."""

from __future__ import annotations

import ast
import dataclasses
import hashlib
import json
from typing import NamedTuple

import numpy as np

from labeling.errors import BarnlabError

Box = tuple[int, int, int, int]  # x0, y0, x1, y1 (exclusive) in working pixels
GMM_SIZE = 65  # OpenCV's GrabCut stores each colour model (5 Gaussians in 3 channels) in 65 numbers
FLOOD_FLAGS = 4 | (1 << 17) | (1 << 8)  # floodFill: 4-connected, cv2.FLOODFILL_MASK_ONLY, mark the mask with 1


@dataclasses.dataclass(frozen=True)
class BuiltinParams:
    """Every tunable of the built-in segmenter; the defaults are the shipped ones (see the quality benchmark)."""

    work_side: int = 480  # the longest side of the working image
    iterations: int = 4  # GrabCut rounds
    far: float = 1.5  # wide unmeasured areas (out of range) lie this many times beyond the farthest measurement
    depth_levels: float = 6.0  # grey levels of the depth feature per DEPTH_STEP
    spill: float = 0.5  # an object's surface has at most this much of its area in the margin around its box
    hole: float = 0.15  # an unmeasured area inside the frame this large (share of the box) is out of range
    min_fill: float = 0.25  # the kept surfaces must fill this much of the box
    big_surface: float = 0.3  # a surface under a click larger than this share of the frame is more than the object
    strip: float = 0.045  # parts of a click's surface lower than this share of the height: floor seen edge-on
    colour_smooth: float = 4.0  # a colour region is found in Lab smoothed over this sigma
    click_radius: float = 0.01  # radius of the certain disk at a click, as a share of the region size
    similar: int = 6  # largest feature step between neighbouring pixels of the similar-looking area around a click
    edge: int = 2  # width of the region's edge that is background when there is no box
    lost_seed: float = 0.3  # when GrabCut keeps less of the seed than this, it failed and the seed is taken
    local: float = 4.0  # with a box, refining changes the mask only this many times a click's reach around it
    small_surface: float = 0.03  # a positive click's depth surface up to this share of the frame is added whole
    grow: float = 3.0  # a positive click adds what lies geodesically within this many times its distance to the mask
    grow_negative: float = 6.0  # no positive clicks: a negative click competes with the mask past this times its reach
    certain_removal: float = 1.5  # a negative click removes for certain within this many times its reach
    colour_weight: float = 0.5  # geodesic cost per Lab unit of colour change above colour_floor
    colour_floor: float = 3.0  # Lab units of colour change that cost nothing
    depth_weight: float = 1000.0  # geodesic cost per log-depth unit of depth change above depth_floor
    depth_floor: float = 0.012  # log-depth change that costs nothing
    guide_radius: int = 3  # the guided filter's window radius (frame pixels)
    guide_eps: float = 1e-4  # the guided filter's regularisation
    entry_spatial: float = 0.05  # the enclosed reading: cost per step into the box
    entry_colour: float = 0.3  # the enclosed reading: cost per Lab unit of colour change
    bend_weight: float = 3000.0  # cost per unit of log-depth slope change above bend_floor
    bend_floor: float = 0.002  # slope change that costs nothing
    bend_smooth: float = 1.5  # sigma of the blur before slope changes are measured
    enclosed: float = 7.0  # the enclosed reading: seed beyond this path cost
    reached: float = 5.0  # the enclosed reading: certain background below this path cost
    enclosed_iterations: int = 2  # GrabCut rounds for the enclosed reading (its seed is most of the answer)
    rail_reach: tuple[int, ...] = (3, 6, 10, 14)  # rails: px to the sides that are farther
    rail_step: float = 0.04  # rails: farther by this log depth
    rail_length: float = 0.2  # a rail runs straight over this share of the width
    post_length: float = 0.12  # a post runs straight over this share of the height
    piece_bend: float = 0.004  # a click's piece ends at this slope change
    piece_band: int = 3  # boundary px this near a click's piece join it
    logit: float = 4.0  # magnitude of the low-res logits handed back as ``previous``
    logit_blur: float = 0.7  # sigma (working px) of the blur that turns the working mask into smooth logits
    min_surface: int = 9  # px: a click's surface or piece smaller than this is none (a window is taken)
    keep_part: float = 0.2  # disconnected parts of the mask at least this share of the kept one's size stay
    seed_grid: tuple[float, float, int] = (0.1, 0.9, 5)  # box surfaces grow from a grid: first, last share, count
    roi_margin: float = 4.0  # the working region's margin: at least this many px
    roi_margin_share: float = 0.1  # ... or this share of the region's longer side
    click_window: float = 0.1  # a click without a depth surface takes a window this share of the frame's side
    front_steps: float = 2.0  # an occluder crossing the box lies this many DEPTH_STEPs in front of the object

    def with_settings(self, settings: list[str]) -> BuiltinParams:
        """These parameters with ``NAME=VALUE`` settings (Python literals: ``far=2.0``, ``rail_reach=(3, 6)``)."""
        fields = {f.name: f for f in dataclasses.fields(self)}
        changes = {}
        for setting in settings:
            name, _, text = setting.partition("=")
            if name not in fields:
                raise BarnlabError(f"the built-in segmenter has no parameter {name!r}; it has {', '.join(fields)}")
            default = getattr(self, name)
            try:
                value = ast.literal_eval(text)
            except (ValueError, SyntaxError):
                raise BarnlabError(f"{name}={text!r}: the value is not a number or a tuple of numbers") from None
            if isinstance(default, float) and isinstance(value, int):
                value = float(value)
            if type(value) is not type(default):
                raise BarnlabError(f"{name}={text!r}: {name} takes {type(default).__name__} values, like {default!r}")
            changes[name] = value
        return dataclasses.replace(self, **changes)


EMBED_FIELDS = ("work_side", "far", "rail_reach", "rail_step", "rail_length", "post_length")
"""The parameters ``embed`` uses: the embedding cache key is derived from them."""


def embed_key(params: BuiltinParams) -> str:
    """The embedding cache key: ``builtin-`` and a hash of the parameters that change what ``embed`` stores."""
    used = {name: getattr(params, name) for name in EMBED_FIELDS}
    return "builtin-" + hashlib.sha256(json.dumps(used, sort_keys=True).encode()).hexdigest()[:12]


class Edit(NamedTuple):
    """The last mask changed around the clicks it disagrees with (``refine.edited_mask``)."""

    mask: np.ndarray  # the changed mask
    added: np.ndarray  # what the clicks certainly added
    removed: np.ndarray  # what they certainly removed
    may_grow: np.ndarray  # around the positive clicks (``local`` times their reach), and what they added
    may_shrink: np.ndarray  # around the negative clicks, and what they removed
