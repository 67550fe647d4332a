"""Silage volume from a labeled reconstruction: floor plane, height map, integral.

The floor is the dominant plane of the non-silage surface (RANSAC), one per 20 m
stretch of a long alley (:mod:`reconstruction.alley_floor`). The silage
surface is gridded in floor coordinates at the voxel size; each cell's height
is the highest silage point above the floor, gaps inside the windrow's
footprint take the mean of their seen neighbours, and the volume is the sum of heights times the cell
area. The alley direction is the principal axis of the silage footprint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labeling.errors import BarnlabError
from reconstruction.alley_floor import AlleyFloor, fit_floor  # noqa: F401 (fit_floor: part of this module's interface)

@dataclass
class AlleyGrid:
    """The height map's place in the model: row ``r`` spans along-alley coordinates ``start + [r, r + 1) * cell``.

    ``floor_rows`` are the rows (any integer: the floor reaches beyond the windrow) in which bare floor
    covers at least half of the windrow's band across the alley: seen, and holding no feed there.
    """

    origin: np.ndarray  # a point on the floor, model frame
    along: np.ndarray  # unit vector along the alley (the silage footprint's principal axis), model frame
    start: float  # along-alley coordinate of row 0's first edge, metres from ``origin``
    floor_rows: np.ndarray  # int64 row indices

    def coordinates(self, points: np.ndarray) -> np.ndarray:
        """Along-alley coordinate (metres from ``origin``) of each of ``points`` (N×3, model frame)."""
        return (np.asarray(points, dtype=np.float64) - self.origin) @ self.along


@dataclass
class VolumeResult:
    volume_m3: float
    length_m: float
    cell_size: float
    floor_plane: tuple[float, float, float, float]  # a, b, c, d with a x + b y + c z + d = 0, normal up
    height_map: np.ndarray  # rows along the alley, metres above the floor, 0 outside the windrow
    grid: AlleyGrid  # where the rows lie in the model

    @property
    def volume_per_m(self) -> float:
        return self.volume_m3 / self.length_m if self.length_m > 0 else 0.0

    def summary(self) -> dict:
        return {"volume_m3": self.volume_m3, "length_m": self.length_m, "volume_per_m": self.volume_per_m,
                "cell_size_m": self.cell_size, "floor_plane": list(self.floor_plane),
                "max_height_m": float(self.height_map.max(initial=0.0))}

    def describe(self) -> str:
        """The measurement in one sentence, as the GUI and the CLI show it."""
        return (f"{self.volume_m3:.3f} m³ over {self.length_m:.2f} m of feed alley = {self.volume_per_m:.3f} m³/m "
                f"(highest {self.summary()['max_height_m']:.2f} m, {self.cell_size * 100:g} cm grid)")

    def height_image(self) -> np.ndarray:
        """The height map as an RGB uint8 image (turbo colour map, black outside the windrow)."""
        import cv2

        top = max(float(self.height_map.max(initial=0.0)), 1e-6)
        scaled = np.clip(self.height_map / top * 255.0, 0, 255).astype(np.uint8)
        image = cv2.cvtColor(cv2.applyColorMap(scaled, cv2.COLORMAP_TURBO), cv2.COLOR_BGR2RGB)
        image[self.height_map <= 0] = 0
        return image


def silage_volume(points: np.ndarray, is_silage: np.ndarray, cell_size: float,
                  floor_distance: float | None = None, up: np.ndarray | None = None,
                  wall_reach: float = 0.3, wall_min_height: float = 0.05) -> VolumeResult:
    """Volume of the silage points above the floor fitted to the other points (see :func:`fit_floor` for ``up``;
    with ``up``, a long alley's floor is fitted in stretches, :class:`AlleyFloor`).

    Feed piled against a curb or wall hides its back slope from a camera in
    front: in each row across the alley, the cells between the last seen silage
    cell and a wall found within ``wall_reach`` metres beyond it (a cell whose
    other points all stand more than ``wall_min_height`` above the floor) are
    filled by a straight line from the last seen height to the wall's lowest
    visible point, where the feed can be no higher.
    """
    import cv2

    silage = points[is_silage]
    if len(silage) < 10:
        raise BarnlabError("the reconstruction has no silage surface (no points labeled silage)")
    floor_distance = floor_distance or 2.0 * cell_size
    others = points[~is_silage]
    if up is None:
        plane = fit_floor(others, floor_distance)
        plane = -plane if np.median(silage @ plane[:3] + plane[3]) < 0 else plane
        ground = AlleyFloor(plane[None], np.zeros(1), np.zeros(3), np.zeros(3))
    else:
        ground = AlleyFloor.fit(others, silage, floor_distance, up)
    plane, normal = ground.plane, ground.normal
    heights = ground.heights(silage)
    on_floor = silage - np.outer(heights, normal)
    origin = on_floor.mean(axis=0)
    _, _, axes = np.linalg.svd(on_floor - origin, full_matrices=False)
    frame = np.stack([axes[0], np.cross(normal, axes[0])])  # along, across the alley
    coords = (silage - origin) @ frame.T
    margin = int(np.ceil(wall_reach / cell_size))
    low = coords.min(axis=0) - np.array([0.0, margin * cell_size])
    cells = np.floor((coords - low) / cell_size).astype(np.int64)
    shape = tuple(cells.max(axis=0) + np.array([1, 1 + margin]))
    height_map = np.zeros(shape, dtype=np.float32)
    np.maximum.at(height_map, (cells[:, 0], cells[:, 1]), np.clip(heights, 0, None).astype(np.float32))
    seen = np.zeros(shape, dtype=np.uint8)
    seen[cells[:, 0], cells[:, 1]] = 1
    footprint = cv2.morphologyEx(seen, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    gaps = (footprint > 0) & (seen == 0)
    if gaps.any():
        kernel = (5, 5)
        weight = cv2.blur(seen.astype(np.float32), kernel, borderType=cv2.BORDER_CONSTANT)
        mean = cv2.blur(height_map, kernel, borderType=cv2.BORDER_CONSTANT) / np.maximum(weight, 1e-6)
        height_map[gaps] = mean[gaps]
    height_map[footprint == 0] = 0
    other_cells = np.floor(((others - origin) @ frame.T - low) / cell_size).astype(np.int64)
    other_heights = ground.heights(others)
    wall_low = _wall_heights(other_cells, other_heights, shape, wall_min_height)
    footprint |= _fill_to_walls(height_map, footprint > 0, wall_low, margin).astype(np.uint8)
    columns = np.flatnonzero(footprint.any(axis=0))
    height_map = height_map[:, columns[0]:columns[-1] + 1]
    length = float(np.count_nonzero(footprint.any(axis=1)) * cell_size)
    volume = float(height_map.sum() * cell_size * cell_size)
    floor = other_cells[np.abs(other_heights) < floor_distance]
    grid = AlleyGrid(origin, frame[0], float(low[0]), _floor_rows(floor, columns[0], columns[-1]))
    return VolumeResult(volume, length, cell_size, tuple(float(v) for v in plane), height_map, grid)


def _floor_rows(cells: np.ndarray, first: int, last: int) -> np.ndarray:
    """Rows in which the floor ``cells`` (row, column) cover at least half of the columns ``first`` to ``last``."""
    band = cells[(cells[:, 1] >= first) & (cells[:, 1] <= last)]
    if not len(band):
        return np.zeros(0, np.int64)
    rows, counts = np.unique(np.unique(band, axis=0)[:, 0], return_counts=True)
    return rows[counts >= 0.5 * (last - first + 1)].astype(np.int64)


def _wall_heights(cells: np.ndarray, heights: np.ndarray, shape: tuple[int, int], min_height: float) -> np.ndarray:
    """Per cell, the lowest of its points when all stand above ``min_height`` (a wall), else inf."""
    inside = (cells[:, 0] >= 0) & (cells[:, 0] < shape[0]) & (cells[:, 1] >= 0) & (cells[:, 1] < shape[1])
    cells, heights = cells[inside], heights[inside]
    lowest = np.full(shape, np.inf, dtype=np.float32)
    np.minimum.at(lowest, (cells[:, 0], cells[:, 1]), heights.astype(np.float32))
    lowest[lowest <= min_height] = np.inf
    return lowest


def _fill_to_walls(height_map: np.ndarray, footprint: np.ndarray, wall_low: np.ndarray, reach: int) -> np.ndarray:
    """Fill, in place, each row's hidden cells between its silage and a wall within ``reach`` cells; return them."""
    filled = np.zeros_like(footprint)
    for row in np.flatnonzero(footprint.any(axis=1)):
        seen = np.flatnonzero(footprint[row])
        for edge, step in ((seen[-1], 1), (seen[0], -1)):
            beyond = np.arange(edge + step, edge + step * (reach + 1), step)
            beyond = beyond[(beyond >= 0) & (beyond < footprint.shape[1])]
            walls = np.flatnonzero(np.isfinite(wall_low[row, beyond]))
            if not len(walls) or walls[0] == 0:
                continue
            hidden = beyond[:walls[0]]
            top, bottom = height_map[row, edge], min(float(wall_low[row, beyond[walls[0]]]), height_map[row, edge])
            height_map[row, hidden] = top + (bottom - top) * np.arange(1, len(hidden) + 1) / (len(hidden) + 1)
            filled[row, hidden] = True
    return filled
