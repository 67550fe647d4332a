"""`barnlab batch` on three short demo runs (one with a corrupt depth frame): the local process pool and a real
two-node Ray cluster on this machine run the same tasks into the project cache, skip what is current, report
the broken run's error while the others finish, and leave nothing half-written when cancelled."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from app.cli import main
from labeling.errors import Cancelled, InputError
from labeling.project import Project
from labeling.segmenters.builtin import BuiltinSegmenter
from labeling.segmenters.cache import EmbeddingCache
from reconstruction.batch import batch_tasks, make_engine, run_batch
from reconstruction.cache import cached_result
from reconstruction.results import load_result
from reconstruction.choices import ALLEY_TRACK_WEIGHT
from reconstruction.tracker import TrackerConfig
from tests.support.batch_project import BROKEN_FRAME, BROKEN_RUN, RUNS, batch_project
from tests.support.doubles.semantic import semantic_test_double

GOOD_RUNS = [r for r in RUNS if r != BROKEN_RUN]
CPU = {"config": {"device": "cpu"}}


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> Path:
    return batch_project(tmp_path_factory.mktemp("batch"))


@pytest.fixture
def project(template, tmp_path) -> Path:
    return Path(shutil.copytree(template, tmp_path / "project"))


@pytest.fixture(scope="module")
def ray_cluster():
    """A head and a second node, one CPU each, small object stores; Ray's OOM killer off (a shared machine)."""
    ray = pytest.importorskip("ray")
    from ray.cluster_utils import Cluster

    os.environ["RAY_memory_monitor_refresh_ms"] = "0"
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "object_store_memory": 80 * 2**20,
                                                            "include_dashboard": False})
    cluster.add_node(num_cpus=1, object_store_memory=80 * 2**20)
    ray.init(address=cluster.address, log_to_driver=False)
    yield cluster
    ray.shutdown()
    cluster.shutdown()
    os.environ.pop("RAY_memory_monitor_refresh_ms", None)


def _cache_entries(folder: Path) -> dict[str, list[Path]]:
    root = folder / "cache" / "reconstructions"
    return {run.name: sorted(run.iterdir()) for run in sorted(root.iterdir())} if root.is_dir() else {}


def _check_outcomes(report, folder: Path) -> None:
    assert sorted(o.task.run for o in report.outcomes if o.ok) == GOOD_RUNS
    [failed] = report.failed
    assert failed.task.run == BROKEN_RUN
    assert f"{BROKEN_RUN}/depth/{BROKEN_FRAME:06d}.png" in failed.error and "cannot be decoded" in failed.error
    _check_cache(folder)


def _check_cache(folder: Path, config: TrackerConfig = TrackerConfig(device="cpu")) -> None:
    with Project.open(folder) as project:  # where `barnlab reconstruct` and the app look
        for run in GOOD_RUNS:
            found = cached_result(project, run, config)
            assert found is not None and len(found.frames) == 8
            assert found.mesh().has_triangles()
        assert cached_result(project, BROKEN_RUN, config) is None


def _check_cancel(folder: Path, engine) -> None:
    def stop_at_first_frame(run, done, total, text):
        raise Cancelled("test")

    with pytest.raises(Cancelled):
        run_batch(batch_tasks(folder, "reconstruct", None, CPU), engine, run_progress=stop_at_first_frame)
    for run, entries in _cache_entries(folder).items():
        for entry in entries:  # complete results only, no staging folders left behind
            assert not entry.name.startswith("."), entry
            load_result(entry)
    assert sum(len(e) for e in _cache_entries(folder).values()) < len(GOOD_RUNS)


def test_cli_batch_on_the_process_pool_reports_the_broken_run_and_skips_current_ones_the_second_time(project,
                                                                                                        capsys):
    args = ["batch", "reconstruct", str(project), "--all", "--device", "cpu", "--workers", "2"]
    assert main(args) == 1
    out = capsys.readouterr().out
    assert f"{BROKEN_RUN}: FAILED: {project / 'runs' / BROKEN_RUN / 'depth'}" in out
    assert "2 done, 1 failed, 0 already current" in out
    written = _cache_entries(project)
    assert sorted(written) == GOOD_RUNS and all(len(e) == 1 for e in written.values())
    _check_cache(project, TrackerConfig(device="cpu", track_min_weight=ALLEY_TRACK_WEIGHT))  # the CLI's default
    stamps = {e: e.stat().st_mtime_ns for entries in written.values() for e in entries}

    assert main(args) == 1
    out = capsys.readouterr().out
    assert "0 done, 1 failed, 2 already current" in out
    assert {e: e.stat().st_mtime_ns for entries in _cache_entries(project).values() for e in entries} == stamps


