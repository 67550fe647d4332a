"""The floor under the feed: one plane for a short alley, a plane per stretch for a long one.

A plane through the whole floor of a 90 m alley does not fit it: real floors slope
and sag, and a reconstruction that drifted a fraction of a degree per metre bends
it (the 3,000-frame demo alley's model sags 1.1 m at its far end), so the largest
planes are pieces of the curb or the platform and the volume is measured from the
wrong floor. :class:`AlleyFloor` fits the floor in stretches of ``STRETCH`` metres
along the alley (each with ``OVERLAP`` of its neighbours' points) and measures a
point's height from the planes of the two stretches nearest it, blended by its
position between their centres. An alley no longer than one stretch has one plane.
"""

from __future__ import annotations

import numpy as np

from labeling.errors import BarnlabError

RANSAC_ITERATIONS, RANSAC_SUBSET = 2000, 5000  # floor fit: random planes tried, points each is scored on
STRETCH, OVERLAP = 20.0, 1.0  # metres


class AlleyFloor:
    """Floor planes (a, b, c, d, unit normal along ``up``) of stretches along ``along`` from ``origin``."""

    def __init__(self, planes: np.ndarray, centres: np.ndarray, origin: np.ndarray, along: np.ndarray):
        self.planes, self.centres, self.origin, self.along = planes, centres, origin, along

    @classmethod
    def fit(cls, others: np.ndarray, silage: np.ndarray, distance: float, up: np.ndarray) -> "AlleyFloor":
        """The floor under ``silage`` fitted to the ``others`` points (see :func:`fit_floor` for ``up``)."""
        up = up / np.linalg.norm(up)
        flat = silage - np.outer(silage @ up, up)
        origin = flat.mean(axis=0)
        along = np.linalg.svd(flat - origin, full_matrices=False)[2][0]
        reach = (silage - origin) @ along
        first, last = float(reach.min()), float(reach.max())
        count = max(1, int(np.ceil((last - first) / STRETCH)))
        if count == 1:
            return cls(fit_floor(others, distance, up=up)[None], np.array([0.0]), origin, along)
        edges = np.linspace(first, last, count + 1)
        position = (others - origin) @ along
        planes = []
        for lo, hi in zip(edges[:-1], edges[1:]):
            inside = others[(position >= lo - OVERLAP) & (position <= hi + OVERLAP)]
            try:
                planes.append(fit_floor(inside, distance, up=up))
            except BarnlabError:  # a stretch without floor in view takes its neighbour's
                planes.append(None)
        if all(p is None for p in planes):
            raise BarnlabError(f"no floor plane found in any {STRETCH:g} m stretch of the alley: the floor is not "
                               "in view")
        found = [i for i, p in enumerate(planes) if p is not None]
        planes = [p if p is not None else planes[min(found, key=lambda j: abs(j - i))] for i, p in enumerate(planes)]
        return cls(np.array(planes), (edges[:-1] + edges[1:]) / 2, origin, along)

    @property
    def normal(self) -> np.ndarray:
        """The mean of the stretches' normals (unit)."""
        mean = self.planes[:, :3].mean(axis=0)
        return mean / np.linalg.norm(mean)

    @property
    def plane(self) -> np.ndarray:
        """The plane of the stretch in the middle of the alley."""
        return self.planes[len(self.planes) // 2]

    def heights(self, points: np.ndarray) -> np.ndarray:
        """Height of each of ``points`` above the floor under it (N×3 -> N)."""
        if len(self.planes) == 1:
            return points @ self.planes[0, :3] + self.planes[0, 3]
        position = (points - self.origin) @ self.along
        upper = np.clip(np.searchsorted(self.centres, position), 1, len(self.centres) - 1)
        lower = upper - 1
        weight = np.clip((position - self.centres[lower]) / (self.centres[upper] - self.centres[lower]), 0.0, 1.0)

        def above(k):
            return np.einsum("ij,ij->i", points, self.planes[k, :3]) + self.planes[k, 3]

        return (1 - weight) * above(lower) + weight * above(upper)


def fit_floor(points: np.ndarray, distance: float, seed: int = 0, up: np.ndarray | None = None,
              max_tilt: float = 30.0, candidates: int = 4) -> np.ndarray:
    """RANSAC plane ``(a, b, c, d)`` with unit normal through the most points.

    With ``up`` (the direction away from the floor, e.g. the cameras' mean up
    axis) the ``candidates`` largest planes are found one after the other and
    the largest whose normal is within ``max_tilt`` degrees of ``up`` wins, so a
    wall or curb face that outnumbers the visible floor is not taken for it;
    the normal then points along ``up``. The points are sorted first, so the same surface gives the same
    plane whatever order the model listed it in (Open3D's threads list it differently each time).
    """
    if len(points) < 3:
        raise BarnlabError("too few non-silage points to fit the floor plane")
    rng = np.random.default_rng(seed)
    left = points[np.lexsort(points.T[::-1])].astype(np.float64)
    for _ in range(candidates if up is not None else 1):
        if len(left) < 3:
            break
        plane, inliers = _ransac_plane(left, distance, rng)
        if up is None:
            return plane
        alignment = float(plane[:3] @ up) / float(np.linalg.norm(up))
        if abs(alignment) >= np.cos(np.radians(max_tilt)):
            return plane if alignment > 0 else -plane
        left = left[~inliers]
    raise BarnlabError(f"no plane within {max_tilt:g} degrees of the up direction among the {candidates} largest "
                       "planes of the non-silage surface: the floor is not in view")


def _ransac_plane(points: np.ndarray, distance: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The plane ``(a, b, c, d)`` through the most points, and its inliers (within ``distance``).

    Planes through RANSAC_ITERATIONS random point triples are scored on a fixed random subset of
    RANSAC_SUBSET points; the best is refitted to all its inliers by least squares. Seeded, so the same
    points always give the same plane (Open3D's ``segment_plane`` does not when its threads race).
    """
    subset = points[rng.choice(len(points), min(len(points), RANSAC_SUBSET), replace=False)]
    triples = points[rng.integers(0, len(points), (RANSAC_ITERATIONS, 3))]
    normals = np.cross(triples[:, 1] - triples[:, 0], triples[:, 2] - triples[:, 0])
    lengths = np.linalg.norm(normals, axis=1)
    usable = lengths > 1e-12
    normals, triples = normals[usable] / lengths[usable, None], triples[usable]
    if not len(normals):
        raise BarnlabError("the points to fit the floor plane to lie on one line")
    offsets = -np.einsum("ij,ij->i", normals, triples[:, 0])
    counts = np.concatenate([(np.abs(subset @ normals[i:i + 256].T + offsets[i:i + 256]) < distance).sum(axis=0)
                             for i in range(0, len(normals), 256)])
    best = int(np.argmax(counts))
    inliers = np.abs(points @ normals[best] + offsets[best]) < distance
    centre = points[inliers].mean(axis=0)
    normal = np.linalg.svd(points[inliers] - centre, full_matrices=False)[2][2]
    normal = normal if normal @ normals[best] >= 0 else -normal
    plane = np.append(normal, -normal @ centre)
    return plane, np.abs(points @ plane[:3] + plane[3]) < distance
