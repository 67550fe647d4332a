"""Tab walks the segmenter's masks for the same prompts: status text, undo, accept, reset by a box or Esc."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import Qt

from labeling.project import Project
from labeling.run import Frame
from labeling.segmenters.base import Embedding, Prompts, Proposal, Segmenter
from tests.support.app_gui import isolated_settings  # noqa: F401 (autouse fixture)
from tests.support.app_gui import click, double_loader, drag, key, make_window, settle
from tests.support.demo_subset import demo_subset_template, fresh_copy
from tests.support.doubles.segmenters import DiscSegmenterDouble

UNDO = Qt.KeyboardModifier.ControlModifier
REDO = Qt.KeyboardModifier.ControlModifier | Qt.KeyboardModifier.ShiftModifier


class ChoiceSegmenterDouble(Segmenter):
    """Offers 3 masks for any prompts: a disc of radius 10, 20 or 30 (by ``choice``) around the last positive
    click, or the box's centre. Records the ``previous`` of every call."""

    name = "choice-double"
    choices = 3

    def __init__(self):
        self.previous: list[Proposal | None] = []

    def embed(self, frame: Frame) -> Embedding:
        return Embedding(self.name, frame.color.shape[:2], {"index": np.array(frame.index)})

    def propose(self, embedding: Embedding, prompts: Prompts, previous: Proposal | None = None) -> Proposal:
        self.previous.append(previous)
        h, w = embedding.image_size
        if prompts.positive:
            x, y = prompts.positive[-1]
        else:
            x0, y0, x1, y1 = prompts.box
            x, y = (x0 + x1) / 2, (y0 + y1) / 2
        choice = prompts.choice % self.choices
        radius = 10 * (choice + 1)
        yy, xx = np.mgrid[0:h, 0:w]
        return Proposal((xx - int(x)) ** 2 + (yy - int(y)) ** 2 <= radius ** 2, 0.9, None, self.choices, choice)


def radius_at(mask: np.ndarray, x: int, y: int) -> int:
    """The radius of the disc in ``mask`` centred on (x, y), measured along the row."""
    return int(mask[y, x:].argmin()) - 1


@pytest.fixture(scope="module")
def demo_template(tmp_path_factory) -> Path:
    return demo_subset_template(tmp_path_factory.mktemp("demo") / "project", [0, 8])


@pytest.fixture
def demo(demo_template, tmp_path) -> Path:
    return fresh_copy(demo_template, tmp_path)


def clicked_window(qtbot, demo: Path, segmenter):
    """The window on the demo project with ``segmenter``, after one click at (100, 100) was proposed for."""
    window = make_window(qtbot, double_loader(segmenter))
    assert window.open_project(demo)
    click(qtbot, window, 100, 100)
    settle(qtbot, window.editor)
    return window


def tab(qtbot, window) -> None:
    key(qtbot, window, Qt.Key.Key_Tab)
    settle(qtbot, window.editor)


