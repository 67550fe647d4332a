"""The volume profile along the alley on a synthetic alley: feed, a stretch where it ran out, a stretch unseen."""

from __future__ import annotations

import csv

import cv2
import numpy as np
import pytest

from labeling.errors import BarnlabError
from reconstruction.volume import silage_volume
from reconstruction.volume_profile import volume_profile, write_profile

CELL, WIDTH = 0.02, 0.9
HEIGHTS = ((0.0, 3.0, 0.3), (4.0, 5.0, 0.15))  # (x from, x to, ridge height) of the windrow's two stretches
UNSEEN = (5.4, 6.1)  # x range of which the model holds nothing (neither feed nor floor)


def _alley(rotation: np.ndarray, shift: np.ndarray):
    """Floor from x = -1 to 7 with a parabolic windrow (cross-section area 2/3 * height * WIDTH) on two stretches;
    nothing between x = 5.4 and 6.1; cameras driving towards -x from x = 6. Moved by ``rotation``, ``shift``."""
    xs, ys = np.arange(-1.0, 7.0, CELL / 2), np.arange(-1.0, 1.0, CELL / 2)
    gx, gy = (g.ravel() for g in np.meshgrid(xs, ys, indexing="ij"))
    ridge = np.zeros_like(gx)
    for start, end, height in HEIGHTS:
        ridge[(gx >= start) & (gx < end)] = height
    gz = np.clip(ridge * (1 - (2 * gy / WIDTH) ** 2), 0.0, None)
    keep = (gx < UNSEEN[0]) | (gx >= UNSEEN[1])
    points = np.c_[gx, gy, gz][keep] @ rotation.T + shift
    cameras = np.c_[np.linspace(6.0, -0.5, 40), np.full(40, -1.5), np.full(40, 1.0)] @ rotation.T + shift
    return points, (gz > 0)[keep], cameras


def _area_per_metre(x: np.ndarray) -> np.ndarray:
    area = np.zeros_like(x)
    for start, end, height in HEIGHTS:
        area[(x >= start) & (x < end)] = 2 / 3 * height * WIDTH
    return area


@pytest.fixture(scope="module")
def profile():
    angle = 0.6
    rotation = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    points, is_silage, cameras = _alley(rotation, np.array([2.0, -3.0, 0.5]))
    volume = silage_volume(points, is_silage, CELL, up=np.array([0.0, 0.0, 1.0]))
    return volume, volume_profile(volume, cameras, "alley", bin_width=0.5)


def test_profile_adds_up_to_the_volume_and_matches_the_cross_section(profile):
    volume, shown = profile
    assert shown.bin_width == pytest.approx(0.5)
    assert shown.total_m3 == pytest.approx(volume.volume_m3, rel=1e-6)  # the height map is float32
    x = 6.0 - shown.centres  # positions count from the first camera (x = 6) in its driving direction (-x)
    exact = _area_per_metre(x)
    ends = 0.5 * shown.bin_width - CELL  # bins whose exact value is the same from end to end, seen throughout
    whole = (_area_per_metre(x - ends) == exact) & (_area_per_metre(x + ends) == exact) & (shown.observed >= 0.99)
    assert whole.sum() >= 10
    assert shown.per_metre[whole] == pytest.approx(exact[whole], rel=0.03, abs=1e-3)


def test_bare_floor_reads_zero_and_an_unseen_stretch_has_no_value(profile):
    _, shown = profile
    statuses = shown.statuses()
    ran_out = np.abs(shown.centres - 2.5) < 0.3  # x from 3 to 4: floor seen, no feed
    assert ran_out.sum() == 2 and (shown.per_metre[ran_out] == 0.0).all()
    assert {statuses[i] for i in np.flatnonzero(ran_out)} == {"observed"}
    unseen = np.abs(shown.centres - 0.25) < 0.1  # x from 5.5 to 6.0
    index = int(np.argmax(unseen))
    assert np.isnan(shown.per_metre[index]) and statuses[index] == "unobserved"
    rows = list(csv.DictReader(shown.csv().splitlines()))
    assert rows[index]["volume_m3_per_m"] == "" and rows[index]["status"] == "unobserved"
    assert float(rows[int(np.argmax(ran_out))]["volume_m3_per_m"]) == 0.0
    assert "1 unobserved" in shown.describe()


def test_cameras_driving_the_other_way_reverse_the_profile(profile):
    volume, shown = profile
    cameras = np.array([volume.grid.origin + t * volume.grid.along for t in np.linspace(-3.0, 4.0, 20)])
    forward = volume_profile(volume, cameras, "alley", 0.5)
    backward = volume_profile(volume, cameras[::-1], "alley", 0.5)
    assert np.allclose(forward.direction, -backward.direction)
    assert forward.total_m3 == pytest.approx(backward.total_m3)
    assert np.allclose(np.nan_to_num(forward.per_metre)[::-1], np.nan_to_num(backward.per_metre), atol=0.05)


def test_write_profile_writes_csv_and_png_and_rejects_a_bad_bin(profile, tmp_path):
    volume, shown = profile
    csv_path, png_path = write_profile(shown, tmp_path / "alley.csv")
    assert (csv_path, png_path) == (str(tmp_path / "alley.csv"), str(tmp_path / "alley.png"))
    assert open(csv_path).read() == shown.csv()
    image = cv2.imread(png_path)
    assert image.shape[0] > 300 and image.shape[1] > 800
    assert sorted(p.name for p in tmp_path.iterdir()) == ["alley.csv", "alley.png"]
    with pytest.raises(BarnlabError, match="bin width must be positive"):
        volume_profile(volume, np.zeros((1, 3)), "alley", 0.0)
