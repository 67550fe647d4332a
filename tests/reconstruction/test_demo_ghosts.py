"""The long-run benchmark's ghost fraction (tests/support/demo_ghosts.py) on points placed in the demo scene:
points inside a cow at some frame's time count, points on the static scene and in empty air do not; a drifted model
is mapped back into the demo's world stretch by stretch."""

from __future__ import annotations

import numpy as np

from labeling.demo import DemoScene
from tests.support.demo_ghosts import ghost_fraction, ghost_fractions, static_distance, to_demo_world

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


def test_a_drifted_model_is_mapped_back_stretch_by_stretch() -> None:
    # a camera every 5 cm along x whose estimate turns slowly (1 degree per metre about z), points beside it
    truth = np.array([np.eye(4) for _ in range(201)])
    truth[:, 0, 3] = np.linspace(0.0, 10.0, 201)
    estimated = truth.copy()
    for k, pose in enumerate(estimated):
        angle = np.radians(k * 0.05)
        turn = np.eye(4)
        turn[:2, :2] = [[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]]
        estimated[k] = turn @ pose
    world = np.array([[x, 1.5, 0.2] for x in np.linspace(0.0, 10.0, 101)])  # 1.5 m across, as the fence
    # the model holds each point where the camera nearest to it put it
    nearest = np.rint(world[:, 0] / 0.05).astype(int)
    model = np.array([(estimated[k] @ np.linalg.inv(truth[k]) @ np.append(p, 1.0))[:3]
                      for k, p in zip(nearest, world)])
    assert np.abs(model - world).max() > 0.5  # the drift moved the far end by more than half a metre
    assert np.abs(to_demo_world(model, estimated, truth) - world).max() < 0.02  # within the ghost distance


def test_several_point_sets_give_each_its_own_share() -> None:
    scene = DemoScene.build(SEED, FRAMES)
    t = scene.times()[FRAMES // 2]
    cow_points = np.array([part.center for cow in scene.cows for part in cow.parts(t)])
    cow_points = cow_points[static_distance(cow_points, scene) > 0.05]
    air = np.array([[1.0, 0.0, 5.0], [2.0, 0.5, 6.0]])
    sets = [np.vstack([cow_points, air]), air, np.empty((0, 3))]
    assert ghost_fractions(sets, SEED, FRAMES) == [ghost_fraction(s, SEED, FRAMES) for s in sets]
    assert ghost_fractions(sets, SEED, FRAMES)[:2] == [len(cow_points) / (len(cow_points) + 2), 0.0]
