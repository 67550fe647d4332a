"""Several annotators on one project, without Qt: authors, claims on frames, frame versions and conflicts."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from labeling import claims
from labeling.actions import delete_annotation
from labeling.frame_state import next_unlabeled
from labeling.project import Project
from labeling.project_team import CLAIM_IDLE, EditConflict, current_user
from labeling.run import FrameRef, Intrinsics, Run
from tests.support.claim_windows import window_process
from tests.support.store_backends import raw_rows

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def folder(store_location, tmp_path: Path):
    """A project of 12 frames (never read), in a folder or on the PostgreSQL server: each test runs on both."""
    location = store_location()
    with Project.create(location) as project:
        project.add_run(Run("run", Intrinsics(64, 48, 50.0, 50.0, 32.0, 24.0), 1000.0,
                            [FrameRef(i, i / 30, tmp_path / f"{i}.png") for i in range(12)]))
    return location


def session(folder, user: str) -> Project:
    project = Project.open(folder)
    project.user = user
    return project


def blob(shift: int = 0) -> np.ndarray:
    mask = np.zeros((48, 64), bool)
    mask[10:30, 10 + shift:40 + shift] = True
    return mask


def test_user_name_comes_from_the_setting_then_the_environment_then_the_login(monkeypatch) -> None:
    monkeypatch.setenv("BARNLAB_USER", "  greta ")
    assert current_user("anna") == "anna"
    assert current_user(None) == current_user("") == "greta"
    monkeypatch.delenv("BARNLAB_USER")
    import getpass
    assert current_user() == getpass.getuser()


def test_each_annotation_records_its_author(folder, monkeypatch) -> None:
    monkeypatch.setenv("BARNLAB_USER", "greta")
    with Project.open(folder) as project:
        assert project.user == "greta"
        added = project.add_annotation("run", 2, "cow", blob(), "manual")
        project.user = "anna"
        project.add_annotations([("run", 3, "cow", blob(), "manual", {}), ("run", 4, "silage", blob(), "manual", {})])
    with Project.open(folder, write=False) as project:
        assert [(a.frame_index, a.author) for a in project.annotations("run")] == [(2, "greta"), (3, "anna"),
                                                                                   (4, "anna")]
        assert [p.describe() for p in project.progress_by_person()] == ["anna: 2 frames, 2 annotations",
                                                                        "greta: 1 frames, 1 annotations"]
        assert project.progress_by_person("run")[1].user == "greta"
    # undo of a delete puts the annotation back with its author, whoever undoes it
    with session(folder, "anna") as project:
        gone = delete_annotation(project, "run", 2, added.id)
        assert project.restore_annotation(gone).author == "greta"


def test_opening_a_frame_claims_it_and_others_see_and_skip_it(folder) -> None:
    with session(folder, "anna") as anna, session(folder, "greta") as greta:
        assert claims.open_frame(anna, "run", 3).user == "anna"
        held = claims.open_frame(greta, "run", 3)  # greta opens the same frame: anna keeps it
        assert (held.user, held.frame_index) == ("anna", 3)
        assert claims.claimed_by_others(greta, "run") == {3: "anna"}
        assert claims.claimed_by_others(anna, "run") == {}
        states = {i: "todo" for i in range(12)}
        assert next_unlabeled(states, 2, claims.claimed_by_others(greta, "run")) == 4  # Space passes frame 3
        assert next_unlabeled(states, 2) == 3
        claims.leave_frame(greta, "run", 3)  # greta holds no claim there: anna's stays
        assert claims.claimed_by_others(greta, "run") == {3: "anna"}
        claims.leave_frame(anna, "run", 3)  # released on close
        assert claims.claimed_by_others(greta, "run") == {}
        assert claims.open_frame(greta, "run", 3).user == "greta"
        claims.open_frame(anna, "run", 5)
        claims.open_frame(anna, "run", 6, leaving=("run", 5))  # moving on releases the frame left
        assert claims.claimed_by_others(greta, "run") == {6: "anna"}


def test_a_claim_expires_after_ten_idle_minutes_and_edits_keep_it_alive(folder) -> None:
    with session(folder, "anna") as anna, session(folder, "greta") as greta:
        start = anna.claim_frame("run", 5).seen
        assert set(greta.claims("run", now=start + CLAIM_IDLE - 1)) == {5}
        assert greta.claims("run", now=start + CLAIM_IDLE + 1) == {}  # expired: nobody sees it any more
        assert greta.claim_frame("run", 5, now=start + CLAIM_IDLE - 1).user == "anna"
        assert greta.claim_frame("run", 5, now=start + CLAIM_IDLE + 1).user == "greta"  # taken over after expiry

        later = anna.claim_frame("run", 6, now=start - CLAIM_IDLE + 5).seen  # anna opened frame 6 long ago...
        assert greta.claims("run", now=start + 10) == {5: greta.claims("run")[5]}
        assert later < greta.claims("run", now=start + 10).get(5).seen
        anna.add_annotation("run", 6, "cow", blob(), "manual")  # ...and saving on it now renews the claim
        assert greta.claims("run")[6].user == "anna"


def test_saving_over_someone_elses_newer_edit_is_refused(folder) -> None:
    with session(folder, "anna") as anna, session(folder, "greta") as greta:
        for project in (anna, greta):  # both have frame 4 on screen (greta anyway, though anna claimed it)
            claims.open_frame(project, "run", 4)
            project.see_frame("run", 4)
        mine = anna.add_annotation("run", 4, "cow", blob(), "manual")
        assert anna.frame_version("run", 4) == (1, "anna")
        with pytest.raises(EditConflict, match="frame 4 of run 'run' changed after you opened it "
                                               r"\(anna saved it\); your change was not saved") as caught:
            greta.add_annotation("run", 4, "silage", blob(5), "manual")
        assert caught.value.by == "anna"
        for change in (lambda: greta.update_annotation(mine.id, blob(9)), lambda: greta.delete_annotation(mine.id),
                       lambda: greta.set_frame_status("run", 4, "done"),
                       lambda: greta.replace_annotations("run", 4, ["cow"], ["manual"], [])):
            with pytest.raises(EditConflict):
                change()
        assert [(a.id, a.author) for a in anna.annotations("run", 4)] == [(mine.id, "anna")]  # nothing overwritten
        assert anna.frame_statuses("run")[4] == "todo" and anna.frame_version("run", 4) == (1, "anna")

        assert greta.see_frame("run", 4) == 1  # Reload: greta sees anna's mask, then her edit goes in
        greta.update_annotation(mine.id, blob(9))
        greta.set_frame_status("run", 4, "done")  # her own change does not stand in her way
        assert anna.frame_version("run", 4) == (3, "greta")
        with pytest.raises(EditConflict, match=r"\(greta saved it\)"):
            anna.delete_annotation(mine.id)  # anna's undo of her accept now meets greta's change
        np.testing.assert_array_equal(anna.annotation(mine.id).mask(), blob(9))


def test_same_user_in_two_windows_is_told_so(folder) -> None:
    with session(folder, "anna") as one, session(folder, "anna") as two:
        one.see_frame("run", 1)
        two.see_frame("run", 1)
        one.add_annotation("run", 1, "cow", blob(), "manual")
        with pytest.raises(EditConflict, match=r"\(you saved it in another window\)"):
            two.add_annotation("run", 1, "cow", blob(), "manual")


def test_frames_a_session_never_opened_are_changed_without_a_check(folder) -> None:
    with session(folder, "anna") as anna, session(folder, "greta") as greta:
        greta.add_annotation("run", 7, "cow", blob(), "manual")
        anna.add_annotation("run", 7, "cow", blob(3), "manual")  # the command line: one-shot, sees what is there
        assert anna.frame_version("run", 7) == (2, "anna")


def test_a_rolled_back_change_counts_nothing_as_seen(folder) -> None:
    with session(folder, "anna") as anna, session(folder, "greta") as greta:
        anna.see_frame("run", 8)
        with pytest.raises(Exception):
            anna.add_annotation("run", 8, "no such class", blob(), "manual")
        greta.see_frame("run", 8)
        anna.add_annotation("run", 8, "cow", blob(), "manual")  # anna's version is still the one she saw
        with pytest.raises(EditConflict):
            greta.add_annotation("run", 8, "cow", blob(), "manual")


CLAIMER = """
import sys, time
from pathlib import Path
from labeling.project import Project
project = Project.open(sys.argv[1])
project.user = sys.argv[2]
go = Path(sys.argv[3])
print("ready", flush=True)
while not go.exists():
    time.sleep(0.002)
