"""The long demo alley (`barnlab demo --frames N` / `--length M`): the bundled scene's rules over more metres."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.cli import main
from labeling.demo import FPS, FRAME_COUNT, SPEED, DemoScene, frames_for_length, render_frame
from labeling.demo.scene import SEGMENT, VIEW_REACH
from labeling.errors import BarnlabError

LONG = 1200  # 80 s, 36 m: ten stretches of the bundled length


@pytest.fixture(scope="module")
def long_scene() -> DemoScene:
    return DemoScene.build(0, LONG)


def test_the_bundled_length_gives_the_bundled_scene():
    a, b = DemoScene.build(3), DemoScene.build(3, FRAME_COUNT)
    assert a.windrow == b.windrow and len(a.cows) == len(b.cows) == 4
    assert np.array_equal(render_frame(a, 40).color, render_frame(b, 40).color)


def test_a_long_alley_is_as_long_as_the_robot_drives_with_the_bundled_rules(long_scene):
    bundled = DemoScene.build(0)
    travel = SPEED * (LONG - 1) / FPS
    assert long_scene.windrow.length == pytest.approx(travel + 2.1)
    assert long_scene.windrow.x0 == bundled.windrow.x0
    assert len(long_scene.times()) == LONG
    for t in (0.0, 30.0, long_scene.times()[-1]):  # the robot's speed, the same height and distance
        pose = long_scene.world_from_camera(t)
        assert pose[0, 3] == pytest.approx(SPEED * t, abs=0.03)
        assert np.allclose(pose[1:3, 3], bundled.world_from_camera(0.0)[1:3, 3], atol=0.02)
    rules = [(c.coat, c.velocity, c.reach_period, c.heading) for c in bundled.cows]
    assert [(c.coat, c.velocity, c.reach_period, c.heading) for c in long_scene.cows[:4]] == rules


def test_every_stretch_has_cows_in_view_and_a_walking_one_passes_the_camera(long_scene):
    labels = {c.label for c in long_scene.cows}
    assert len(labels) == len(long_scene.cows) == 4 + 3 * 9
    for stretch in range(1, 10):
        t = (stretch * SEGMENT + 0.5) / SPEED  # the camera opposite this stretch's eating cows
        near = long_scene.cows_near(t)
        assert len(near) >= 2 and all(abs(c.origin(t)[0] - stretch * SEGMENT) < VIEW_REACH + SEGMENT for c in near)
        walker = next(c for c in long_scene.cows[4 + 3 * (stretch - 1):][:3] if c.velocity)
        passes = (walker.x) / (walker.velocity + SPEED)  # time it is level with the camera
        assert stretch * SEGMENT - 0.5 < SPEED * passes < (stretch + 1) * SEGMENT
    frame = render_frame(long_scene, int(5.5 * SEGMENT / SPEED * FPS))
    assert (frame.labels >= 2).mean() > 0.02 and (frame.labels == 1).mean() > 0.05


def test_the_long_windrow_stays_a_windrow(long_scene):
    w = long_scene.windrow
    x = np.linspace(w.x0, w.x1, 40001)[1:-1]
    ridge = w.height(x, np.full_like(x, w.center))
    assert ridge.min() > 0 and 0.2 < ridge.max() < 0.4
    assert np.mean(ridge) == pytest.approx(np.mean(DemoScene.build(0).windrow.height(
        np.linspace(-0.5, 4.5, 2000), np.full(2000, w.center))), rel=0.15)  # the same feed per metre
    numeric = np.sum(ridge) * (x[1] - x[0]) * w.cross_section_area()
    assert w.volume() == pytest.approx(numeric, rel=1e-3)
    assert w.volume(w.x0, w.x0 + 5.0) < w.volume() / 5


def test_frames_for_length_and_bad_lengths():
    assert frames_for_length(SPEED * 100 / FPS) == 101
    with pytest.raises(BarnlabError, match="longer than 0 m"):
        frames_for_length(0)


def test_cli_renders_the_requested_length(tmp_path, capsys):
    assert main(["demo", str(tmp_path / "short"), "--no-open", "--length", "0.3"]) == 0
    meta = json.loads((tmp_path / "short" / "runs" / "demo" / "meta.json").read_text())
    assert meta["frame_count"] == frames_for_length(0.3) == len(list((tmp_path / "short" / "runs" / "demo" /
                                                                       "color").iterdir()))
    assert main(["demo", str(tmp_path / "one"), "--no-open", "--frames", "1"]) == 1
    assert "at least 2 frames" in capsys.readouterr().err
    assert not (tmp_path / "one" / "barnlab.sqlite").exists()
