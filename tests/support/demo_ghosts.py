"""The ghost fraction of a model of the demo scene: how much of its surface is cow that should not be there.

The share of model surface points within GHOST_DISTANCE of where any cow was at any time (the demo's exact
ellipsoids, each grown by GHOST_DISTANCE, at every frame's time) that are not static scene (more than
STATIC_DISTANCE from the demo's exact floor, curb, platform, wall, windrow, rail and posts: the feed under a
muzzle or the platform under a hoof is no ghost). Points are in the demo's world: :func:`to_demo_world` maps a
model's points there through the camera nearest along the path, so that drift does not make static surface
look loose.
"""

from __future__ import annotations

import numpy as np

from labeling.demo import DemoScene

GHOST_DISTANCE, STATIC_DISTANCE = 0.05, 0.02


def ghost_fraction(points: np.ndarray, seed: int, frames: int) -> float:
    """Share of ``points`` (demo world) within GHOST_DISTANCE of a cow ellipsoid at any frame's time and more
    than STATIC_DISTANCE from the static scene."""
    return ghost_fractions([points], seed, frames)[0]


def ghost_fractions(point_sets: list[np.ndarray], seed: int, frames: int) -> list[float]:
    """:func:`ghost_fraction` of each of ``point_sets`` (the cows are posed once for all of them)."""
    points = np.vstack([np.reshape(p, (-1, 3)) for p in point_sets])
    ghost = np.zeros(len(points), bool)
    scene = DemoScene.build(seed, frames)
    # static scene is never a ghost: only the rest (a few per cent of a masked model) is searched for cows
    loose = np.flatnonzero(static_distance(points, scene) > STATIC_DISTANCE)
    ghost[loose] = _near_cows(points[loose], scene)
    ends = np.cumsum([0] + [len(p) for p in point_sets])
    return [float(ghost[a:b].sum()) / (b - a) if b > a else 0.0 for a, b in zip(ends[:-1], ends[1:])]


def _near_cows(loose: np.ndarray, scene: DemoScene) -> np.ndarray:
    """Which of ``loose`` lie within GHOST_DISTANCE of a cow ellipsoid at any of the scene's times."""
    times, near_cow = scene.times(), np.zeros(len(loose), bool)
    for cow in scene.cows:
        poses = [cow.parts(t) for t in times]
        boxes = np.array([[np.min([p.bounds()[0] for p in parts], axis=0) - GHOST_DISTANCE,
                           np.max([p.bounds()[1] for p in parts], axis=0) + GHOST_DISTANCE] for parts in poses])
        # the points this cow's box ever covered, sorted along the alley; each time looks at its stretch only
        near = np.flatnonzero(np.all((loose >= boxes[:, 0].min(axis=0)) & (loose <= boxes[:, 1].max(axis=0)), axis=1))
        near = near[np.argsort(loose[near, 0])]
        xs = loose[near, 0]
        for parts, (low, high) in zip(poses, boxes):
            lo, hi = np.searchsorted(xs, [low[0], high[0]])
            slab = near[lo:hi]
            slab = slab[np.all((loose[slab] >= low) & (loose[slab] <= high), axis=1)]  # the cow's box only
            slab = slab[~near_cow[slab]]  # a point found near a cow once stays so
            for part in parts:
                local = (loose[slab] - part.center) @ part.rotation / (part.semi + GHOST_DISTANCE)
                near_cow[slab] |= np.einsum("ij,ij->i", local, local) <= 1.0
    return near_cow


def to_demo_world(points: np.ndarray, estimated: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """``points`` of a model (its world: the tracker's) in the demo's world, each moved by the correction
    ``truth[k] @ inv(estimated[k])`` of the camera ``k`` nearest to it along the path (the path's main axis;
    the demo's camera looks across it). ``estimated``, ``truth``: N×4×4 world-from-camera poses of the same
    frames. A drifted path thus leaves each stretch of the model where it belongs."""
    positions = estimated[:, :3, 3]
    centre = positions.mean(axis=0)
    axis = np.linalg.svd(positions - centre)[2][0]
    along, point_along = (positions - centre) @ axis, (points - centre) @ axis
    order = np.argsort(along)
    upper = np.searchsorted(along[order], point_along).clip(1, len(order) - 1)
    below, above = order[upper - 1], order[upper]
    camera = np.where(np.abs(along[below] - point_along) <= np.abs(along[above] - point_along), below, above)
    corrections = truth @ np.linalg.inv(estimated)
    moved, by_camera = np.empty_like(points), np.argsort(camera, kind="stable")
    starts = np.searchsorted(camera[by_camera], np.arange(len(estimated) + 1))
    for k in range(len(estimated)):
        mine = by_camera[starts[k]:starts[k + 1]]
        moved[mine] = points[mine] @ corrections[k, :3, :3].T + corrections[k, :3, 3]
    return moved


def static_distance(points: np.ndarray, scene: DemoScene) -> np.ndarray:
    """Distance of each point to the nearest static surface of the demo scene (boxes, windrow, rail, posts)."""
    from labeling.demo.raycast import Box, Cylinder, HeightField

    best = np.full(len(points), np.inf)
    for primitive in scene.static:
        if isinstance(primitive, Box):
            lo, hi = primitive.bounds()
            outside = np.linalg.norm(np.maximum(np.maximum(lo - points, points - hi), 0.0), axis=1)
            inside = np.min(np.minimum(points - lo, hi - points), axis=1)
            distance = np.where(outside > 0, outside, np.abs(inside))
        elif isinstance(primitive, HeightField):
            lo, hi = primitive.bounds()
            within = np.all((points[:, :2] >= lo[:2]) & (points[:, :2] <= hi[:2]), axis=1)
            distance = np.where(within, np.abs(points[:, 2] - primitive.height(points[:, 0], points[:, 1])), np.inf)
        elif isinstance(primitive, Cylinder):
            others = [i for i in range(3) if i != primitive.axis]
            radial = np.linalg.norm(points[:, others] - primitive.center[others], axis=1)
            along = points[:, primitive.axis]
            within = (along >= primitive.extent[0]) & (along <= primitive.extent[1])
            distance = np.where(within, np.abs(radial - primitive.radius), np.inf)
        else:
            continue
        best = np.minimum(best, distance)
    return best