def test_tab_cycles_the_choices_undoably_and_accept_stores_the_chosen_mask(qtbot, demo):
    segmenter = ChoiceSegmenterDouble()
    window = clicked_window(qtbot, demo, segmenter)
    editor, label = window.editor, window.status.choice_label
    clicked = editor.proposal
    assert radius_at(clicked.mask, 100, 100) == 10
    assert not label.isHidden() and label.text() == "mask 1 of 3 (Tab: next)"
    seen = []
    for _ in range(4):
        tab(qtbot, window)
        assert window.canvas.hasFocus()  # Tab chose a mask, it did not move the keyboard focus
        seen.append((label.text(), radius_at(editor.proposal.mask, 100, 100)))
    assert seen == [("mask 2 of 3 (Tab: next)", 20), ("mask 3 of 3 (Tab: next)", 30),
                    ("mask 1 of 3 (Tab: next)", 10), ("mask 2 of 3 (Tab: next)", 20)]
    assert segmenter.previous == [None] * 5  # each choice comes from the click's previous, not stacked
    key(qtbot, window, Qt.Key.Key_Z, UNDO)
    assert editor.prompts.choice == 0 and label.text() == "mask 1 of 3 (Tab: next)"
    assert radius_at(editor.proposal.mask, 100, 100) == 10
    key(qtbot, window, Qt.Key.Key_Z, REDO)
    settle(qtbot, editor)
    assert editor.prompts.choice == 1 and radius_at(editor.proposal.mask, 100, 100) == 20
    chosen = editor.proposal

    click(qtbot, window, 200, 120)  # a new click refines from the chosen mask, from the best guess again
    settle(qtbot, editor)
    assert segmenter.previous[-1] is chosen and editor.prompts.choice == 0
    tab(qtbot, window)
    assert segmenter.previous[-1] is chosen  # another choice for the click: still refined from the chosen mask
    assert radius_at(editor.proposal.mask, 200, 120) == 20 and label.text() == "mask 2 of 3 (Tab: next)"
    accepted = editor.proposal.mask
    key(qtbot, window, Qt.Key.Key_Return)
    assert label.isHidden()
    with Project.open(demo) as stored:
        [annotation] = stored.annotations("demo", 0)
        assert np.array_equal(annotation.mask(), accepted)
        assert annotation.prompts["choice"] == 1
        assert [[int(v) for v in p] for p in annotation.prompts["positive"]] == [[100, 100], [200, 120]]
        assert Prompts.from_json(annotation.prompts).choice == 1
    key(qtbot, window, Qt.Key.Key_Z, UNDO)  # the accept undone: the chosen mask is pending again
    assert editor.prompts.choice == 1 and label.text() == "mask 2 of 3 (Tab: next)"
    tab(qtbot, window)
    assert segmenter.previous[-1] is chosen and radius_at(editor.proposal.mask, 200, 120) == 30

    key(qtbot, window, Qt.Key.Key_R)
    drag(qtbot, window, (40, 150), (80, 190))  # a new box starts from the best guess
    settle(qtbot, editor)
    assert editor.prompts.box is not None and editor.prompts.choice == 0
    assert radius_at(editor.proposal.mask, 200, 120) == 10 and label.text() == "mask 1 of 3 (Tab: next)"
    tab(qtbot, window)
    assert editor.prompts.choice == 1
    key(qtbot, window, Qt.Key.Key_Escape)
    assert editor.prompts == Prompts() and editor.proposal is None and label.isHidden()
    window.close()


def test_tab_moves_the_focus_outside_the_frame(qtbot, demo):
    """Off the canvas (the 3D tab's form) Tab keeps moving the keyboard focus and leaves the choice alone."""
    window = clicked_window(qtbot, demo, ChoiceSegmenterDouble())
    editor = window.editor
    panel = window.reconstruction_panel
    window.tabs.setCurrentWidget(panel)
    panel.run_box.setFocus()
    qtbot.waitUntil(panel.run_box.hasFocus)
    qtbot.keyClick(panel.run_box, Qt.Key.Key_Tab)
    assert not panel.run_box.hasFocus() and editor.prompts.choice == 0
    window.tabs.setCurrentIndex(0)
    window.canvas.setFocus()
    tab(qtbot, window)
    assert editor.prompts.choice == 1
    window.close()


def test_tab_does_nothing_when_the_segmenter_offers_one_mask(qtbot, demo):
    window = clicked_window(qtbot, demo, DiscSegmenterDouble())
    editor = window.editor
    steps, shown = editor.undo_stack.count(), editor.proposal
    key(qtbot, window, Qt.Key.Key_Tab)
    assert editor.undo_stack.count() == steps and editor.proposal is shown and editor.prompts.choice == 0
    assert window.status.choice_label.isHidden() and window.canvas.hasFocus()
    assert "no other mask" in window.statusBar().currentMessage()
    window.close()
