"""Two annotators' windows on one project: claims in the strip, Space skips them, others' masks appear, a
conflicting save shows the dialog with Reload, and undo stays consistent."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import Qt
from PySide6.QtWidgets import QMessageBox

from labeling.project import Project
from tests.support.app_gui import isolated_settings  # noqa: F401 (autouse fixture)
from tests.support.app_gui import key, make_window
from tests.support.claim_windows import window_process
from tests.support.labeled_project import make_project

STROKE = [(12.0, 12.0), (30.0, 20.0)]


@pytest.fixture
def windows(qtbot, tmp_path):
    folder = tmp_path / "project"
    make_project(folder, {"alley": 10}, labeled=0.0).close()
    pair = []
    for name in ("anna", "greta"):
        window = make_window(qtbot)
        assert window.open_project(folder)
        window.team.set_user(name)
        pair.append(window)
    return pair


def brush_and_accept(window) -> None:
    """With no mask selected, a brush stroke makes a proposal; Enter accepts it (source manual)."""
    window.editor.select_annotation(None)
    window.editor.stroke(STROKE, erase=False)
    window.editor.accept()


def test_frames_open_elsewhere_are_marked_and_skipped_with_space(qtbot, windows):
    anna, greta = windows
    anna.editor.go_to(3)
    greta.editor.go_to(2)
    qtbot.waitUntil(lambda: greta.team.others == {3: "anna"}, timeout=2000)
    assert greta.strip.claims == {3: "anna"}
    key(qtbot, greta, Qt.Key.Key_Space)
    assert greta.editor.index == 4  # frame 3 is anna's: Space passes it
    greta.editor.go_to(3)  # greta may still look at it; anna keeps it
    assert "in progress: anna" in greta.frame_label.text()
    assert Project.open(greta.editor.project.folder, write=False).claims("alley")[3].user == "anna"
    anna.editor.go_to(6)  # anna moves on: the claim is released, greta's window takes it
    qtbot.waitUntil(lambda: greta.team.holder == "greta", timeout=2000)
    assert "in progress" not in greta.frame_label.text()
    anna.close()  # closing releases anna's frame 6
    qtbot.waitUntil(lambda: greta.team.others == {}, timeout=2000)


def test_another_annotators_mask_appears_within_two_seconds(qtbot, windows):
    anna, greta = windows
    anna.editor.go_to(5)
    greta.editor.go_to(5)
    brush_and_accept(anna)
    qtbot.waitUntil(lambda: [a.author for a in greta.editor.annotations] == ["anna"], timeout=2000)
    qtbot.waitUntil(lambda: greta.editor.states[5] == "in_progress", timeout=2000)
    assert "anna 1" in greta.status.team_label.text()


def test_a_conflicting_save_shows_the_dialog_and_reload_keeps_the_proposal(qtbot, windows, monkeypatch):
    anna, greta = windows
    for window in windows:
        window.team.timer.stop()  # each looks for the other's saves only where the test says
        window.editor.go_to(7)
    qtbot.wait(20)  # both frames are on screen
    brush_and_accept(anna)  # greta has not looked again since
    shown = []

    def answer(box):
        shown.append(box.text())
        next(b for b in box.buttons() if b.text() == "Reload").click()
        return 0

    monkeypatch.setattr(QMessageBox, "exec", answer)
    undo_before = greta.editor.undo_stack.index()
    brush_and_accept(greta)
    assert len(shown) == 1 and "changed after you opened it (anna saved it); your change was not saved" in shown[0]
    with Project.open(greta.editor.project.folder, write=False) as project:
        assert [a.author for a in project.annotations("alley", 7)] == ["anna"]  # nothing overwritten
    # the refused accept is not on the undo stack; Reload showed anna's mask, the proposal waits to be accepted
    assert greta.editor.undo_stack.index() == undo_before + 1  # only the brush stroke on the proposal
    assert [a.author for a in greta.editor.annotations] == ["anna"]
    assert greta.editor.proposal is not None and greta.editor.proposal.mask.any()
    greta.editor.accept()
    assert [a.author for a in greta.editor.annotations] == ["anna", "greta"]
    greta.editor.undo_stack.undo()  # undo takes back greta's accept only
    assert [a.author for a in greta.editor.annotations] == ["anna"]
    assert len(shown) == 1

    anna.team.poll()  # anna's window shows greta's changes: her next save goes in over them
    brush_and_accept(anna)
    assert len(shown) == 1
    greta.editor.undo_stack.redo()  # anna's new mask is unseen by greta: her redo is refused too, and dropped
    assert len(shown) == 2 and "anna saved it" in shown[1]
    with Project.open(greta.editor.project.folder, write=False) as project:
        assert [a.author for a in project.annotations("alley", 7)] == ["anna", "anna"]
    assert not greta.editor.undo_stack.canRedo()
    np.testing.assert_array_equal(greta.editor.masks[-1], anna.editor.masks[-1])


def test_an_undo_that_jumps_to_a_frame_changed_elsewhere_is_refused(qtbot, windows, monkeypatch):
    anna, greta = windows
    greta.editor.go_to(2)
    qtbot.wait(20)
    brush_and_accept(greta)
    greta.editor.go_to(4)
    anna.editor.go_to(2)
    qtbot.wait(20)
    brush_and_accept(anna)  # anna adds to greta's frame 2 once greta has left it
    qtbot.waitUntil(lambda: "anna" in [p.user for p in greta.team.progress], timeout=2000)  # greta saw it saved
    shown = []
    monkeypatch.setattr(QMessageBox, "exec", lambda box: shown.append(box.text()) or 0)  # "Not now"
    greta.editor.undo_stack.undo()  # jumps back to frame 2: what anna saved there was not seen by greta
    assert greta.editor.index == 2 and len(shown) == 1 and "(anna saved it)" in shown[0]
    with Project.open(greta.editor.project.folder, write=False) as project:
        assert [a.author for a in project.annotations("alley", 2)] == ["greta", "anna"]
    assert [a.author for a in greta.editor.annotations] == ["greta", "anna"]  # the frame as it is now


def test_working_on_a_frame_keeps_its_claim_alive(qtbot, windows):
    anna, _greta = windows
    anna.editor.go_to(8)
    with Project.open(anna.editor.project.folder, write=False) as project:
        opened = project.claims("alley")[8].seen
        anna.team._renewed -= 61  # a minute of prompting later
        anna.editor.stroke(STROKE, erase=False)  # a stroke on the proposal, nothing saved
        assert project.claims("alley")[8].seen > opened


def test_on_postgresql_others_saves_arrive_by_notify_not_polling(qtbot, tmp_path, postgres_url, monkeypatch):
    import cv2

    from labeling.project_location import CACHE_ENV, FRAMES_ROOT_ENV
    from labeling.run import FrameRef, Intrinsics, Run

    monkeypatch.setenv(FRAMES_ROOT_ENV, str(tmp_path))
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "shared-cache"))
    refs = []
    for i in range(6):
        cv2.imwrite(str(tmp_path / f"{i}.png"), np.full((48, 64, 3), 90 + 10 * i, np.uint8))
        refs.append(FrameRef(i, i / 30, tmp_path / f"{i}.png"))
    with Project.create(postgres_url) as project:
        project.add_run(Run("alley", Intrinsics(64, 48, 50.0, 50.0, 32.0, 24.0), 1000.0, refs))
    anna = make_window(qtbot)
    assert anna.open_project(postgres_url)
    anna.team.set_user("anna")
    anna.editor.go_to(2)
    assert anna.team._notifier is not None and not anna.team.timer.isActive()  # it waits on the LISTEN socket
    with Project.open(postgres_url) as greta:
        greta.user = "greta"
        greta.claim_frame("alley", 4)
        qtbot.waitUntil(lambda: anna.team.others == {4: "greta"}, timeout=2000)
        greta.add_annotation("alley", 2, "cow", np.ones((48, 64), bool), "manual")
        qtbot.waitUntil(lambda: [a.author for a in anna.editor.annotations] == ["greta"], timeout=2000)
    anna.close()


def test_opening_a_project_releases_the_frame_a_crashed_window_of_the_same_user_held(qtbot, tmp_path):
    from app.paths import user_data_dir

    folder = tmp_path / "project"
    make_project(folder, {"alley": 10}, labeled=0.0).close()
    window_process(folder, "greta", "alley", 7, user_data_dir() / "claims", crash=True)  # the window's own ledger
    assert list(Project.open(folder, write=False).claims("alley")) == [7]
    window = make_window(qtbot)
    window.team.set_user("greta")
    assert window.open_project(folder)
    qtbot.waitUntil(lambda: window.team.holder == "greta", timeout=2000)  # it holds the frame it shows
    assert list(Project.open(folder, write=False).claims("alley")) == [window.editor.index]  # frame 7 is free