print(project.claim_frame("run", 9).user, flush=True)
"""


def test_of_processes_claiming_one_frame_at_once_exactly_one_gets_it(folder, tmp_path: Path) -> None:
    go = tmp_path / "go"
    procs = [subprocess.Popen([sys.executable, "-c", CLAIMER, str(folder), f"user{i}", str(go)], cwd=REPO,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for i in range(6)]
    for proc in procs:
        assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
    go.touch()
    holders = []
    for proc in procs:
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == 0, err
        holders.append(out.strip())
    assert len(set(holders)) == 1 and holders[0] in {f"user{i}" for i in range(6)}
    with Project.open(folder, write=False) as project:
        assert project.claims("run")[9].user == holders[0]


def test_annotations_from_before_authors_were_recorded_count_as_unknown(folder) -> None:
    with session(folder, "anna") as anna:
        anna.add_annotations([("run", i, "cow", blob(), "manual", {}) for i in (1, 2)])
    raw_rows(folder, "UPDATE annotations SET author = '' WHERE frame_id = (SELECT id FROM frames WHERE idx = 1)")
    with Project.open(folder, write=False) as project:
        assert [p.describe() for p in project.progress_by_person()] == ["anna: 1 frames, 1 annotations",
                                                                        "unknown: 1 frames, 1 annotations"]



def test_the_next_window_releases_what_a_crashed_window_of_the_same_user_held(folder, tmp_path: Path) -> None:
    ledger = tmp_path / "ledger"
    window_process(folder, "greta", "run", 5, ledger, crash=True)
    window_process(folder, "anna", "run", 9, ledger, crash=True)
    still_open = window_process(folder, "greta", "run", 7, ledger, crash=False)
    with session(folder, "greta") as project:
        assert sorted(project.claims("run")) == [5, 7, 9]
        released = claims.release_abandoned(project, claims.ClaimLedger(ledger))
        assert [(c.frame_index, c.user) for c in released] == [(5, "greta")]
        assert sorted(project.claims("run")) == [7, 9]  # greta's open window and anna's claim stay
        assert claims.release_abandoned(project, claims.ClaimLedger(ledger)) == []  # its record is gone
        still_open.stdin.close()
        assert still_open.wait(timeout=60) == 0  # closed without releasing: gone too, now
        assert [c.frame_index for c in claims.release_abandoned(project, claims.ClaimLedger(ledger))] == [7]
        assert sorted(project.claims("run")) == [9]
    with session(folder, "anna") as project:
        assert [c.frame_index for c in claims.release_abandoned(project, claims.ClaimLedger(ledger))] == [9]
        assert project.claims("run") == {}


def test_the_ledger_forgets_a_frame_left_and_claims_that_expired(folder, tmp_path: Path) -> None:
    import json
    import time

    gone = claims.ClaimLedger(tmp_path / "ledger", pid=2 ** 22 + 12345)  # above Linux's largest pid: no process
    with session(folder, "greta") as project:
        claims.open_frame(project, "run", 3, ledger=gone)
        assert json.loads(gone.path.read_text())["frame"] == 3
        claims.leave_frame(project, "run", 3, gone)
        assert not gone.path.exists() and project.claims("run") == {}
        claims.open_frame(project, "run", 4, ledger=gone)
    assert [r["frame"] for r in claims.ClaimLedger(tmp_path / "ledger").abandoned()] == [4]
    record = json.loads(gone.path.read_text())
    gone.path.write_text(json.dumps({**record, "seen": time.time() - CLAIM_IDLE - 1}))  # expired by now
    assert claims.ClaimLedger(tmp_path / "ledger").abandoned() == [] and not gone.path.exists()
