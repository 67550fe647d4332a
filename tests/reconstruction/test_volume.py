"""Silage volume and class projection on synthetic surfaces with known geometry."""

from __future__ import annotations

import numpy as np
import pytest

from labeling.run import Intrinsics
from reconstruction.class_projection import LabeledView, point_classes
from reconstruction.volume import fit_floor, silage_volume


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _windrow_scene(cell: float, rng: np.random.Generator):
    """A floor with a parabolic windrow (height H, width W, length L) and a wall; tilted and shifted."""
    height, width, length = 0.35, 0.9, 4.0
    xs = np.arange(-1.0, length + 1.0, cell / 2)
    ys = np.arange(-1.5, 1.5, cell / 2)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    z = np.where((np.abs(gy) < width / 2) & (gx >= 0) & (gx < length),
                 height * (1 - (2 * gy / width) ** 2), 0.0)
    surface = np.c_[gx.ravel(), gy.ravel(), z.ravel()]
    is_silage = surface[:, 2] > 0
    wall = np.c_[rng.uniform(-1, length + 1, 4000), np.full(4000, 1.5), rng.uniform(0, 1.0, 4000)]
    points = np.r_[surface, wall] + rng.normal(0, 0.002, (len(surface) + len(wall), 3))
    labels = np.r_[is_silage, np.zeros(len(wall), bool)]
    rotation = _rotation(np.array([0.3, -0.2, 1.0]), 0.7) @ _rotation(np.array([1.0, 0, 0]), 2.0)
    points = points @ rotation.T + np.array([0.4, -1.2, 2.5])
    return points, labels, 2.0 / 3.0 * height * width * length, length


@pytest.mark.parametrize("cell", [0.01, 0.02])
def test_volume_of_parabolic_windrow_matches_integral(cell):
    points, labels, true_volume, true_length = _windrow_scene(cell, np.random.default_rng(1))
    result = silage_volume(points, labels, cell)
    assert result.volume_m3 == pytest.approx(true_volume, rel=0.03)
    assert result.length_m == pytest.approx(true_length, rel=0.03)
    assert result.volume_per_m == pytest.approx(true_volume / true_length, rel=0.04)
    assert result.height_map.max() == pytest.approx(0.35, abs=0.01)
    image = result.height_image()
    assert image.shape == (*result.height_map.shape, 3) and image.dtype == np.uint8


def test_volume_fills_gaps_where_silage_was_not_seen():
    points, labels, true_volume, _ = _windrow_scene(0.02, np.random.default_rng(2))
    rng = np.random.default_rng(3)
    keep = ~labels | (rng.random(len(points)) > 0.3)
    result = silage_volume(points[keep], labels[keep], 0.02)
    assert result.volume_m3 == pytest.approx(true_volume, rel=0.04)


def test_volume_without_silage_is_an_error():
    points, labels, _, _ = _windrow_scene(0.02, np.random.default_rng(4))
    with pytest.raises(Exception, match="no silage"):
        silage_volume(points, np.zeros(len(points), bool), 0.02)


def test_point_classes_vote_only_where_visible():
    intrinsics = Intrinsics(64, 48, 50.0, 50.0, 32.0, 24.0)
    pose = np.eye(4)
    depth = np.full((48, 64), 2.0)
    labels = np.zeros((48, 64), np.uint8)
    labels[:, 32:] = 2
    points = np.array([[0.5, 0.0, 2.0],     # right half, on the surface -> class 2
                       [-0.5, 0.0, 2.0],    # left half -> background
                       [0.5, 0.0, 3.0],     # behind the surface (occluded) -> no vote
                       [0.0, 0.0, -1.0]])   # behind the camera -> no vote
    classes = point_classes(points, [LabeledView(pose, depth, labels)], intrinsics, class_count=2)
    assert classes.tolist() == [2, 0, 0, 0]