def test_process_pool_cancel_leaves_no_half_written_cache_entry(project):
    engine = make_engine("local", workers=2)
    try:
        _check_cancel(project, engine)
    finally:
        engine.close()


def test_batch_embed_and_volume_fill_their_caches_and_then_skip(project):
    engine = make_engine("local", workers=1)
    try:
        embed = batch_tasks(project, "embed", GOOD_RUNS, {"model": "builtin"})
        report = run_batch(embed, engine)
        assert [o.summary for o in report.outcomes] == ["8 embedded, 0 already cached"] * 2
        assert run_batch(embed, engine).skipped == GOOD_RUNS
        volume = batch_tasks(project, "volume", GOOD_RUNS[:1], CPU)
        [outcome] = run_batch(volume, engine).outcomes
        assert outcome.ok and "m^3 over" in outcome.summary, outcome.error
        assert run_batch(volume, engine).skipped == GOOD_RUNS[:1]
    finally:
        engine.close()
    cache = EmbeddingCache(project / "cache", BuiltinSegmenter())
    assert all(cache.path(run, i).is_file() for run in GOOD_RUNS for i in range(8))
    [stored] = (project / "cache" / "volumes" / GOOD_RUNS[0]).iterdir()
    summary = json.loads(stored.read_text())
    assert summary["volume_m3"] > 0 and summary["classes"] == ["silage"]
    with Project.open(project) as opened:  # the reconstruction it measured is the one `barnlab volume` builds
        assert cached_result(opened, GOOD_RUNS[0], TrackerConfig(device="cpu"), missing="nearest") is not None


def test_batch_prelabel_stores_model_masks_once_per_model(project, tmp_path):
    model = semantic_test_double(tmp_path / "colours.onnx")
    tasks = batch_tasks(project, "prelabel", GOOD_RUNS[:1], {"model_file": str(model)})
    engine = make_engine("local", workers=1)
    try:
        [outcome] = run_batch(tasks, engine).outcomes
        assert outcome.ok and outcome.summary.startswith("stored "), outcome.error
        assert run_batch(tasks, engine).skipped == GOOD_RUNS[:1]
        semantic_test_double(model, pool=True)  # another model in the same file: not current any more
        assert [o.task.run for o in run_batch(tasks, engine).outcomes] == GOOD_RUNS[:1]
    finally:
        engine.close()
    with Project.open(project) as opened:
        assert any(a.source == "model" for i in range(8) for a in opened.annotations(GOOD_RUNS[0], i))


def test_unknown_runs_and_tasks_are_refused_by_name(project):
    with pytest.raises(Exception, match="no run named alley_z"):
        batch_tasks(project, "reconstruct", ["alley_a", "alley_z"], CPU)
    with pytest.raises(Exception, match="unknown batch task"):
        batch_tasks(project, "paint", None, {})
    with pytest.raises(InputError, match="not a barnlab project"):
        batch_tasks(project / "runs", "reconstruct", None, CPU)


def test_ray_cluster_runs_the_same_tasks_then_skips_them(ray_cluster, project):
    import ray

    assert len([n for n in ray.nodes() if n["Alive"]]) == 2
    engine = make_engine("ray")
    try:
        report = run_batch(batch_tasks(project, "reconstruct", None, CPU), engine)
        _check_outcomes(report, project)
        again = run_batch(batch_tasks(project, "reconstruct", None, CPU), engine)
        assert again.skipped == GOOD_RUNS and [o.task.run for o in again.failed] == [BROKEN_RUN]
    finally:
        engine.close()


def test_ray_cancel_leaves_no_half_written_cache_entry(ray_cluster, project):
    engine = make_engine("ray")
    try:
        _check_cancel(project, engine)
    finally:
        engine.close()
