"""The window's panels and dialogs: import, demo, propagation, classes, depth view, error hook, run_app."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import Qt, QTimer
from PySide6.QtGui import QImage
from PySide6.QtWidgets import QApplication, QMessageBox

from app.classes_panel import ClassDialog
from app.import_dialog import ImportDialog
from labeling import overlay
from labeling.project import Project
from tests.support.demo_subset import demo_subset_project, demo_subset_template, fresh_copy
from tests.support.doubles.segmenters import DiscSegmenterDouble
from tests.support.app_gui import isolated_settings  # noqa: F401 (autouse fixture)
from tests.support.app_gui import double_loader, interior_point, key, make_window



@pytest.fixture(scope="module")
def labeled_template(tmp_path_factory) -> Path:
    """Three demo frames; frame 0 carries the exact masks."""
    return demo_subset_template(tmp_path_factory.mktemp("labeled") / "project", [0, 4, 8], labeled=(0,))


@pytest.fixture
def labeled(labeled_template, tmp_path) -> Path:
    return fresh_copy(labeled_template, tmp_path)


def test_import_dialog_imports_a_tum_run_in_the_background(qtbot, tmp_path, fr1_rpy, monkeypatch):
    Project.create(tmp_path / "p").close()
    window = make_window(qtbot, double_loader(DiscSegmenterDouble()))
    window.open_project(tmp_path / "p")
    assert window.editor.run is None

    def fill_and_accept(dialog: ImportDialog) -> int:
        dialog.source.setText(str(fr1_rpy))
        dialog.name.setText("desk")
        dialog.stride.setValue(10)
        return 1

    monkeypatch.setattr(ImportDialog, "exec", fill_and_accept)
    window.actions_by_name["project.import"].trigger()
    qtbot.waitUntil(lambda: window.editor.run is not None, timeout=30000)
    assert window.editor.run.name == "desk" and len(window.editor.order) == 12
    assert window.runs.topLevelItem(0).text(0) == "desk" and window.runs.topLevelItem(0).text(1) == "12"
    assert window.editor.frame.color.shape == (480, 640, 3)
    window.close()


def test_a_cancelled_import_leaves_the_project_unchanged(qtbot, tmp_path, fr1_rpy, monkeypatch):
    Project.create(tmp_path / "p").close()
    window = make_window(qtbot, double_loader(DiscSegmenterDouble()))
    window.open_project(tmp_path / "p")
    monkeypatch.setattr(ImportDialog, "exec", lambda dialog: dialog.source.setText(str(fr1_rpy)) or 1)
    blocker = window.editor.run_job(lambda _p: time.sleep(0.3), "a job before the import", lambda _r: None)
    window.projects.import_run()
    assert window.status.busy_label.text().startswith("Importing")
    window.status.cancel_button.click()  # the queued import is dropped before it starts
    assert not window.status.busy_label.isVisible()
    qtbot.waitUntil(lambda: blocker.done.is_set() and not window.editor.jobs.busy())
    assert window.editor.project.runs() == []
    window.close()


def test_help_opens_the_demo_project(qtbot, tmp_path, monkeypatch):
    import app.paths
    import labeling.demo

    made = []

    def small_demo(folder, progress, **_kwargs):  # a stand-in for the 150-frame render: three demo frames
        project, _ = demo_subset_project(Path(folder), [0, 8, 16], labeled=())
        progress(1, 1, "rendered")
        made.append(folder)
        return project

    monkeypatch.setattr(app.paths, "default_demo_dir", lambda: tmp_path / "demo-project")
    monkeypatch.setattr(labeling.demo, "create_demo_project", small_demo)
    window = make_window(qtbot, double_loader(DiscSegmenterDouble()))
    assert window.stack.currentWidget() is window.welcome
    demo_action = next(a for a in window.menu("help").actions() if "demo" in a.text())
    demo_action.trigger()
    # three frames render in a second or two; the margin is for a loaded CI machine
    qtbot.waitUntil(lambda: window.editor.project is not None, timeout=60000)
    assert window.editor.run.name == "demo" and made == [tmp_path / "demo-project"]
    assert window.projects.recent()[0] == str((tmp_path / "demo-project").resolve())
    window.close()
    again = make_window(qtbot, double_loader(DiscSegmenterDouble()))
    demo_action = next(a for a in again.menu("help").actions() if "demo" in a.text())
    demo_action.trigger()  # the demo exists now: it is opened, not rendered again
    assert again.editor.project is not None and len(made) == 1
    again.close()


def test_propagate_fills_the_next_frame_and_undoes(qtbot, labeled):
    window = make_window(qtbot)
    window.open_project(labeled)
    editor = window.editor
    editor.go_to(0)
    source = {a.class_name for a in editor.annotations}
    key(qtbot, window, Qt.Key.Key_G)
    qtbot.waitUntil(lambda: editor.index == 1 and bool(editor.annotations), timeout=60000)
    assert {a.class_name for a in editor.annotations} <= source
    assert all(a.source == "propagated" for a in editor.annotations)
    count = len(editor.annotations)
    editor.undo_stack.undo()
    assert editor.project.annotations("demo", 1) == []
    editor.undo_stack.redo()
    first = editor.project.annotations("demo", 1)
    assert len(first) == count
    editor.go_to(0)
    key(qtbot, window, Qt.Key.Key_G)  # again (Open3D odometry on a second job thread): replaces the first masks
    qtbot.waitUntil(lambda: editor.undo_stack.count() == 2 and editor.index == 1, timeout=60000)
    second = editor.project.annotations("demo", 1)
    assert len(second) == count and {a.created for a in second}.isdisjoint(a.created for a in first)
    stored = lambda: [(a.id, a.rle, a.created) for a in editor.project.annotations("demo", 1)]  # noqa: E731
    editor.undo_stack.undo()  # the first propagation's masks come back
    assert stored() == [(a.id, a.rle, a.created) for a in first] and len(editor.annotations) == count
    editor.undo_stack.redo()
    assert stored() == [(a.id, a.rle, a.created) for a in second]
    window.close()


def test_class_settings_visibility_and_selection(qtbot, labeled, monkeypatch):
    window = make_window(qtbot, double_loader(DiscSegmenterDouble()))
    window.open_project(labeled)
    editor = window.editor
    editor.go_to(0)
    silage = next(m for a, m in zip(editor.annotations, editor.masks) if a.class_name == "silage")
    y, x = np.argwhere(overlay.mask_edge(silage, 3) ^ silage)[0]  # inside, away from the border

    def edit(dialog: ClassDialog) -> int:
        dialog.name.setText("feed")
        dialog.color = "#ffe119"
        dialog.priority.setValue(5)
        return 1

    monkeypatch.setattr(ClassDialog, "exec", edit)
    window.class_menu.edit("silage")
    info = editor.project.class_info("feed")
    assert (info.color, info.priority) == ("#ffe119", 5)
    assert tuple(editor.overlay(1.0, set())[y, x, :3]) == (255, 225, 25)
    assert editor.annotations[-1].class_name == "feed"  # highest priority drawn on top
    item = window.classes_panel.classes.item(1)
    assert "feed" in item.text()
    item.setCheckState(Qt.CheckState.Unchecked)
    assert window.classes_panel.hidden == {"feed"}
    assert editor.overlay(1.0, window.classes_panel.hidden)[y, x, 3] == 0
    key(qtbot, window, Qt.Key.Key_2)
    assert editor.class_name == "feed" and window.classes_panel.classes.currentRow() == 1
    window.classes_panel.classes.setCurrentRow(0)
    assert editor.class_name == "cow"
    window.close()


def test_depth_view_and_cursor_readout(qtbot, labeled):
    window = make_window(qtbot, double_loader(DiscSegmenterDouble()))
    window.open_project(labeled)
    editor = window.editor
    colour = window.canvas._image.pixmap().toImage().pixelColor(100, 200)
    key(qtbot, window, Qt.Key.Key_V)
    assert window.depth_view
    assert window.canvas._image.pixmap().toImage().pixelColor(100, 200) != colour
    qtbot.wait(50)  # let the layout settle (the status bar changes when embeddings arrive)
    point = window.canvas.mapFromScene(100.5, 200.5)
    qtbot.mouseMove(window.canvas.viewport(), point)
    expected = editor.frame.depth[200, 100] / editor.run.depth_scale
    assert f"x 100, y 200" in window.status.position_label.text()
    assert f"depth {expected:.3f} m" in window.status.position_label.text()
    window.close()


def test_unexpected_errors_go_to_a_dialog(qtbot, monkeypatch):
    from app.error_dialog import install_excepthook

    shown = []
    monkeypatch.setattr(QMessageBox, "exec", lambda box: shown.append((box.text(), box.detailedText())) or 0)
    monkeypatch.setattr(sys, "excepthook", sys.excepthook)
    install_excepthook()
    try:
        raise ZeroDivisionError("boom in a slot")
    except ZeroDivisionError:
        sys.excepthook(*sys.exc_info())
    [(text, details)] = shown
    assert "ZeroDivisionError: boom in a slot" in text and "Traceback" in details


def test_run_app_opens_the_project_and_returns_on_close(qtbot, labeled, monkeypatch):
    import app.main_window

    monkeypatch.setattr(app.main_window, "_load_segmenter", lambda _n, _d: DiscSegmenterDouble())
    monkeypatch.setattr(sys, "excepthook", sys.excepthook)
    seen = []

    def check_and_close():
        window = next(w for w in QApplication.topLevelWidgets() if isinstance(w, app.main_window.MainWindow)
                      and w.isVisible())
        seen.append(window.editor.run.name)
        window.close()

    QTimer.singleShot(300, check_and_close)
    assert app.main_window.run_app(str(labeled)) == 0
    assert seen == ["demo"]


def test_segmenter_menu_switches_to_an_onnx_model(qtbot, labeled, tmp_path):
    from tests.support.doubles.sam_onnx import write_pair

    write_pair(tmp_path / "models", "tiny", "sam2")
    window = make_window(qtbot, models_dir=tmp_path / "models")
    assert window.editor.segmenter.name == "builtin"
    window.open_project(labeled)
    menu = window.menu("segmenter")
    menu.aboutToShow.emit()
    [tiny] = [a for a in menu.actions() if "tiny" in a.text()]
    tiny.trigger()
    qtbot.waitUntil(lambda: window.editor.segmenter.name == "tiny", timeout=20000)
    provider = window.editor.segmenter.provider
    assert window.status.segmenter_label.text() == f"Segmenter: tiny · {provider}"
    assert window.status.segmenter_label.toolTip().startswith("SAM model tiny (sam2): ")
    assert window.status.segmenter_label.toolTip().endswith("tiny.encoder.onnx, tiny.decoder.onnx")
    menu.aboutToShow.emit()
    [tiny] = [a for a in menu.actions() if "tiny" in a.text()]
    assert tiny.isChecked() and tiny.text() == f"SAM model tiny · {provider}"
    assert tiny.toolTip() == window.status.segmenter_label.toolTip()
    [builtin] = [a for a in menu.actions() if a.text().startswith("Built-in")]
    assert not builtin.isChecked() and builtin.text() == "Built-in (colour + depth GrabCut, no model file)"
    window.editor.add_point(160, 120, True)
    qtbot.waitUntil(lambda: window.editor.proposal is not None, timeout=20000)
    assert window.editor.proposal.mask[120, 160]  # the double's disk around the click
    window.close()


def test_wheel_zooms_and_middle_or_ctrl_drag_pans(qtbot, labeled):
    from PySide6.QtCore import QPoint, QPointF
    from PySide6.QtGui import QWheelEvent

    window = make_window(qtbot, double_loader(DiscSegmenterDouble()))
    window.open_project(labeled)
    canvas = window.canvas
    fitted = canvas.transform().m11()
    centre = QPointF(canvas.viewport().width() / 2, canvas.viewport().height() / 2)
    for _ in range(3):
        wheel = QWheelEvent(centre, canvas.viewport().mapToGlobal(centre), QPoint(), QPoint(0, 120),
                            Qt.MouseButton.NoButton, Qt.KeyboardModifier.NoModifier, Qt.ScrollPhase.NoScrollPhase,
                            False)
        QApplication.sendEvent(canvas.viewport(), wheel)
    assert canvas.transform().m11() == pytest.approx(fitted * 1.25 ** 3)
    for button, modifier in ((Qt.MouseButton.MiddleButton, Qt.KeyboardModifier.NoModifier),
                             (Qt.MouseButton.LeftButton, Qt.KeyboardModifier.ControlModifier)):
        before = (canvas.horizontalScrollBar().value(), canvas.verticalScrollBar().value())
        start = centre.toPoint()
        qtbot.mousePress(canvas.viewport(), button, modifier, start)
        qtbot.mouseMove(canvas.viewport(), start + QPoint(-40, -30))
        qtbot.mouseRelease(canvas.viewport(), button, modifier, start + QPoint(-40, -30))
        after = (canvas.horizontalScrollBar().value(), canvas.verticalScrollBar().value())
        assert after[0] - before[0] == 40 and after[1] - before[1] == 30
    assert window.editor.prompts.is_empty()  # panning adds no prompts
    key(qtbot, window, Qt.Key.Key_0, Qt.KeyboardModifier.ControlModifier)
    assert canvas.transform().m11() == pytest.approx(fitted)
    window.close()


def test_keyboard_selects_masks_and_the_classes_menu_hides_classes(qtbot, labeled):
    window = make_window(qtbot, double_loader(DiscSegmenterDouble()))
    window.open_project(labeled)
    editor = window.editor
    editor.go_to(0)
    topmost_first = [a.id for a in reversed(editor.annotations)]
    picked = []
    for _ in range(len(topmost_first) + 1):
        key(qtbot, window, Qt.Key.Key_N)
        picked.append(editor.selected_id)
    assert picked == topmost_first + topmost_first[:1]
    assert window.classes_panel.masks.currentItem().data(Qt.ItemDataRole.UserRole) == picked[-1]
    menu = window.menu("classes")
    menu.aboutToShow.emit()
    [show_cow] = [a for a in menu.actions() if a.text() == "Show cow"]
    assert show_cow.isChecked()
    show_cow.trigger()
    assert window.classes_panel.hidden == {"cow"}
    menu.aboutToShow.emit()
    assert not next(a for a in menu.actions() if a.text() == "Show cow").isChecked()
    window.close()


def test_the_mask_under_the_cursor_gets_a_bright_outline(qtbot, labeled):
    window = make_window(qtbot, double_loader(DiscSegmenterDouble()))
    window.open_project(labeled)
    editor, canvas = window.editor, window.canvas
    editor.go_to(0)  # the labeled frame
    qtbot.wait(50)  # let the layout settle before mapping image pixels to the screen
    top, mask = editor.annotations[-1], editor.masks[-1]  # drawn last: every pixel of it is visible
    border = np.argwhere(overlay.mask_edge(mask, 2))[::7]
    x, y = interior_point(np.pad(mask, 1))  # the image border counts as the mask's border
    inside = (x - 0.5, y - 0.5)  # the pixel centre, shifted back from the padding
    points = [canvas.mapFromScene(col + 0.5, row + 0.5) for row, col in border]

    def colours():
        image = canvas.viewport().grab().toImage()
        return [image.pixelColor(p).name() for p in points], image.pixelColor(canvas.mapFromScene(*inside)).name()

    plain_border, plain_inside = colours()
    qtbot.mouseMove(canvas.viewport(), canvas.mapFromScene(*inside))
    assert editor.hovered_id == top.id
    assert f"{top.class_name} #{top.id}" in window.status.position_label.text()
    lit_border, lit_inside = colours()
    changed = sum(a != b for a, b in zip(plain_border, lit_border))
    assert changed > 0.8 * len(points) and lit_inside == plain_inside
    empty = np.argwhere(~np.any(editor.masks, axis=0))[0]
    qtbot.mouseMove(canvas.viewport(), canvas.mapFromScene(empty[1] + 0.5, empty[0] + 0.5))
    assert editor.hovered_id is None
    assert colours() == (plain_border, plain_inside)
    window.close()


@pytest.mark.parametrize("state", [Qt.CheckState.Checked, Qt.CheckState.Unchecked])
def test_dark_theme_check_boxes_stand_out_from_the_window(qtbot, state):
    from PySide6.QtWidgets import QCheckBox

    from app.theme import DarkStyle, dark_palette

    style = DarkStyle("Fusion")
    box = QCheckBox("shown")
    qtbot.addWidget(box)
    box.setStyle(style)
    box.setPalette(dark_palette())
    box.setCheckState(state)
    box.resize(box.sizeHint())
    image = box.grab().toImage().convertToFormat(QImage.Format.Format_RGB888)
    pixels = np.frombuffer(image.constBits(), np.uint8).reshape(image.height(), image.bytesPerLine())
    indicator = pixels[:, :3 * image.height()].reshape(image.height(), image.height(), 3)  # the left square
    window = np.array(overlay.hex_rgb(dark_palette().window().color().name()))
    assert np.abs(indicator.astype(int) - window).sum(axis=2).max() > 280  # a clearly visible frame
