"""Editing H×W bool masks: brush and eraser strokes, hole filling, small-part removal, add/subtract, polygons."""

from __future__ import annotations

from typing import Sequence

import cv2
import numpy as np


def stroke(mask: np.ndarray, points: Sequence[tuple[float, float]], radius: float, value: bool) -> np.ndarray:
    """A new mask with a round brush of ``radius`` pixels dragged along the polyline ``points``.

    ``value`` True paints (brush), False erases (eraser).
    """
    paint = np.zeros(mask.shape, np.uint8)
    pts = np.round(np.asarray(points, np.float64).reshape(-1, 2)).astype(np.int32)
    r = max(0, int(round(radius)))
    if len(pts) == 1:
        cv2.circle(paint, (int(pts[0, 0]), int(pts[0, 1])), r, 1, -1)
    elif len(pts) > 1:
        cv2.polylines(paint, [pts], False, 1, thickness=2 * r + 1, lineType=cv2.LINE_8)
        for x, y in pts[[0, -1]]:
            cv2.circle(paint, (int(x), int(y)), r, 1, -1)
    out = mask.astype(bool).copy()
    out[paint > 0] = value
    return out


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """The mask with every background region not connected to the image border filled."""
    background = (~mask.astype(bool)).astype(np.uint8)
    count, labels = cv2.connectedComponents(background, connectivity=4)
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    outside = np.isin(labels, border[border > 0])
    return ~outside


def remove_small_components(mask: np.ndarray, min_pixels: int) -> np.ndarray:
    """The mask without its 8-connected parts of fewer than ``min_pixels`` pixels."""
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    keep = np.flatnonzero(stats[:, cv2.CC_STAT_AREA] >= min_pixels)
    return np.isin(labels, keep[keep > 0])


def combine(mask: np.ndarray, other: np.ndarray, mode: str = "add") -> np.ndarray:
    """``mask`` with ``other`` added (union) or subtracted."""
    if mask.shape != other.shape:
        raise ValueError(f"masks differ in size: {mask.shape} and {other.shape}")
    if mode == "add":
        return mask.astype(bool) | other.astype(bool)
    if mode == "subtract":
        return mask.astype(bool) & ~other.astype(bool)
    raise ValueError(f"unknown combine mode {mode!r}; use 'add' or 'subtract'")


def to_polygons(mask: np.ndarray, tolerance: float = 1.0) -> list[list[float]]:
    """Outer contours as flat ``[x0, y0, x1, y1, ...]`` lists (COCO style), simplified to ``tolerance`` pixels.

    Polygons with fewer than three points are dropped; holes are not represented.
    """
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    polygons = []
    for contour in contours:
        simplified = cv2.approxPolyDP(contour, tolerance, True) if tolerance > 0 else contour
        if len(simplified) >= 3:
            polygons.append([float(v) for v in simplified.reshape(-1)])
    return polygons
