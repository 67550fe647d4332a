"""Semantic label maps: one class index per pixel, composited by class priority."""

from __future__ import annotations

from typing import Iterable

import numpy as np

from labeling import masks
from labeling.errors import BarnlabError
from labeling.overlay import hex_rgb


def class_indices(classes) -> dict[str, int]:
    """Label index of each class: its position in ``Project.classes()`` + 1 (0 is background)."""
    return {c.name: i + 1 for i, c in enumerate(classes)}


def class_table(classes) -> list[dict]:
    """``{"index", "name", "color", "priority"}`` of each class, as exports list them."""
    return [{"index": i, "name": c.name, "color": c.color, "priority": c.priority}
            for c, i in zip(classes, class_indices(classes).values())]


def label_map(items: Iterable, classes, shape: tuple[int, int]) -> np.ndarray:
    """H×W uint8 class indices from annotations or ``(class_name, mask_or_rle)`` pairs.

    Where masks overlap, the class with the higher priority wins (cow above
    silage by default); equal priorities fall back to the later class.
    Pixels no mask covers are 0.
    """
    index = class_indices(classes)
    rank = {c.name: (c.priority, index[c.name]) for c in classes}
    layers = []
    for item in items:
        name, mask = (item.class_name, item.rle) if hasattr(item, "rle") else item
        if name not in index:
            raise BarnlabError(f"unknown class {name!r} (classes: {', '.join(index)})")
        layers.append((rank[name], name, mask))
    out = np.zeros(shape, dtype=np.uint8)
    for _, name, mask in sorted(layers, key=lambda layer: layer[0]):
        mask = masks.decode(mask) if isinstance(mask, dict) else np.asarray(mask, dtype=bool)
        if mask.shape != tuple(shape):
            raise BarnlabError(f"a {name!r} mask is {mask.shape[1]}x{mask.shape[0]}, the image {shape[1]}x{shape[0]}")
        out[mask] = index[name]
    return out


def palette(classes) -> np.ndarray:
    """256×3 uint8 RGB palette: black background, each class in its colour, the rest black."""
    table = np.zeros((256, 3), dtype=np.uint8)
    for i, c in enumerate(classes):
        table[i + 1] = hex_rgb(c.color)
    return table

