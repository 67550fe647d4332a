"""Masked vs unmasked reconstruction of demo frames where cows eat in front of the camera: build, cache, cancel."""

from __future__ import annotations

import pytest

from tests.support.demo_subset import demo_subset_template, fresh_copy
from labeling.errors import Cancelled
from labeling.project import Project
from reconstruction.cache import cached_result, cached_results
from reconstruction.comparison import masked_vs_unmasked
from reconstruction.tracker import TrackerConfig

FRAMES = list(range(0, 36, 3))
CONFIG = TrackerConfig(voxel_size=0.02)


@pytest.fixture(scope="module")
def template(tmp_path_factory):
    return demo_subset_template(tmp_path_factory.mktemp("demo"), FRAMES, labeled=tuple(range(len(FRAMES))))


def test_builds_both_models_then_reopens_them_from_the_cache(template, tmp_path):
    calls = []
    with Project.open(fresh_copy(template, tmp_path)) as project:
        assert masked_vs_unmasked(project, "demo", CONFIG, missing="nearest", build=False) is None
        assert cached_results(project, "demo") == []
        built = masked_vs_unmasked(project, "demo", CONFIG, missing="nearest",
                                   progress=lambda done, total, text: calls.append((done, total, text)))
        again = masked_vs_unmasked(project, "demo", CONFIG, missing="nearest", build=False)
    masked, unmasked = built.previews
    assert masked.mask_sources == ["annotations(cow,nearest)"] and unmasked.mask_sources == []
    assert len(masked.vertices) > 1000 and len(unmasked.vertices) > len(masked.vertices)  # the cows are left out
    legends = [dict(legend) for legend in built.legends]
    assert "cow" in legends[1] and "silage" in legends[0]
    assert all(len(c) == len(p.vertices) for c, p in zip(built.class_colors, built.previews))
    assert built.volume is not None and built.volume.volume_m3 > 0 and built.volume_problem == ""
    # One span of work: the masked reconstruction fills the first half, the unmasked one the second.
    texts = [text for _, _, text in calls]
    first_unmasked = next(i for i, t in enumerate(texts) if t.startswith("unmasked: "))
    assert first_unmasked > 0 and all(t.startswith("masked: ") for t in texts[:first_unmasked])
    fractions = [done / total for done, total, _ in calls[:-1]]
    assert fractions == sorted(fractions) and fractions[first_unmasked - 1] <= 0.5 < fractions[-1]
    assert texts[-1] == "loading the models"
    assert [p.folder for p in again.previews] == [p.folder for p in built.previews]
    assert again.volume.volume_m3 == pytest.approx(built.volume.volume_m3)


def test_cancelling_the_second_reconstruction_leaves_only_the_first(template, tmp_path):
    def cancel_unmasked(done, total, text):
        if text.startswith("unmasked: "):
            raise Cancelled("comparison")

    with Project.open(fresh_copy(template, tmp_path)) as project:
        with pytest.raises(Cancelled):
            masked_vs_unmasked(project, "demo", CONFIG, progress=cancel_unmasked)
        assert cached_result(project, "demo", CONFIG, "annotations") is not None
        assert cached_result(project, "demo", CONFIG, "none") is None
        assert masked_vs_unmasked(project, "demo", CONFIG, build=False) is None
