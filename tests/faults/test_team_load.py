"""Annotator processes labeling one project at once, some frames on two lists, one process killed mid-way:
nothing reported as saved is lost and every concurrent save is detected (the fast variant of
tests/benchmarks/team.py)."""

from __future__ import annotations

from pathlib import Path

from labeling.project import Project
from tests.support.team_load import RUN, check, make_load_project, plan, run_load


def test_annotators_at_once_lose_nothing_and_every_conflict_is_detected(tmp_path: Path) -> None:
    lists, total = plan(4, 24, 6, seed=1)
    folder = make_load_project(tmp_path / "project", total, tmp_path)
    held = sorted(set(lists[1][:8]) & set(lists[2][:8]))  # frames on two lists, open in a third person's window
    with Project.open(folder) as visitor:
        visitor.user = "visitor"
        for index in held:
            visitor.claim_frame(RUN, index)
        result = run_load(folder, lists, tmp_path / "go", think=0.02, kill_after=8)
        for index in held:
            visitor.release_frame(RUN, index)
    report = check(folder, result, lists)
    assert result.killed == ["annotator0"]
    assert report.saves >= 4 * 24
    refused = [e for e in result.events if e["event"] == "claimed"]
    assert held and {(e["frame"], e["by"]) for e in refused} >= {(i, "visitor") for i in held}
    conflicts = [e for e in result.events if e["event"] == "conflict"]
    assert all(e["by"].startswith("annotator") and e["by"] != e["user"] for e in conflicts)


def test_on_postgresql_a_killed_server_loses_nothing_reported_saved(tmp_path: Path, postgres_server,
                                                                    monkeypatch) -> None:
    from labeling.project_location import CACHE_ENV, FRAMES_ROOT_ENV

    monkeypatch.setenv(FRAMES_ROOT_ENV, str(tmp_path))
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "shared-cache"))
    lists, total = plan(4, 24, 6, seed=2)
    url = make_load_project(postgres_server.database(), total, tmp_path)
    result = run_load(url, lists, tmp_path / "go", think=0.02, kill_after=6, server=postgres_server)
    report = check(url, result, lists)
    assert result.killed == ["server"] and report.lost > 0  # they were told, kept their masks and retried
    assert report.saves >= 4 * 24