def _windrow_against_wall(cell: float, hidden_from: float):
    """Floor, a wall face at y = 0, and a parabolic windrow cut off by it whose back (y > hidden_from) is unseen."""
    height, centre, half, length = 0.3, -0.3, 0.45, 3.0
    xs, ys = np.arange(0.0, length, cell / 2), np.arange(-1.5, 0.0, cell / 2)
    gx, gy = (g.ravel() for g in np.meshgrid(xs, ys, indexing="ij"))
    gz = np.clip(height * (1 - ((gy - centre) / half) ** 2), 0.0, None)
    is_silage = gz > 0
    keep = ~is_silage | (gy < hidden_from)
    at_wall = height * (1 - (centre / half) ** 2)
    wz = np.arange(at_wall + 0.02, 0.5, cell / 2)
    wx, wz = (g.ravel() for g in np.meshgrid(xs, wz, indexing="ij"))
    points = np.r_[np.c_[gx, gy, gz][keep], np.c_[wx, np.zeros_like(wx), wz]]
    labels = np.r_[is_silage[keep], np.zeros(len(wx), bool)]
    u = -centre / half
    return points, labels, length * height * half * (u - u ** 3 / 3 + 2 / 3)


def test_volume_fills_the_hidden_back_slope_up_to_the_wall():
    points, labels, true_volume = _windrow_against_wall(0.01, hidden_from=-0.15)
    up = np.array([0.0, 0.0, 1.0])
    filled = silage_volume(points, labels, 0.01, up=up)
    unfilled = silage_volume(points, labels, 0.01, up=up, wall_reach=0.0)
    assert filled.volume_m3 == pytest.approx(true_volume, rel=0.03)
    assert unfilled.volume_m3 < 0.9 * true_volume


def test_floor_with_up_direction_ignores_a_larger_wall():
    rng = np.random.default_rng(5)
    floor = np.c_[rng.uniform(0, 4, 3000), rng.uniform(-0.5, 0, 3000), np.zeros(3000)]
    wall = np.c_[rng.uniform(0, 4, 9000), np.zeros(9000), rng.uniform(0, 1.5, 9000)]
    points = np.r_[floor, wall]
    assert abs(fit_floor(points, 0.01)[1]) > 0.99  # the dominant plane is the wall
    plane = fit_floor(points, 0.01, up=np.array([0.1, 0.0, 1.0]))
    assert plane[2] > 0.99 and abs(plane[3]) < 0.01


def _sagging_alley(cell: float, sag: float, rng: np.random.Generator):
    """A 60 m alley whose floor (and the windrow on it) sags ``sag`` metres at its far end along a parabola, as a
    drifting reconstruction bends it; a curb face behind the windrow outnumbers any straight stretch of floor."""
    height, width, length = 0.3, 0.8, 60.0
    xs = np.arange(-1.0, length + 1.0, cell)
    ys = np.arange(-1.2, 0.6, cell)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    feed = (np.abs(gy) < width / 2) & (gx >= 0) & (gx < length)
    bend = -sag * (gx / length) ** 2
    surface = np.c_[gx.ravel(), gy.ravel(), (bend + np.where(feed, height * (1 - (2 * gy / width) ** 2), 0)).ravel()]
    cx, cz = np.meshgrid(xs, np.arange(0.0, 1.5, cell / 2), indexing="ij")
    curb = np.c_[cx.ravel(), np.full(cx.size, 0.6), (cz - sag * (cx / length) ** 2).ravel()]
    points = np.r_[surface, curb] + rng.normal(0, 0.002, (len(surface) + len(curb), 3))
    labels = np.r_[feed.ravel() & (surface[:, 2] - bend.ravel() > 0), np.zeros(len(curb), bool)]
    return points, labels, 2.0 / 3.0 * height * width * length


def test_a_long_alley_whose_floor_sags_is_measured_from_the_floor_under_each_stretch(monkeypatch):
    import reconstruction.alley_floor

    points, labels, true_volume = _sagging_alley(0.02, 1.1, np.random.default_rng(6))
    up = np.array([0.0, 0.0, 1.0])
    result = silage_volume(points, labels, 0.02, up=up)
    assert result.volume_m3 == pytest.approx(true_volume, rel=0.03)
    monkeypatch.setattr(reconstruction.alley_floor, "STRETCH", 100.0)  # one plane for the whole floor
    single = silage_volume(points, labels, 0.02, up=up)
    assert abs(single.volume_m3 / true_volume - 1) > 0.2  # measured: -1.9 % in stretches, -36 % with one plane
