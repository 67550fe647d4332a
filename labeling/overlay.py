"""What the canvas shows, as numpy images: mask overlays, proposal outlines, depth colouring.

The GUI only wraps these arrays in images; all pixel work lives here.
"""

from __future__ import annotations

import numpy as np

Rgb = tuple[int, int, int]


def hex_rgb(color: str) -> Rgb:
    """``"#e6194b"`` -> ``(230, 25, 75)``."""
    value = color.lstrip("#")
    return int(value[0:2], 16), int(value[2:4], 16), int(value[4:6], 16)


def mask_edge(mask: np.ndarray, width: int = 1) -> np.ndarray:
    """Pixels of ``mask`` within ``width`` pixels of its border."""
    import cv2

    kernel = np.ones((2 * width + 1, 2 * width + 1), np.uint8)
    inner = cv2.erode(mask.astype(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return mask & ~inner.astype(bool)


def compose_overlay(shape: tuple[int, int], layers: list[tuple[np.ndarray, Rgb]], opacity: float,
                    highlight: int | None = None) -> np.ndarray:
    """H×W×4 uint8 RGBA of ``layers`` (mask, colour) drawn in order, later ones on top.

    Fills get ``opacity`` (0..1), borders are opaque; layer ``highlight`` gets a wider white border.
    """
    fill_alpha = int(round(np.clip(opacity, 0.0, 1.0) * 255))
    n = len(layers)
    # palette: 0 transparent, 1..n fills, n+1..2n borders, 2n+1 the highlight border
    palette = np.zeros((2 * n + 2, 4), np.uint8)
    index = np.zeros(shape, np.uint16 if n > 127 else np.uint8)
    for i, (mask, rgb) in enumerate(layers):
        palette[1 + i] = (*rgb, fill_alpha)
        palette[1 + n + i] = (*rgb, 255)
        index[mask] = 1 + i
        if i == highlight:
            index[mask_edge(mask, 3)] = 2 * n + 1
        index[mask_edge(mask, 1)] = 1 + n + i
    palette[2 * n + 1] = (255, 255, 255, 255)
    return palette[index]


def brighten(rgb: Rgb, amount: float = 0.55) -> Rgb:
    """``rgb`` mixed with white: ``amount`` 0 keeps it, 1 gives white."""
    return tuple(int(round(c + (255 - c) * amount)) for c in rgb)


def hover_outline(mask: np.ndarray, rgb: Rgb, width: int = 2) -> np.ndarray:
    """H×W×4 uint8 RGBA, transparent but for an opaque ``width``-pixel border of ``mask`` in a brightened ``rgb``.

    Drawn above the overlay, it marks the mask under the cursor.
    """
    image = np.zeros((*mask.shape, 4), np.uint8)
    image[mask_edge(mask, width)] = (*brighten(rgb), 255)
    return image


def mask_outline(mask: np.ndarray) -> list[np.ndarray]:
    """Boundary polygons (N×2 float x, y) of ``mask``: outer borders and holes, for an even-odd fill."""
    import cv2

    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    return [c.reshape(-1, 2).astype(float) for c in contours if len(c) >= 3]


def depth_colormap(depth: np.ndarray) -> np.ndarray:
    """H×W×3 uint8 RGB false-colour view of a depth image (near = blue, far = red, missing = black)."""
    import cv2

    valid = depth > 0
    rgb = np.zeros((*depth.shape, 3), np.uint8)
    if not valid.any():
        return rgb
    near, far = np.percentile(depth[valid], (1, 99))
    scaled = np.clip((depth.astype(np.float32) - near) / max(far - near, 1.0), 0.0, 1.0)
    colored = cv2.applyColorMap((scaled * 255).astype(np.uint8), cv2.COLORMAP_TURBO)
    rgb[valid] = cv2.cvtColor(colored, cv2.COLOR_BGR2RGB)[valid]
    return rgb


def depth_at(depth: np.ndarray | None, x: float, y: float, depth_scale: float) -> float | None:
    """Depth in metres at pixel (x, y), or None outside the image or where depth is missing."""
    if depth is None:
        return None
    col, row = int(x), int(y)
    if not (0 <= row < depth.shape[0] and 0 <= col < depth.shape[1]) or depth[row, col] == 0:
        return None
    return float(depth[row, col]) / depth_scale


def annotation_at(masks: list[np.ndarray], x: float, y: float) -> int | None:
    """Index of the topmost (last) mask covering pixel (x, y), or None."""
    col, row = int(x), int(y)
    for i in range(len(masks) - 1, -1, -1):
        mask = masks[i]
        if 0 <= row < mask.shape[0] and 0 <= col < mask.shape[1] and mask[row, col]:
            return i
    return None


def annotations_overlay(shape: tuple[int, int], annotations, masks: list[np.ndarray], colors: dict[str, str],
                        opacity: float, hidden: set[str], selected: int | None) -> np.ndarray:
    """RGBA image of the visible ``annotations`` (with their ``masks``), the one with id ``selected`` highlighted."""
    layers, highlight = [], None
    for annotation, mask in zip(annotations, masks):
        if annotation.class_name in hidden:
            continue
        if annotation.id == selected:
            highlight = len(layers)
        layers.append((mask, hex_rgb(colors[annotation.class_name])))
    return compose_overlay(shape, layers, opacity, highlight)


def hovered_outline(annotations, masks: list[np.ndarray], colors: dict[str, str], hidden: set[str],
                    hovered: int | None) -> np.ndarray | None:
    """RGBA image with the bright outline of the visible annotation with id ``hovered``, or None."""
    for annotation, mask in zip(annotations, masks):
        if annotation.id == hovered and annotation.class_name not in hidden:
            return hover_outline(mask, hex_rgb(colors[annotation.class_name]))
    return None


def visible_annotation_at(annotations, masks: list[np.ndarray], x: float, y: float, hidden: set[str]):
    """The topmost visible annotation under image point (x, y), or None."""
    visible = [(a, m) for a, m in zip(annotations, masks) if a.class_name not in hidden]
    hit = annotation_at([m for _, m in visible], x, y)
    return None if hit is None else visible[hit][0]
