"""Pinhole projection: which points a camera sees and on which pixel, and back from pixels to points."""

from __future__ import annotations

import numpy as np

from labeling.projection import MIN_DEPTH, back_project, project_points, transform_points
from labeling.run import Intrinsics

TUM = Intrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)


def _point_at(u: float, v: float, z: float) -> list[float]:
    """The camera-frame point at depth ``z`` that projects onto pixel (u, v)."""
    return [(u - TUM.cx) / TUM.fx * z, (v - TUM.cy) / TUM.fy * z, z]


def test_points_project_to_their_nearest_pixel():
    points = np.array([_point_at(100.2, 50.7, 1.5), _point_at(400.0, 300.0, 4.0), _point_at(10.4, 470.6, 0.3)])
    u, v, visible = project_points(points, TUM)
    assert u.tolist() == [100, 400, 10] and v.tolist() == [51, 300, 471]
    assert visible.all()


def test_image_edges_are_inside_and_one_pixel_beyond_is_outside():
    inside = [_point_at(0, 0, 2.0), _point_at(639, 479, 2.0), _point_at(639.4, 0, 2.0), _point_at(0, 479.4, 2.0)]
    outside = [_point_at(-1, 200, 2.0), _point_at(640, 200, 2.0), _point_at(300, -1, 2.0), _point_at(300, 480, 2.0),
               _point_at(-0.6, 200, 2.0), _point_at(639.6, 200, 2.0)]
    _, _, visible = project_points(np.array(inside + outside), TUM)
    assert visible.tolist() == [True] * len(inside) + [False] * len(outside)


def test_points_behind_or_on_the_camera_plane_are_not_projected():
    # Each would land inside the image if the sign of z were ignored: (x, y, -z) mirrors to the pixel of (-x, -y, z).
    behind = np.array([_point_at(100, 100, -2.0), [0.0, 0.0, 0.0], [0.01, 0.01, MIN_DEPTH], [1e-9, 0.0, MIN_DEPTH / 2]])
    u, v, visible = project_points(behind, TUM)
    assert not visible.any()
    assert u.tolist() == v.tolist() == [-1] * len(behind)
    _, _, just_in_front = project_points(np.array([[0.0, 0.0, 2 * MIN_DEPTH]]), TUM)
    assert just_in_front.tolist() == [True]


def test_a_pixel_grid_of_points_keeps_its_shape_and_the_given_image_size():
    v, u = np.indices((480, 640))
    depth = np.where(u < 320, 2.0, -2.0)  # the right half lies behind the camera
    grid = back_project(u, v, depth, TUM)
    pu, pv, visible = project_points(grid, TUM)
    assert pu.shape == pv.shape == visible.shape == (480, 640)
    assert visible[:, :320].all() and not visible[:, 320:].any()
    assert (pu[:, :320] == u[:, :320]).all() and (pv[:, :320] == v[:, :320]).all()
    _, _, in_smaller = project_points(grid, TUM, shape=(240, 160))
    assert in_smaller[:240, :160].all() and in_smaller.sum() == 240 * 160


def test_pixels_back_projected_moved_and_projected_land_where_the_moved_camera_sees_them():
    v, u = np.indices((480, 640))
    depth = 1.0 + (u + v) / 1000.0
    points = back_project(u, v, depth, TUM)
    assert points.shape == (480, 640, 3) and np.allclose(points[..., 2], depth)
    assert np.allclose(back_project(u, v, 1.0, TUM) * depth[..., None], points)  # rays at z = 1
    shift = np.eye(4)
    shift[:3, 3] = (0.0, 0.0, 1.0)  # the camera stepped 1 m back
    turn = np.eye(4)
    turn[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]  # and turned 90 degrees about its axis
    moved = transform_points(turn @ shift, points)
    assert np.allclose(moved[..., 2], depth + 1.0)
    assert np.allclose(moved[..., :2], np.stack([-points[..., 1], points[..., 0]], axis=-1))
    pu, pv, visible = project_points(transform_points(np.linalg.inv(turn @ shift), moved), TUM)
    assert visible.all() and (pu == u).all() and (pv == v).all()
