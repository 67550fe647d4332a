"""The labeling window end to end (pytest-qt, offscreen): label, undo, redo, step, reopen; responsiveness; errors."""

from __future__ import annotations

import re
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QElapsedTimer, Qt, QTimer
from PySide6.QtGui import QKeySequence
from PySide6.QtWidgets import QMessageBox

from app.actions import ACTIONS
from labeling.demo.demo_run import exact_masks
from labeling.project import Project
from tests.support.app_gui import isolated_settings  # noqa: F401 (autouse fixture)
from tests.support.app_gui import click, double_loader, drag, interior_point, key, make_window, settle
from tests.support.demo_subset import demo_subset_template, fresh_copy
from tests.support.doubles.segmenters import DiscSegmenterDouble

DEMO_FRAMES = [0, 8, 16, 24, 32, 40]


@pytest.fixture(scope="module")
def demo_template(tmp_path_factory) -> Path:
    """A few frames of the demo scene (demo layout, exact masks available), rendered once per module."""
    return demo_subset_template(tmp_path_factory.mktemp("demo") / "project", DEMO_FRAMES)


@pytest.fixture
def demo(demo_template, tmp_path) -> Path:
    return fresh_copy(demo_template, tmp_path)


def test_label_undo_redo_step_and_reopen_on_the_demo(qtbot, demo):
    """Built-in segmenter: select a class, click, accept, undo, redo, step, restart, find the same pixels."""
    window = make_window(qtbot)
    assert window.open_project(demo)
    editor = window.editor
    assert editor.run.name == "demo" and editor.index == 0
    cows = exact_masks(editor.run, 0)["cow"]
    cow = max(cows, key=lambda m: m.sum())
    key(qtbot, window, Qt.Key.Key_2)
    assert editor.class_name == "silage"
    key(qtbot, window, Qt.Key.Key_1)
    assert editor.class_name == "cow"
    x, y = interior_point(cow)
    click(qtbot, window, x, y)
    [(px, py)] = editor.prompts.positive
    assert (int(px), int(py)) == (x, y)
    qtbot.waitUntil(lambda: editor.proposal is not None and editor.proposal.mask.any(), timeout=20000)
    clicked = editor.proposal
    assert clicked.mask[y, x]
    key(qtbot, window, Qt.Key.Key_R)  # a box around the cow refines the click's proposal
    ys, xs = np.nonzero(cow)
    drag(qtbot, window, (xs.min(), ys.min()), (xs.max() + 1, ys.max() + 1))
    qtbot.waitUntil(lambda: editor.proposal is not clicked and editor.proposal is not None, timeout=20000)
    first = editor.proposal
    assert first.mask.any() and (first.mask & cow).sum() / first.mask.sum() > 0.75  # mostly this cow
    key(qtbot, window, Qt.Key.Key_Return)
    stored = Project.open(demo)
    saved = stored.annotations("demo", 0)
    assert [a.class_name for a in saved] == ["cow"]  # saved at once, seen by another connection
    assert np.array_equal(saved[0].mask(), first.mask)
    assert editor.proposal is None and editor.prompts.is_empty()
    key(qtbot, window, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert stored.annotations("demo", 0) == []
    assert editor.proposal is first  # undoing the accept brings the proposal back
    key(qtbot, window, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier | Qt.KeyboardModifier.ShiftModifier)
    assert len(stored.annotations("demo", 0)) == 1
    assert editor.states[0] == "in_progress"
    key(qtbot, window, Qt.Key.Key_D)
    key(qtbot, window, Qt.Key.Key_D)
    assert editor.index == 2 and editor.annotations == []
    key(qtbot, window, Qt.Key.Key_A)
    assert editor.index == 1
    window.close()
    stored.close()

    again = make_window(qtbot)
    assert again.open_project(demo)
    assert again.editor.index == 1  # the first frame still to label
    again.editor.go_to(0)
    [annotation] = again.editor.annotations
    assert annotation.class_name == "cow" and annotation.source == "prompt"
    assert np.array_equal(annotation.mask(), first.mask)
    assert annotation.prompts["positive"] == [[px, py]]
    again.close()


def test_refinement_negative_points_box_and_fifty_undo_steps(qtbot, demo):
    segmenter = DiscSegmenterDouble(radius=5)
    window = make_window(qtbot, double_loader(segmenter))
    window.open_project(demo)
    editor = window.editor
    click(qtbot, window, 100, 100)
    qtbot.waitUntil(lambda: editor.proposal is not None)
    click(qtbot, window, 103, 100, Qt.MouseButton.RightButton)
    qtbot.waitUntil(lambda: len(segmenter.previous) == 2)
    assert segmenter.previous[1] is not None  # the second proposal refines the first
    click(qtbot, window, 120, 120, modifier=Qt.KeyboardModifier.ShiftModifier)
    assert len(editor.prompts.positive) == 1 and len(editor.prompts.negative) == 2
    settle(qtbot, editor)
    assert len(segmenter.previous) == 3
    assert editor.proposal.mask[100, 96] and not editor.proposal.mask[100, 103]
    key(qtbot, window, Qt.Key.Key_R)
    drag(qtbot, window, (10, 10), (60, 50))
    assert editor.prompts.box is not None and editor.prompts.box[0] == pytest.approx(10, abs=1.5)
    key(qtbot, window, Qt.Key.Key_P)
    for i in range(55):
        editor.add_point(20 + i * 2, 200, True)
    assert len(editor.prompts.positive) == 56
    for _ in range(59):
        editor.undo_stack.undo()
    assert editor.prompts.is_empty() and editor.proposal is None
    key(qtbot, window, Qt.Key.Key_Escape)  # nothing to clear: no new undo step
    assert editor.undo_stack.index() == 0
    window.close()


def test_brush_eraser_delete_and_status_are_undoable(qtbot, demo):
    window = make_window(qtbot, double_loader(DiscSegmenterDouble()))
    window.open_project(demo)
    editor = window.editor
    project = editor.project
    key(qtbot, window, Qt.Key.Key_B)
    assert window.canvas.tool == "brush"
    editor.stroke([(50, 50), (80, 50)], erase=False)  # no proposal: the brush starts one
    assert editor.proposal.mask[50, 65] and not editor.proposal.mask[70, 65]
    editor.accept()
    [annotation] = project.annotations("demo", 0)
    assert annotation.source == "manual" and annotation.area == editor.masks[0].sum()
    editor.select_annotation(annotation.id)
    key(qtbot, window, Qt.Key.Key_E)
    editor.stroke([(65, 50)], erase=True)  # the eraser edits the selected annotation
    edited = project.annotation(annotation.id)
    assert edited.area < annotation.area and not edited.mask()[50, 65]
    key(qtbot, window, Qt.Key.Key_BracketRight)
    assert editor.radius > 8
    key(qtbot, window, Qt.Key.Key_Delete)
    assert project.annotations("demo", 0) == []
    key(qtbot, window, Qt.Key.Key_F)
    assert project.frame_statuses("demo")[0] == "done" and editor.states[0] == "done"
    for _ in range(3):
        editor.undo_stack.undo()
    assert project.annotation(annotation.id).rle == annotation.rle  # status, delete and erase undone
    assert project.frame_statuses("demo")[0] == "in_progress"
    window.close()


def test_space_goes_to_the_next_unlabeled_frame(qtbot, demo):
    with Project.open(demo) as project:
        project.add_annotation("demo", 1, "cow", np.ones((240, 320), bool), "manual")
        project.set_frame_status("demo", 2, "skipped")
    window = make_window(qtbot, double_loader(DiscSegmenterDouble()))
    window.open_project(demo)
    assert window.editor.index == 0
    assert [window.editor.states[i] for i in range(4)] == ["todo", "labeled", "skipped", "todo"]
    key(qtbot, window, Qt.Key.Key_Space)
    assert window.editor.index == 3
    window.close()


def test_frame_stepping_never_stalls_the_event_loop(qtbot, demo):
    """Latency probe: a 10 ms timer measures its gaps while frames are stepped and a slow segmenter embeds."""
    segmenter = DiscSegmenterDouble(embed_seconds=0.3)
    window = make_window(qtbot, double_loader(segmenter))
    window.open_project(demo)
    gaps, clock = [], QElapsedTimer()
    clock.start()

    def tick():
        gaps.append(clock.restart())

    probe = QTimer()
    probe.setInterval(10)
    probe.timeout.connect(tick)
    probe.start()
    for step in range(10):  # five frames forward, five back, clicking on each
        key(qtbot, window, Qt.Key.Key_D if step < 5 else Qt.Key.Key_A)
        click(qtbot, window, 150, 120)
        qtbot.wait(60)
    probe.stop()
    worst = max(gaps[1:])
    print(f"latency probe: {len(gaps)} ticks, max gap {worst} ms")
    # An embedding on the GUI thread would stall it for the double's 300 ms; below that the stall is the
    # machine's load (this is a correctness check, not a latency target: those live in tests/benchmarks).
    assert worst < 250, f"event loop stalled for {worst} ms"
    editor = window.editor
    assert editor.index == 0
    qtbot.waitUntil(lambda: not editor.embedder.busy() and not editor.proposer.busy(), timeout=10000)
    cached = [i for i in editor.order if editor.cache.has("demo", i)]
    assert cached[:4] == [0, 1, 2, 3]  # the current frame and the next ones were prefetched
    qtbot.waitUntil(lambda: window.status.embedding_bar.value() == len(cached), timeout=5000)  # the bar follows its signal
    assert window.status.embedding_bar.maximum() == len(DEMO_FRAMES)
    assert len(segmenter.embedded) == len(set(segmenter.embedded))  # no frame embedded twice
    window.close()


def test_the_whole_run_is_embedded_in_the_background_from_the_frame_shown(qtbot, demo):
    """Every labeling frame gets embedded, those from the current frame on first; the bar tells the time left."""
    segmenter = DiscSegmenterDouble(embed_seconds=0.15)
    window = make_window(qtbot, double_loader(segmenter))
    formats = []
    window.editor.embeddingProgress.connect(lambda *_: formats.append(window.status.embedding_bar.format()))
    window.open_project(demo)
    editor = window.editor
    qtbot.waitUntil(lambda: len(segmenter.embedded) >= 1, timeout=5000)
    before = len(segmenter.embedded)
    editor.go_to(editor.order[3])
    qtbot.waitUntil(lambda: not editor.embedder.busy(), timeout=10000)
    embedded = segmenter.embedded
    assert sorted(embedded) == editor.order  # all of them, none twice
    after = embedded[before:]  # perhaps one frame that was being embedded, then from the frame shown on
    start = after.index(editor.order[3])
    assert start <= 1 and after[start:start + 3] == editor.order[3:]
    assert any(re.search(r"Embeddings %v/%m · \d+\.\d frames/min, about \d+ s left", f) for f in formats)
    assert window.status.embedding_bar.value() == 6 and window.status.embedding_bar.format() == "Embeddings %v/%m"
    window.close()


def test_stepping_shows_frames_decoded_in_the_background(qtbot, demo):
    """A / D show frames the decoder prefetched: the GUI thread decodes only the first frame it opens."""
    window = make_window(qtbot, double_loader(DiscSegmenterDouble()))
    window.open_project(demo)
    editor = window.editor
    decoded_on_gui: list[int] = []
    load = editor.run.load

    def recording_load(index):
        if threading.current_thread() is threading.main_thread():
            decoded_on_gui.append(index)
        return load(index)

    editor.run.load = recording_load
    for step_key, expected in ((Qt.Key.Key_D, 1), (Qt.Key.Key_D, 2), (Qt.Key.Key_A, 1), (Qt.Key.Key_A, 0)):
        qtbot.waitUntil(lambda: not editor.frames.runner.busy(), timeout=10000)
        key(qtbot, window, step_key)
        assert editor.index == expected
        np.testing.assert_array_equal(editor.frame.color, load(expected).color)
    assert decoded_on_gui == []
    window.close()


def test_quitting_during_background_work_is_clean(qtbot, demo):
    segmenter = DiscSegmenterDouble(embed_seconds=0.5)
    window = make_window(qtbot, double_loader(segmenter))
    window.open_project(demo)
    qtbot.wait(50)
    assert window.editor.embedder.busy()
    started = time.monotonic()
    window.close()
    assert time.monotonic() - started < 2.0
    assert not window.editor.embedder.busy() and window.editor.project is None
    assert len(segmenter.embedded) < len(DEMO_FRAMES)  # queued embeddings were dropped, not run


@pytest.fixture
def recorded_dialogs(monkeypatch) -> list[str]:
    shown: list[str] = []

    def record(_parent, _title, text, *args, **kwargs):
        shown.append(text)
        return QMessageBox.StandardButton.Ok

    monkeypatch.setattr(QMessageBox, "warning", record)
    return shown


def test_errors_appear_in_dialogs_and_the_app_keeps_running(qtbot, demo, recorded_dialogs):
    broken = demo / "runs" / "demo" / "color" / "000001.png"
    broken.write_bytes(b"not a png")
    models = demo / "models"
    models.mkdir()
    (models / "bad.encoder.onnx").write_bytes(b"garbage")
    (models / "bad.decoder.onnx").write_bytes(b"garbage")
    window = make_window(qtbot, segmenter_name="bad", models_dir=models)
    qtbot.waitUntil(lambda: any("bad.encoder.onnx" in text for text in recorded_dialogs), timeout=10000)
    qtbot.waitUntil(lambda: window.editor.segmenter is not None and window.editor.segmenter.name == "builtin")
    window.open_project(demo / "nowhere")
    assert any(str(demo / "nowhere") in text for text in recorded_dialogs)
    window.open_project(demo)
    key(qtbot, window, Qt.Key.Key_D)
    assert any(str(broken) in text for text in recorded_dialogs)
    assert window.editor.frame is None and window.editor.index == 1
    key(qtbot, window, Qt.Key.Key_D)
    assert window.editor.index == 2 and window.editor.frame is not None
    window.close()


def test_every_shortcut_has_an_action_and_a_help_row(qtbot):
    from app.shortcuts_dialog import ShortcutsDialog

    window = make_window(qtbot, double_loader(DiscSegmenterDouble()))
    bound = {s.toString() for a in window.actions() for s in a.shortcuts()}
    for shortcut in ACTIONS:
        for keys in shortcut.keys:
            assert QKeySequence(keys).toString() in bound, keys
    dialog = ShortcutsDialog(window)
    rows = [dialog.table.topLevelItem(g).child(r).text(1) for g in range(dialog.table.topLevelItemCount())
            for r in range(dialog.table.topLevelItem(g).childCount())]
    assert rows == [s.text for s in ACTIONS]
    window.close()
