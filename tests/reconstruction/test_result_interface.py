"""A result fresh from the tracker, the one reconstruct writes, and the one read back from the cache answer alike:
the same sentence, share, poses and surface, and the silage volume does not care which it is given."""

from __future__ import annotations

import json

import numpy as np
import pytest

from labeling.errors import InputError
from reconstruction.cache import cached_result
from reconstruction.mask_sources import build_mask_sources
from reconstruction.pipeline import reconstruct
from reconstruction.results import Reconstruction, load_result, write_result
from reconstruction.silage import measure_silage
from reconstruction.tracker import Tracker, TrackerConfig
from reconstruction.tracking_result import TrackedRun
from tests.support.demo_subset import demo_subset_project

CONFIG = TrackerConfig(device="cpu", voxel_size=0.02)


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """The demo's first 8 frames at a stride of 3, exact masks on frames 0, 3 and 6: tracked once, then written to
    the cache by reconstruct and read back; and tracked once more, written to a folder of its own."""
    folder = tmp_path_factory.mktemp("interface")
    project, _ = demo_subset_project(folder / "project", list(range(0, 24, 3)), labeled=(0, 3, 6))
    written = reconstruct(project, "demo", CONFIG, "annotations", missing="nearest")
    cached = cached_result(project, "demo", CONFIG, "annotations", missing="nearest")
    sources = build_mask_sources("annotations", project, "demo", ("cow",), "nearest", None)
    live = Tracker(CONFIG).run(project.run("demo"), sources)
    fresh = write_result(live, folder / "out", "demo")
    yield project, written, cached, live, fresh
    project.close()


def test_written_and_cached_results_are_one_type_with_equal_descriptions(results):
    _, written, cached, _, _ = results
    assert type(written) is type(cached) is Reconstruction
    assert written.describe() == cached.describe()
    described = written.describe()
    assert described.startswith("8 frames on CPU:0: ") and described.endswith("masks: annotations(cow,nearest)")
    assert written.share() == cached.share() and written.frames == cached.frames and written.config == cached.config
    assert written.created == cached.created and written.mask_sources == cached.mask_sources
    assert written.mesh_path == cached.mesh_path == written.folder / "mesh.ply" and cached.mesh_path.is_file()
    assert np.allclose(written.trajectory.poses, cached.trajectory.poses, atol=1e-6)
    assert np.array_equal(written.trajectory.timestamps, cached.trajectory.timestamps)


def test_a_live_result_describes_itself_as_its_written_folder_does(results):
    _, _, _, live, fresh = results
    assert isinstance(live, TrackedRun) and isinstance(fresh, TrackedRun)
    assert live.describe() == fresh.describe() == load_result(fresh.folder).describe()
    assert live.share() == fresh.share() and live.status == fresh.status
    assert live.frame_poses().keys() == fresh.frame_poses().keys()
    assert all(np.allclose(live.frame_poses()[i], pose, atol=1e-6) for i, pose in fresh.frame_poses().items())
    points = live.surface_points()
    assert points.shape[1] == 3 and len(points) > 1000
    assert np.allclose(np.sort(points, axis=0), np.sort(load_result(fresh.folder).surface_points(), axis=0), atol=1e-5)


def test_the_volume_does_not_depend_on_which_result_it_is_given(results):
    project, _, _, live, fresh = results
    stored = load_result(fresh.folder)
    points = stored.surface_points()  # the live model's points, in the order points.ply holds them
    from_live, from_folder = (measure_silage(project, "demo", r, points=points) for r in (live, stored))
    assert from_live.volume_m3 > 0.1 and from_live.describe() == from_folder.describe()
    # each result's own points: the same surface, listed in another order (the floor fit sorts them first)
    assert measure_silage(project, "demo", live).volume_m3 == pytest.approx(from_folder.volume_m3, rel=1e-3)


def test_a_status_file_that_describes_no_reconstruction_names_the_file(results, tmp_path):
    _, written, _, _, _ = results
    import shutil

    copy = shutil.copytree(written.folder, tmp_path / "copy")
    document = json.loads((copy / "status.json").read_text())
    document["frames"][1] = ["tracked"]
    (copy / "status.json").write_text(json.dumps(document))
    with pytest.raises(InputError, match="status.json: does not describe a reconstruction"):
        load_result(copy)


@pytest.mark.parametrize("corrected, surface", [(True, "shifted"), (False, "plain")])
def test_a_result_from_before_the_refined_raycast_reads_back_with_the_raycast_it_used(results, tmp_path, corrected,
                                                                                      surface):
    _, written, _, _, _ = results
    import shutil

    copy = shutil.copytree(written.folder, tmp_path / "old")
    document = json.loads((copy / "status.json").read_text())
    del document["config"]["raycast"], document["config"]["bend_angle"], document["config"]["track_min_weight"]
    document["config"]["raycast_correction"] = corrected
    (copy / "status.json").write_text(json.dumps(document))
    config = load_result(copy).config
    assert config.raycast == surface and config.voxel_size == written.config.voxel_size
    assert config.track_min_weight == 0.0  # older still: tracked against all the surface
