"""Checks that a mask is one pycocotools can decode for a frame of known size, before anything stores it.

pycocotools decodes what it is given: counts that do not sum to H×W, negative
counts or a garbage string give wrong masks, errors or (for polygons with huge
coordinates) a crash. So every mask is checked against the frame's real size
here, without allocating more than the frame, and only then handed to it.
"""

from __future__ import annotations

import math
from numbers import Integral, Real

import numpy as np
from pycocotools import mask as coco_mask

from labeling import masks
from labeling.errors import BarnlabError

MAX_COUNT = 2 ** 32 - 1  # pycocotools stores run lengths as uint32
CHARS_PER_COUNT = 7  # a compressed count is at most 7 characters of 5 bits (32 bits and a sign)
POLYGON_MARGIN = 1.0  # polygon points may lie up to one frame width/height beyond the frame's edges


class MaskError(BarnlabError):
    """A mask that does not describe an H×W frame; the message says why."""


def checked_mask(mask: np.ndarray | dict, height: int, width: int) -> tuple[dict, int]:
    """A bool array or COCO RLE as ``(compressed RLE with str counts, area)``, checked against an H×W frame."""
    if not isinstance(mask, dict):
        mask = np.asarray(mask)
        if mask.shape != (height, width):
            raise MaskError(f"mask of shape {_shape(mask.shape)} on a {width}x{height} frame")
        rle = masks.encode(mask)
        return rle, masks.area(rle)
    if "size" not in mask or "counts" not in mask:
        raise MaskError(f"RLE needs 'size' and 'counts', has {', '.join(map(repr, mask)) or 'nothing'}")
    size = mask["size"]
    if not (isinstance(size, (list, tuple)) and list(size) == [height, width]
            and all(isinstance(v, Integral) and not isinstance(v, bool) for v in size)):
        raise MaskError(f"RLE size {size!r} is not the frame's [{height}, {width}] (height, width)")
    counts = mask["counts"]
    if isinstance(counts, (bytes, str)):
        text = counts.decode("ascii", "replace") if isinstance(counts, bytes) else counts
        runs = compressed_counts(text, height * width)
        rle = {"size": [height, width], "counts": text}
    elif isinstance(counts, list):
        runs = _uncompressed_counts(counts)
        rle = None
    else:
        raise MaskError(f"RLE counts must be a string or a list of integers, not {type(counts).__name__}")
    total = int(np.sum(runs, dtype=np.int64))
    if total != height * width:
        raise MaskError(f"RLE counts sum to {total}, not the {width}x{height} frame's {height * width} pixels")
    if rle is None:
        rle = masks.normalized({"size": [height, width], "counts": runs})
    return rle, int(np.sum(runs[1::2], dtype=np.int64))


def frame_mask(mask: np.ndarray | dict, run: str, frame_index: int, size: tuple[int, int]) -> tuple[dict, int]:
    """:func:`checked_mask` for a frame of ``size`` ``(height, width)``; the error names the run and frame."""
    try:
        return checked_mask(mask, *size)
    except MaskError as exc:
        raise MaskError(f"run {run!r} frame {frame_index}: {exc}") from None


