"""Split planner: invariants on random projects, storage, balance report, errors."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.support.labeled_project import make_project
from labeling.errors import BarnlabError
from labeling.split_balance import balance_report
from labeling.splits import SplitPlan, load_split, plan_split, save_split

projects = st.fixed_dictionaries({
    "runs": st.lists(st.integers(3, 40), min_size=1, max_size=4),
    "labeled": st.sampled_from([0.3, 0.7, 1.0]),
    "seed": st.integers(0, 2**16),
})
plans = st.fixed_dictionaries({
    "folds": st.integers(2, 5),
    "buffer": st.integers(0, 6),
    "seconds": st.booleans(),
    "test": st.integers(-1, 3),  # index of a test run, -1 for none
    "seed": st.integers(0, 2**16),
})


def _project(folder: Path, spec: dict):
    runs = {f"run{i}": n for i, n in enumerate(spec["runs"])}
    return make_project(folder, runs, size=(16, 16), seed=spec["seed"], labeled=spec["labeled"], images=False)


def _plan(spec: dict, run_names: list[str], mode: str) -> SplitPlan:
    test = (run_names[spec["test"]],) if 0 <= spec["test"] < len(run_names) else ()
    if spec["seconds"]:
        return SplitPlan(mode, spec["folds"], buffer_seconds=spec["buffer"] / 30.0, test_runs=test, seed=spec["seed"])
    return SplitPlan(mode, spec["folds"], buffer_frames=spec["buffer"], test_runs=test, seed=spec["seed"])


def _check_invariants(project, plan: SplitPlan, result) -> None:
    labeled = {(r.name, i) for r in project.runs() for i in project.labeled_frames(r.name)}
    assert set(result.roles) == labeled
    stamps = {(r.name, f.index): f.timestamp for r in project.runs() for f in project.run(r.name).frames}
    for fold in range(result.folds):
        train, val = set(result.frames(fold, "train")), set(result.frames(fold, "val"))
        assert not train & val
        assert val, f"fold {fold} has no validation frames"
        for role, frames in (("train", train), ("buffer", set(result.frames(fold, "buffer")))):
            for run, index in frames:
                gaps = [abs(index - v) if plan.buffer_seconds is None else abs(stamps[run, index] - stamps[run, v])
                        for r, v in val if r == run]
                reach = plan.buffer_frames if plan.buffer_seconds is None else plan.buffer_seconds
                if role == "train":
                    assert all(g > reach for g in gaps), (run, index, fold)
                else:  # a buffer frame is one the buffer really reaches
                    assert min(gaps) <= reach
    for (run, _), roles in result.roles.items():
        assert (run in plan.test_runs) == all(r == "test" for r in roles)
        assert run in plan.test_runs or "test" not in roles
        if plan.mode == "blocks" and run not in plan.test_runs:
            assert roles.count("val") == 1
    if plan.mode == "blocks":  # the validation block of a run is contiguous in its annotated frames
        for fold in range(result.folds):
            for run in (r for r in result.runs() if r not in plan.test_runs):
                order = [i for r, i in result.roles if r == run]
                picked = [j for j, i in enumerate(order) if result.roles[run, i][fold] == "val"]
                assert picked == list(range(picked[0], picked[-1] + 1))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(projects, plans, st.sampled_from(["blocks", "leave-one-run-out"]))
def test_split_invariants_on_random_projects(project_spec, plan_spec, mode):
    with tempfile.TemporaryDirectory() as tmp:
        with _project(Path(tmp) / "p", project_spec) as project:
            names = [r.name for r in project.runs()]
            plan = _plan(plan_spec, names, mode)
            labeled = {n: len(project.labeled_frames(n)) for n in names}
            fold_runs = [n for n in names if labeled[n] and n not in plan.test_runs]
            too_short = mode == "blocks" and any(labeled[n] < plan.folds for n in fold_runs)
            if not fold_runs or too_short or (mode != "blocks" and len(fold_runs) < 2):
                with pytest.raises(BarnlabError):
                    plan_split(project, plan)
                return
            result = plan_split(project, plan)
            _check_invariants(project, plan, result)
            assert plan_split(project, plan).roles == result.roles  # deterministic for a seed
            if mode == "leave-one-run-out":
                assert result.folds == len(fold_runs)
            save_split(project, "s", result)
            loaded = load_split(project, "s")
            assert loaded.roles == result.roles and loaded.plan == result.plan


def test_seed_changes_the_block_order_and_buffer_is_in_run_frame_indices(tmp_path):
    with make_project(tmp_path / "p", {"a": 60, "b": 60}, size=(16, 16), images=False) as project:
        results = [plan_split(project, SplitPlan(folds=5, buffer_frames=3, seed=s)) for s in range(4)]
        assert len({tuple(sorted(r.roles.items())) for r in results}) > 1
        # the buffer reaches 3 frame indices on each side of the validation block
        r = results[0]
        val = [i for (run, i), roles in r.roles.items() if run == "a" and roles[0] == "val"]
        buffer = sorted(i for (run, i), roles in r.roles.items() if run == "a" and roles[0] == "buffer")
        expected = sorted({j for j in range(min(val) - 3, max(val) + 4) if 0 <= j < 60} - set(val))
        assert buffer == expected


def test_store_list_delete_and_replace(tmp_path):
    with make_project(tmp_path / "p", {"a": 20, "b": 20}, size=(16, 16), images=False) as project:
        result = plan_split(project, SplitPlan(folds=4, buffer_frames=1, test_runs=("b",), seed=7))
        save_split(project, "cv", result)
        assert [s.name for s in project.splits()] == ["cv"]
        assert project.splits()[0].params == {"mode": "blocks", "folds": 4, "buffer_frames": 1,
                                              "buffer_seconds": None, "test_runs": ["b"], "seed": 7}
        with pytest.raises(BarnlabError, match="exists"):
            save_split(project, "cv", result)
        save_split(project, "cv", plan_split(project, SplitPlan(folds=2)), replace=True)
        assert load_split(project, "cv").folds == 2
        project.delete_split("cv")
        assert project.splits() == []


def test_errors_name_the_problem(tmp_path):
    with make_project(tmp_path / "p", {"a": 4, "b": 10}, size=(16, 16), images=False) as project:
        with pytest.raises(BarnlabError, match="'a' has 4 annotated frames, fewer than the 5 folds; use 4 folds "
                                               "or fewer, or make 'a' a test run$") as error:
            plan_split(project, SplitPlan(folds=5))
        assert error.value.setting == "folds"
        with pytest.raises(BarnlabError, match="no run named 'nope'"):
            plan_split(project, SplitPlan(test_runs=("nope",)))
        with pytest.raises(BarnlabError, match="at least 2"):
            plan_split(project, SplitPlan("leave-one-run-out", test_runs=("a",)))
        with pytest.raises(BarnlabError, match="not both"):
            SplitPlan(buffer_frames=2, buffer_seconds=1.0)
    with make_project(tmp_path / "empty", {"a": 10}, size=(16, 16), labeled=0.0, images=False) as project:
        with pytest.raises(BarnlabError, match="no annotated frames"):
            plan_split(project, SplitPlan())


def test_balance_report_counts_pixels_and_warns_on_missing_class(tmp_path):
    with make_project(tmp_path / "p", {"a": 30, "b": 12}, size=(16, 16), seed=3, images=False) as project:
        result = plan_split(project, SplitPlan(folds=3, test_runs=("b",)))
        report = balance_report(project, result)
        for fold in range(3):
            rows = {r.role: r for r in report.rows if r.fold == fold}
            assert sum(r.frames for r in rows.values()) == 30
            expected = sum(a.area for a in project.annotations(run="a", class_name="silage")
                           if result.roles["a", a.frame_index][fold] == "val")
            assert rows["val"].pixels["silage"] == expected
            cows = {a.frame_index for a in project.annotations(run="a", class_name="cow")
                    if result.roles["a", a.frame_index][fold] == "val"}
            assert rows["val"].fraction["cow"] == pytest.approx(len(cows) / rows["val"].frames)
        test_row = next(r for r in report.rows if r.role == "test")
        assert test_row.fold is None and test_row.frames == 12
        # remove every cow of one validation block: that fold must warn
        val0 = {i for (run, i), roles in result.roles.items() if run == "a" and roles[0] == "val"}
        for a in project.annotations(run="a", class_name="cow"):
            if a.frame_index in val0:
                project.delete_annotation(a.id)
        report = balance_report(project, result)
        assert "fold 0: validation set has no 'cow'" in report.warnings
        assert not any(w.startswith("fold 1: validation") for w in report.warnings)


def test_timeline_spans_cover_the_run_in_order(tmp_path):
    with make_project(tmp_path / "p", {"a": 25}, size=(16, 16), images=False) as project:
        result = plan_split(project, SplitPlan(folds=5, buffer_frames=2, seed=1))
        for fold in range(5):
            spans = result.timeline(fold)["a"]
            assert spans[0][0] == 0 and spans[-1][1] == 24
            assert all(a[1] + 1 == b[0] and a[2] != b[2] for a, b in zip(spans, spans[1:]))
            assert [s[2] for s in spans].count("val") == 1
