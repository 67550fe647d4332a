"""The raycast surface (reconstruction/raycast_surface.py): the trilinear weights of the Newton step, and the pixels
the tracker leaves out near bends, on rendered planes."""

from __future__ import annotations

import numpy as np

from labeling.projection import back_project
from labeling.run import Intrinsics
from reconstruction.raycast_surface import BEND_GROW, TRILINEAR, bend_mask, without_bends

K = Intrinsics(160, 120, 131.25, 131.25, 79.5, 59.5)


def _rays() -> np.ndarray:
    v, u = np.indices((K.height, K.width))
    return back_project(u, v, 1.0, K).astype(np.float32)


def _planes(*planes) -> np.ndarray:
    """Depth of the nearest of the planes (normal, offset: n·x = d) in front of the camera, per pixel."""
    rays = _rays()
    depth = np.full((K.height, K.width), np.inf, np.float32)
    for normal, offset in planes:
        t = offset / (rays @ np.asarray(normal, np.float32))
        depth = np.where((t > 0) & (t < depth), t, depth)
    return np.where(np.isfinite(depth), depth, 0).astype(np.float32)


def _trilinear(values: np.ndarray, x: float, y: float, z: float) -> float:
    """The eight corner values (k = dx + 2 dy + 4 dz) interpolated at (x, y, z) in the unit cube."""
    return sum(values[k] * (x if k & 1 else 1 - x) * (y if k & 2 else 1 - y) * (z if k & 4 else 1 - z)
               for k in range(8))


def test_the_weights_give_the_trilinear_value_and_its_gradient():
    rng = np.random.default_rng(3)
    for _ in range(20):
        values, (x, y, z) = rng.uniform(-1, 1, 8), rng.uniform(0.05, 0.95, 3)
        ratio = np.array([(x if k & 1 else 1 - x) * (y if k & 2 else 1 - y) * (z if k & 4 else 1 - z)
                          for k in range(8)])  # what Open3D's raycast returns as "interp_ratio"
        value, *gradient = (ratio @ TRILINEAR).reshape(4, 8) @ values
        h, at = 1e-6, np.array([x, y, z])
        numeric = [(_trilinear(values, *(at + step)) - _trilinear(values, *(at - step))) / (2 * h)
                   for step in np.eye(3) * h]
        assert np.isclose(value, _trilinear(values, x, y, z), atol=1e-6)
        assert np.allclose(gradient, numeric, atol=1e-5)


def test_a_tilted_plane_keeps_everything_but_its_border():
    depth = _planes(((0.0, -0.3, 1.0), 2.0))
    mask = bend_mask(depth, _rays(), 30.0)
    inner = mask[BEND_GROW + 2:-BEND_GROW - 2, BEND_GROW + 2:-BEND_GROW - 2]
    assert not inner.any()
    assert mask[0].all() and mask[:, 0].all()


def test_the_pixels_along_a_corner_and_a_gap_are_left_out():
    # a floor 1 m below the camera and a wall 4 m ahead meet at a right angle: the corner is a row of the image
    floor, wall = ((0.0, 1.0, 0.0), 1.0), ((0.0, 0.0, 1.0), 4.0)
    depth = _planes(floor, wall)
    depth[:, 100:104] = 0  # a hole the sensor left
    mask = bend_mask(depth, _rays(), 30.0)
    on_floor = np.isclose(depth, _planes(floor), atol=1e-4) & (depth > 0)
    corner_rows = np.flatnonzero(np.diff(on_floor[:, 40].astype(int)))
    assert corner_rows.size == 1
    row = corner_rows[0]
    assert mask[row - 1:row + 2, 10:90].all()  # the corner
    assert mask[20:100, 98:106].all()  # the hole and its rim
    assert not mask[row - 20, 10:90].any() and not mask[row + 15, 10:90].any()  # wall and floor away from it


def test_a_view_of_little_but_bends_is_used_whole():
    stripes = _planes(((0.0, -0.3, 1.0), 2.0))
    stripes[:, ::6] = 0  # a gap every 6 pixels: nothing stays
    assert without_bends(stripes, _rays(), 30.0) is None
    plane = _planes(((0.0, -0.3, 1.0), 2.0))
    kept = without_bends(plane, _rays(), 30.0)
    assert kept is not None and (kept > 0).mean() > 0.8 and np.array_equal(kept[kept > 0], plane[kept > 0])
