"""The demo windrow's exact volume per metre in the bins of a measured :class:`VolumeProfile`."""

from __future__ import annotations

import numpy as np

from labeling.demo.windrow import Windrow

END_MARGIN = 0.5  # metres: bins this close to the windrow's ends are not "interior" (the camera sees them last)


def exact_per_metre(profile, world_from_model: np.ndarray, windrow: Windrow) -> tuple[np.ndarray, np.ndarray]:
    """Exact m³/m of each bin (the windrow's cross-section integrated over the bin's world x range), and
    which bins lie fully inside the windrow, ``END_MARGIN`` from its ends."""
    rotation, shift = world_from_model[:3, :3], world_from_model[:3, 3]
    along_x = float((rotation @ profile.direction)[0])
    x0 = float((rotation @ profile.origin + shift)[0]) + along_x * profile.starts
    x1 = x0 + along_x * profile.bin_width
    low, high = np.minimum(x0, x1), np.maximum(x0, x1)
    exact = np.array([windrow.volume(a, b) for a, b in zip(low, high)]) / profile.bin_width
    interior = (low >= windrow.x0 + END_MARGIN) & (high <= windrow.x1 - END_MARGIN)
    return exact, interior
