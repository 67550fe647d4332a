import numpy as np
import pytest

from labeling import mask_edit


def _square(h=60, w=80, x0=20, y0=10, size=30):
    m = np.zeros((h, w), bool)
    m[y0:y0 + size, x0:x0 + size] = True
    return m


def test_brush_paints_a_band_along_the_polyline_and_eraser_removes_it():
    empty = np.zeros((60, 80), bool)
    painted = mask_edit.stroke(empty, [(10, 30), (70, 30)], radius=3, value=True)
    assert painted[30, 10:71].all() and painted[27:34, 40].all()
    assert not painted[25, 40] and not painted[35, 40] and not painted[30, 2]
    erased = mask_edit.stroke(painted, [(40, 30)], radius=5, value=False)
    assert not erased[30, 36:45].any() and erased[30, 20] and not empty.any()


def test_fill_holes_fills_enclosed_background_only():
    ring = _square()
    ring[20:30, 30:40] = False
    filled = mask_edit.fill_holes(ring)
    assert filled[25, 35] and not filled[5, 5]
    assert np.array_equal(filled, _square())


def test_remove_small_components_keeps_large_parts():
    m = _square()
    m[50:52, 70:72] = True
    cleaned = mask_edit.remove_small_components(m, 10)
    assert np.array_equal(cleaned, _square())
    assert not mask_edit.remove_small_components(m, 10_000).any()


def test_combine_adds_and_subtracts():
    a, b = _square(x0=10), _square(x0=30)
    assert np.count_nonzero(mask_edit.combine(a, b, "add")) == 30 * 50
    assert np.count_nonzero(mask_edit.combine(a, b, "subtract")) == 30 * 20
    with pytest.raises(ValueError):
        mask_edit.combine(a, b, "xor")


def test_polygons_trace_the_outline_within_tolerance():
    polygons = mask_edit.to_polygons(_square(), tolerance=1.0)
    assert len(polygons) == 1
    xy = np.array(polygons[0]).reshape(-1, 2)
    assert len(xy) == 4
    assert set(map(tuple, xy.astype(int))) == {(20, 10), (49, 10), (49, 39), (20, 39)}
    disk = mask_edit.stroke(np.zeros((100, 100), bool), [(50, 50)], 30, True)
    coarse, fine = mask_edit.to_polygons(disk, 3.0)[0], mask_edit.to_polygons(disk, 0.5)[0]
    assert len(coarse) < len(fine)
