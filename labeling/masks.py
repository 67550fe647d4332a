"""Masks as COCO RLE (pycocotools): encode, decode, area and bounding box."""

from __future__ import annotations

import numpy as np
from pycocotools import mask as coco_mask

from labeling.errors import BarnlabError


def encode(mask: np.ndarray) -> dict:
    """H×W bool mask -> ``{"size": [h, w], "counts": str}`` (compressed COCO RLE)."""
    return normalized(coco_mask.encode(np.asfortranarray(mask.astype(np.uint8))))


def decode(rle: dict) -> np.ndarray:
    """COCO RLE (compressed or uncompressed counts) -> H×W bool mask."""
    try:
        return coco_mask.decode(_compressed(rle)).astype(bool)
    except ValueError as exc:  # stored before barnlab checked masks (labeling.mask_check)
        raise BarnlabError(f"a {rle['size'][1]}x{rle['size'][0]} mask cannot be decoded ({exc}); `barnlab annotations "
                           "PROJECT --run R --frame I` lists a frame's masks and deletes one") from None


def area(rle: dict) -> int:
    return int(coco_mask.area(_compressed(rle)))


def bbox(rle: dict) -> list[float]:
    """``[x, y, width, height]`` of the mask, as COCO stores it."""
    return [float(v) for v in coco_mask.toBbox(_compressed(rle))]


def _compressed(rle: dict) -> dict:
    counts = rle["counts"]
    h, w = rle["size"]
    if isinstance(counts, list):
        return coco_mask.frPyObjects({"size": [h, w], "counts": counts}, h, w)
    return {"size": [h, w], "counts": counts.encode("ascii") if isinstance(counts, str) else counts}


def normalized(rle: dict) -> dict:
    """Any COCO RLE (compressed or uncompressed counts) as ``{"size": [h, w], "counts": str}``."""
    compressed = _compressed(rle)
    return {"size": [int(compressed["size"][0]), int(compressed["size"][1])],
            "counts": compressed["counts"].decode("ascii")}
