"""The splits panel and the dataset dialogs (pytest-qt, offscreen): new split, timeline, balance, export, import."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import cv2
import numpy as np
import pytest
from PySide6.QtWidgets import QMessageBox

import app.dataset_dialogs as dataset_dialogs
from app.dataset_dialogs import ExportDialog, ImportCocoDialog, NewSplitDialog
from app.split_timeline import GAP_COLOR, ROLE_COLORS
from app.splits_panel import SplitsPanel
from labeling import masks
from labeling.export import export
from labeling.project import Project
from labeling.splits import load_split
from tests.conftest import REPO
from tests.support.doubles.segmenters import DiscSegmenterDouble
from tests.support.labeled_project import make_project
from tests.support.app_gui import double_loader, isolated_settings, make_window  # noqa: F401

RUNS = {"morning": 90, "noon": 60, "evening": 40}


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("splits") / "project"
    make_project(folder, RUNS, seed=4, labeled=0.6).close()
    return folder


@pytest.fixture
def project(template, tmp_path):
    folder = tmp_path / "project"
    shutil.copytree(template, folder)
    with Project.open(folder) as project:
        yield project


@pytest.fixture
def warnings_shown(monkeypatch) -> list[str]:
    """Message boxes record their text instead of blocking the test."""
    shown: list[str] = []
    monkeypatch.setattr(QMessageBox, "warning", lambda _parent, _title, text, *a: shown.append(text))
    return shown


def create_split(project: Project, **fields) -> NewSplitDialog:
    dialog = NewSplitDialog(project)
    dialog.name.setText(fields.get("name", "blocks3"))
    dialog.folds.setValue(fields.get("folds", 3))
    dialog.buffer.setValue(fields.get("buffer", 4))
    for name in fields.get("test_runs", ("evening",)):
        dialog.test_runs[name].setChecked(True)
    dialog.accept()
    return dialog


def pixel(image, point) -> str:
    return image.pixelColor(point).name()


def show_panel(qtbot, project: Project) -> SplitsPanel:
    panel = SplitsPanel()
    qtbot.addWidget(panel)
    panel.resize(1000, 620)
    panel.set_project(project)
    panel.show()
    qtbot.waitExposed(panel)
    return panel


def test_new_split_dialog_stores_a_split_and_the_timeline_paints_its_roles(qtbot, project):
    dialog = create_split(project)
    assert dialog.result() == dialog.DialogCode.Accepted and dialog.created == "blocks3"
    result = load_split(project, "blocks3")
    assert result.params["folds"] == 3 and result.params["buffer_frames"] == 4
    assert result.params["test_runs"] == ["evening"]
    panel = show_panel(qtbot, project)
    assert panel.current() == "blocks3" and panel.folds.count() == 3
    assert "3 folds" in panel.params.text() and "buffer 4 frames" in panel.params.text()
    for fold in (0, 2):
        panel.folds.setCurrentIndex(fold)
        image = panel.timeline.grab().toImage()
        for role in ("train", "val", "buffer", "test"):
            frames = result.frames(fold, role)
            assert frames, role
            for run, index in frames[:: max(1, len(frames) // 7)]:
                assert pixel(image, panel.timeline.frame_point(run, index)) == ROLE_COLORS[role], (fold, run, index)
        unlabeled = sorted(set(range(RUNS["noon"])) - set(project.labeled_frames("noon")))
        spans = result.timeline(fold)["noon"]
        outside = [i for i in unlabeled if not any(first <= i <= last for first, last, _ in spans)]
        assert outside and pixel(image, panel.timeline.frame_point("noon", outside[0])) == GAP_COLOR


def test_leave_one_run_out_validates_each_run_in_its_fold_and_a_split_can_be_deleted(qtbot, project, monkeypatch):
    dialog = NewSplitDialog(project)
    dialog.name.setText("loro")
    dialog.mode.setCurrentIndex(dialog.mode.findData("leave-one-run-out"))
    assert not dialog.folds.isEnabled() and not dialog.buffer.isEnabled()
    dialog.accept()
    panel = show_panel(qtbot, project)
    assert panel.folds.count() == 3 and "leave-one-run-out" in panel.params.text()
    for fold, val_run in enumerate(RUNS):
        panel.folds.setCurrentIndex(fold)
        image = panel.timeline.grab().toImage()
        for run in RUNS:
            colour = ROLE_COLORS["val" if run == val_run else "train"]
            frames = project.labeled_frames(run)
            assert {pixel(image, panel.timeline.frame_point(run, i)) for i in frames} == {colour}, (fold, run)
    monkeypatch.setattr(QMessageBox, "question", lambda *_a: QMessageBox.StandardButton.Yes)
    panel.buttons["delete"].click()
    assert project.splits() == [] and panel.current() is None and not panel.buttons["delete"].isEnabled()
    assert "No split yet" in panel.params.text() and panel.folds.isHidden()


def test_balance_chart_and_warnings_show_a_class_missing_from_validation(qtbot, project):
    project.add_class("calf", "#ffe119", 3)
    mask = np.zeros((48, 64), bool)
    mask[5:15, 5:20] = True
    first = project.labeled_frames("morning")[:3]
    project.add_annotations([("morning", i, "calf", masks.encode(mask), "manual", {}) for i in first])
    create_split(project)
    panel = show_panel(qtbot, project)
    val_calf = [r for r in panel.report.rows if r.role == "val" and r.pixels["calf"] == 0]
    assert val_calf and "balance warning" in panel.warnings.text()
    for row in val_calf:
        assert f"fold {row.fold}: validation set has no 'calf'" in panel.warnings.text()
    chart = panel.chart.grab().toImage()
    colours = {chart.pixelColor(x, y).name() for x in range(0, chart.width(), 2) for y in range(0, chart.height(), 2)}
    for info in project.classes():
        assert info.color in colours, info.name


def test_errors_in_the_new_split_dialog_go_to_a_message_box(qtbot, project, warnings_shown):
    dialog = create_split(project, folds=80)
    assert dialog.created is None and dialog.result() != dialog.DialogCode.Accepted
    assert len(warnings_shown) == 1 and "fewer than the 80 folds; use " in warnings_shown[0]
    assert "folds or fewer" in warnings_shown[0] and "--" not in warnings_shown[0]  # no CLI option in a dialog
    assert project.splits() == []


def run_dialog(qtbot, dialog) -> None:
    dialog.go.click()
    qtbot.waitUntil(lambda: not dialog.running(), timeout=20000)
    qtbot.wait(20)


def test_export_dialog_writes_the_folder_with_its_manifest(qtbot, project, tmp_path):
    create_split(project)
    dialog = ExportDialog(project, "blocks3")
    qtbot.addWidget(dialog)
    assert dialog.split.currentData() == "blocks3"
    dialog.out.setText(str(tmp_path / "coco"))
    with qtbot.waitSignal(dialog.finishedWork, timeout=20000):
        dialog.go.click()
    manifest = json.loads((tmp_path / "coco" / "manifest.json").read_text())
    assert manifest["split"] == "blocks3" and manifest["format"] == "coco"
    assert manifest["counts"]["frames"] == sum(len(project.labeled_frames(r)) for r in RUNS)
    assert (tmp_path / "coco" / "fold2_val.json").is_file() and (tmp_path / "coco" / "test.json").is_file()
    assert f"Exported {manifest['counts']['frames']} frames" in dialog.status.text()
    assert dialog.go.isEnabled() and not dialog.stop.isEnabled()


def test_export_dialog_offers_the_path_mode_for_semantic_and_refuses_to_replace_frames(
        qtbot, project, tmp_path, warnings_shown):
    dialog = ExportDialog(project)
    qtbot.addWidget(dialog)
    dialog.show()
    assert not dialog.paths.isVisible()  # coco lists no image paths
    dialog.format.setCurrentIndex(dialog.format.findData("semantic"))
    assert dialog.paths.isVisible() and dialog.paths.currentData() == "absolute"
    dialog.paths.setCurrentIndex(dialog.paths.findData("relative"))
    dialog.out.setText(str(tmp_path / "semantic"))
    with qtbot.waitSignal(dialog.finishedWork, timeout=20000):
        dialog.go.click()
    assert json.loads((tmp_path / "semantic" / "manifest.json").read_text())["paths"] == "relative"
    assert (tmp_path / "semantic" / "all.txt").read_text().startswith("runs/")
    assert "semantic, relative paths" in dialog.status.text()
    frames = project.folder / "frames"
    before = sorted(p.name for p in frames.rglob("*"))
    dialog.out.setText(str(frames))
    dialog.force.setChecked(True)
    run_dialog(qtbot, dialog)
    assert len(warnings_shown) == 1 and f"{frames}: holds a frames folder of run 'morning'" in warnings_shown[0]
    assert sorted(p.name for p in frames.rglob("*")) == before


def test_a_cancelled_export_leaves_nothing_on_disk(qtbot, project, tmp_path, monkeypatch):
    reached, release = threading.Event(), threading.Event()

    def paused_export(project, out, fmt, split, force, progress, paths):  # test double: the real export,
        def held(done, total, text=""):                                  # held at its first progress report
            reached.set()
            release.wait(10)
            progress(done, total, text)

        return export(project, out, fmt, split, force, held, paths)

    monkeypatch.setattr(dataset_dialogs, "export", paused_export)
    dialog = ExportDialog(project)
    qtbot.addWidget(dialog)
    dialog.format.setCurrentIndex(dialog.format.findData("semantic"))
    dialog.out.setText(str(tmp_path / "out" / "semantic"))
    dialog.go.click()
    assert reached.wait(10) and dialog.stop.isEnabled() and not dialog.go.isEnabled()
    dialog.stop.click()
    release.set()
    qtbot.waitUntil(lambda: not dialog.running(), timeout=20000)
    qtbot.waitUntil(lambda: "Cancelled" in dialog.status.text(), timeout=5000)
    assert not (tmp_path / "out").exists() or list((tmp_path / "out").iterdir()) == []


def test_import_dialog_reports_unmatched_images_and_unknown_categories(qtbot, project, tmp_path, warnings_shown):
    export(project, tmp_path / "coco", "coco")
    coco = json.loads((tmp_path / "coco" / "annotations.json").read_text())
    coco["images"].append({"id": 10**6, "file_name": "elsewhere/unknown.png", "width": 64, "height": 48})
    coco["categories"].append({"id": 99, "name": "tractor"})
    coco["annotations"].append({**coco["annotations"][0], "id": 10**6, "category_id": 99})
    (tmp_path / "extra.json").write_text(json.dumps(coco))
    fresh = make_project(tmp_path / "fresh", RUNS, seed=4, labeled=0.0, images=False)
    dialog = ImportCocoDialog(fresh)
    qtbot.addWidget(dialog)
    dialog.file.setText(str(tmp_path / "extra.json"))
    with qtbot.waitSignal(dialog.finishedWork, timeout=20000) as done:
        dialog.go.click()
    report = done.args[0]
    assert report.imported == len(coco["annotations"]) - 1 == sum(1 for _ in fresh.iter_annotations())
    assert report.unmatched_images == ["elsewhere/unknown.png"]
    assert f"Imported {report.imported} annotations" in dialog.status.text()
    assert "Unmatched images: 1 — elsewhere/unknown.png" in dialog.status.text()
    assert "tractor (1)" in dialog.status.text()
    dialog.file.setText(str(tmp_path / "missing.json"))
    run_dialog(qtbot, dialog)
    assert len(warnings_shown) == 1 and "missing.json" in warnings_shown[0]
    fresh.close()


def test_import_dialog_refuses_a_mask_that_does_not_fit_unless_told_to_skip_it(qtbot, project, tmp_path,
                                                                                warnings_shown):
    export(project, tmp_path / "coco", "coco")
    coco = json.loads((tmp_path / "coco" / "annotations.json").read_text())
    coco["annotations"][0]["segmentation"] = {"size": [48, 64], "counts": "!!!!garbage~~~~"}
    (tmp_path / "bad.json").write_text(json.dumps(coco))
    fresh = make_project(tmp_path / "fresh", RUNS, seed=4, labeled=0.0, images=False)
    dialog = ImportCocoDialog(fresh)
    qtbot.addWidget(dialog)
    dialog.file.setText(str(tmp_path / "bad.json"))
    run_dialog(qtbot, dialog)
    assert len(warnings_shown) == 1 and "compressed RLE holds '!'" in warnings_shown[0]
    assert "nothing was imported" in warnings_shown[0] and not any(fresh.iter_annotations())
    dialog.skip_invalid.setChecked(True)
    with qtbot.waitSignal(dialog.finishedWork, timeout=20000) as done:
        dialog.go.click()
    assert done.args[0].imported == len(coco["annotations"]) - 1 == sum(1 for _ in fresh.iter_annotations())
    assert "invalid segmentation (1)" in dialog.status.text()
    assert f"annotation {coco['annotations'][0]['id']} (image" in dialog.status.text()
    fresh.close()


def test_main_window_has_the_splits_tab_and_dataset_menu(qtbot, project, monkeypatch):
    create_split(project)
    window = make_window(qtbot, double_loader(DiscSegmenterDouble()))
    assert window.open_project(project.folder)
    panel = window.splits_panel
    assert window.tabs.indexOf(panel) > 0 and panel.current() == "blocks3"
    titles = [a.text() for a in window.menu("dataset").actions()]
    assert titles == ["&New split…", "&Export…", "&Import COCO…"]
    opened = []
    monkeypatch.setattr(ExportDialog, "exec", lambda dialog: opened.append(dialog.split.currentData()) or 0)
    panel.buttons["export"].click()
    window.actions_by_name["dataset.export"].trigger()
    assert opened == ["blocks3", "blocks3"]
    monkeypatch.setattr(NewSplitDialog, "exec", lambda dialog: dialog.name.setText("second") or dialog.accept() or 1)
    window.actions_by_name["dataset.new_split"].trigger()
    assert panel.current() == "second" and window.tabs.currentWidget() is panel
    window.close()


def test_screenshot_of_the_splits_panel(artifacts):
    out = artifacts / "splits_panel.png"
    out.unlink(missing_ok=True)
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen"}
    result = subprocess.run([sys.executable, "-m", "tests.support.splits_screenshot", str(out)], cwd=REPO, env=env,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr[-2000:]
    assert out.stat().st_size < 200_000
    image = cv2.imread(str(out), cv2.IMREAD_COLOR)[..., ::-1].astype(int)
    assert image.shape[:2] == (640, 1100)
    for colour in [*ROLE_COLORS.values(), "#e6194b", "#3cb44b", "#ffe119"]:  # roles and class bars
        rgb = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)])
        assert (np.abs(image - rgb).sum(axis=2) < 10).sum() > 300, colour