def compressed_counts(text: str, pixels: int) -> np.ndarray:
    """The run lengths (int64) of a compressed COCO RLE string, as pycocotools' ``rleFrString`` reads it.

    pycocotools has no call that returns them without decoding, and decoding
    trusts them, so they are read (and checked to fit its uint32) here first.
    """
    if len(text) > CHARS_PER_COUNT * (pixels + 1):
        raise MaskError(f"compressed RLE of {len(text)} characters is too long for {pixels} pixels")
    codes = np.frombuffer(text.encode("utf-8", "replace"), np.uint8).astype(np.int64) - 48
    if ((codes < 0) | (codes > 63)).any():
        bad = next(c for c in text if not 48 <= ord(c) < 112)
        raise MaskError(f"compressed RLE holds {bad!r}, which is not a COCO RLE character")
    if not codes.size:
        return codes
    if codes[-1] & 0x20:
        raise MaskError("compressed RLE ends in the middle of a count")
    last = np.flatnonzero((codes & 0x20) == 0)  # each count's last 5-bit chunk; the chunks before it have 0x20 set
    first = np.concatenate([[0], last[:-1] + 1])
    lengths = last - first + 1
    if lengths.max() > CHARS_PER_COUNT:
        raise MaskError("compressed RLE holds a count too long to be one")
    shifts = 5 * (np.arange(codes.size) - np.repeat(first, lengths))
    values = np.add.reduceat((codes & 0x1F) << shifts, first)
    values -= np.where(codes[last] & 0x10, 1 << (5 * lengths), 0)  # the last chunk's 0x10 is the sign
    runs = values.copy()  # from the third count on, each is stored as the difference to the one two before
    runs[1::2], runs[2::2] = np.cumsum(values[1::2]), np.cumsum(values[2::2])
    outside = (runs < 0) | (runs > MAX_COUNT)
    if outside.any():
        raise MaskError(f"compressed RLE decodes to the run length {runs[outside][0]}, outside 0..{MAX_COUNT}")
    return runs


def _uncompressed_counts(counts: list) -> list[int]:
    runs = []
    for value in counts:
        if isinstance(value, Real) and not isinstance(value, bool) and math.isfinite(value) \
                and float(value).is_integer():
            value = int(value)
        if not isinstance(value, int) or isinstance(value, bool):
            raise MaskError(f"RLE counts hold {value!r}, not a whole number")
        if not 0 <= value <= MAX_COUNT:
            raise MaskError(f"RLE counts hold {value}, outside 0..{MAX_COUNT}")
        runs.append(value)
    return runs


def polygon_mask(polygons, height: int, width: int) -> tuple[dict, int]:
    """COCO polygons (lists of x0, y0, x1, y1, ... in pixels) as a checked ``(RLE, area)`` on an H×W frame.

    Every polygon needs at least three points, finite coordinates within
    ``POLYGON_MARGIN`` frames of the frame, and all together an outline no
    longer than the frame has pixels (pycocotools allocates per outline pixel).
    """
    if not isinstance(polygons, list) or not polygons:
        raise MaskError("segmentation is neither an RLE nor a list of polygons")
    checked = []
    outline = 0.0
    for polygon in polygons:
        if not isinstance(polygon, list) or len(polygon) < 6 or len(polygon) % 2:
            raise MaskError("a polygon needs an even count of at least 6 numbers (three x, y points)")
        if not all(isinstance(v, Real) and not isinstance(v, bool) for v in polygon):
            raise MaskError("a polygon holds something other than numbers")
        points = np.asarray(polygon, np.float64).reshape(-1, 2)
        low, high = -POLYGON_MARGIN * np.array([width, height]), (1 + POLYGON_MARGIN) * np.array([width, height])
        if not np.isfinite(points).all():
            raise MaskError(f"polygon point ({_point(points[~np.isfinite(points).all(axis=1)][0])}) is not finite")
        outside = ((points < low) | (points > high)).any(axis=1)
        if outside.any():
            raise MaskError(f"polygon point ({_point(points[outside][0])}) lies far outside the {width}x{height} frame")
        outline += float(np.abs(np.diff(np.vstack([points, points[:1]]), axis=0)).max(axis=1).sum())
        checked.append(points.ravel().tolist())
    if outline > height * width:
        raise MaskError(f"polygon outlines of {outline:.0f} pixels are longer than the {width}x{height} frame has "
                        "pixels")
    rle = masks.normalized(coco_mask.merge(coco_mask.frPyObjects(checked, height, width)))
    return rle, masks.area(rle)


def _point(point: np.ndarray) -> str:
    return f"{point[0]:g}, {point[1]:g}"


def _shape(shape: tuple) -> str:
    return "x".join(str(v) for v in reversed(shape)) if len(shape) == 2 else str(shape)
