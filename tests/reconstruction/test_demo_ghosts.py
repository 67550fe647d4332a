"""The long-run benchmark's ghost fraction (tests/support/demo_ghosts.py) on points placed in the demo scene:
points inside a cow at some frame's time count, points on the static scene and in empty air do not."""

from __future__ import annotations

import numpy as np

from labeling.demo import DemoScene
from tests.support.demo_ghosts import ghost_fraction, static_distance

SEED, FRAMES = 0, 30


def test_cow_points_count_and_static_or_empty_points_do_not() -> None:
    scene = DemoScene.build(SEED, FRAMES)
    t = scene.times()[FRAMES // 2]
    cow_points = np.array([part.center for cow in scene.cows for part in cow.parts(t)])
    cow_points = cow_points[static_distance(cow_points, scene) > 0.05]  # a muzzle in the feed is no ghost
    floor = np.array([[x, 0.0, 0.0] for x in np.linspace(0.0, 3.0, 50)])
    floor = floor[static_distance(floor, scene) <= 0.02]
    air = np.array([[1.0, 0.0, 5.0], [2.0, 0.5, 6.0]])
    assert len(cow_points) >= 3 and len(floor) >= 10
    others = np.vstack([floor, air])
    points = np.vstack([cow_points, others])
    assert ghost_fraction(points, SEED, FRAMES) == len(cow_points) / len(points)
    assert ghost_fraction(others, SEED, FRAMES) == 0.0
    assert ghost_fraction(np.empty((0, 3)), SEED, FRAMES) == 0.0
