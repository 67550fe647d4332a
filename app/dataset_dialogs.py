"""Dataset dialogs: plan a new split, export a training set, import COCO annotations (with progress and cancel)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import (QCheckBox, QComboBox, QDialog, QDialogButtonBox, QDoubleSpinBox, QFileDialog,
                               QFormLayout, QHBoxLayout, QLabel, QLineEdit,
                               QProgressBar, QPushButton, QSpinBox, QVBoxLayout, QWidget)

from app.dialog_buttons import ok_cancel
from app.error_dialog import show_error
from app.workers import Task, TaskRunner
from labeling.errors import BarnlabError, Cancelled
from labeling.export import FORMATS, export
from labeling.export.lists import PATH_MODES
from labeling.import_coco import ImportReport, import_coco
from labeling.project import Project
from labeling.splits import MODES, SplitPlan, plan_split, save_split

FORMAT_TEXT = {"coco": "COCO instances JSON, RLE masks", "semantic": "class-index PNG masks + fold lists"}
PATHS_TEXT = {"absolute": "absolute: the lists load from any working folder",
              "relative": "relative to the export folder: movable"}
MODE_TEXT = {
    "blocks": "Each run's annotated frames are cut into contiguous temporal blocks; in every fold one block per run "
              "is validation, and frames within the buffer of it are left out of training.",
    "leave-one-run-out": "Each run is the validation set of one fold and trains the others.",
}


def _path_row(edit: QLineEdit, browse: Callable[[], None]) -> QWidget:
    button = QPushButton("Browse…")
    button.clicked.connect(browse)
    row = QWidget()
    layout = QHBoxLayout(row)
    layout.setContentsMargins(0, 0, 0, 0)
    layout.addWidget(edit, 1)
    layout.addWidget(button)
    return row


class NewSplitDialog(QDialog):
    """The parameters of :class:`labeling.splits.SplitPlan`; Create plans and stores the split, errors keep it open."""

    def __init__(self, project: Project, parent: QWidget | None = None):
        super().__init__(parent)
        self.project = project
        self.created: str | None = None
        self.setWindowTitle("New split")
        self.setMinimumWidth(460)
        self.name = QLineEdit(self._free_name())
        self.mode = QComboBox()
        for mode in MODES:
            self.mode.addItem(mode, mode)
        self.mode.setToolTip("blocks: contiguous temporal blocks per run; leave-one-run-out: one fold per run")
        self.folds = QSpinBox()
        self.folds.setRange(2, 100)
        self.folds.setValue(SplitPlan().folds)
        self.buffer_unit = QComboBox()
        self.buffer_unit.addItem("frames", "frames")
        self.buffer_unit.addItem("seconds", "seconds")
        self.buffer = QDoubleSpinBox()
        self.buffer.setRange(0, 1e6)
        self.buffer_unit.currentIndexChanged.connect(self._unit_changed)
        self._unit_changed()
        buffer_row = QWidget()
        row = QHBoxLayout(buffer_row)
        row.setContentsMargins(0, 0, 0, 0)
        row.addWidget(self.buffer, 1)
        row.addWidget(self.buffer_unit)
        buffer_row.setToolTip("frames this close to a validation block are left out of training in that fold")
        self.test_runs = {info.name: QCheckBox(f"{info.name}  ({info.frame_count} frames)") for info in project.runs()}
        runs_box = QWidget()
        runs_layout = QVBoxLayout(runs_box)
        runs_layout.setContentsMargins(0, 0, 0, 0)
        for box in self.test_runs.values():
            box.setToolTip("hold this run out as a test run: never in any fold's train or val")
            runs_layout.addWidget(box)
        if not self.test_runs:
            runs_layout.addWidget(QLabel("no runs"))
        self.hint = QLabel()
        self.hint.setWordWrap(True)
        self.hint.setStyleSheet("color: #9aa0a8;")
        self.seed = QSpinBox()
        self.seed.setRange(0, 2**31 - 1)
        self.replace = QCheckBox("replace a split of the same name")
        self.mode.currentIndexChanged.connect(self._mode_changed)
        self._mode_changed()
        form = QFormLayout(self)
        form.addRow(self.hint)
        form.addRow("&Name", self.name)
        form.addRow("&Mode", self.mode)
        form.addRow("&Folds", self.folds)
        form.addRow("&Buffer", buffer_row)
        form.addRow("Test runs", runs_box)
        form.addRow("&Seed", self.seed)
        form.addRow("", self.replace)
        form.addRow(ok_cancel(self, "Create"))

    def _free_name(self) -> str:
        taken = {s.name for s in self.project.splits()}
        return next(f"split{i}" for i in range(1, len(taken) + 2) if f"split{i}" not in taken)

    def _unit_changed(self) -> None:
        seconds = self.buffer_unit.currentData() == "seconds"
        self.buffer.setDecimals(2 if seconds else 0)
        self.buffer.setSingleStep(0.5 if seconds else 1)

    def _mode_changed(self) -> None:
        blocks = self.mode.currentData() == "blocks"
        self.hint.setText(MODE_TEXT[self.mode.currentData()])
        self.folds.setEnabled(blocks)
        self.buffer.setEnabled(blocks)
        self.buffer_unit.setEnabled(blocks)

    def plan(self) -> SplitPlan:
        seconds = self.buffer_unit.currentData() == "seconds"
        tests = tuple(name for name, box in self.test_runs.items() if box.isChecked())
        return SplitPlan(self.mode.currentData(), self.folds.value(),
                         0 if seconds else int(self.buffer.value()),
                         self.buffer.value() if seconds and self.buffer.value() > 0 else None,
                         tests, self.seed.value())

    def accept(self) -> None:
        name = self.name.text().strip()
        try:
            save_split(self.project, name, plan_split(self.project, self.plan()), replace=self.replace.isChecked())
        except BarnlabError as exc:
            show_error(self, exc, "New split")
            return
        self.created = name
        super().accept()


class TaskDialog(QDialog):
    """A dialog that runs one core function in the background with a progress bar and a Cancel button.

    Subclasses build their form into ``self.form`` and call :meth:`start`; closing while running cancels.
    """

    finishedWork = Signal(object)

    def __init__(self, title: str, action: str, parent: QWidget | None = None):
        super().__init__(parent)
        self.setWindowTitle(title)
        self.setMinimumWidth(540)
        self.runner = TaskRunner(1, self)
        self.task: Task | None = None
        self.form = QFormLayout()
        self.progress = QProgressBar()
        self.progress.setRange(0, 1)
        self.progress.setValue(0)
        self.progress.setFormat("%p%")
        self.status = QLabel(" ")
        self.status.setWordWrap(True)
        self.status.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.buttons = QDialogButtonBox()
        self.go = self.buttons.addButton(action, QDialogButtonBox.ButtonRole.AcceptRole)
        self.stop = self.buttons.addButton(QDialogButtonBox.StandardButton.Cancel)
        self.close_button = self.buttons.addButton(QDialogButtonBox.StandardButton.Close)
        self.go.clicked.connect(self._go)
        self.stop.clicked.connect(self.cancel)
        self.close_button.clicked.connect(self.reject)
        self.stop.setEnabled(False)
        layout = QVBoxLayout(self)
        layout.addLayout(self.form)
        layout.addWidget(self.progress)
        layout.addWidget(self.status)
        layout.addStretch(1)
        layout.addWidget(self.buttons)

    def work(self) -> Callable[[Callable], Any]:
        """The background function ``f(progress)``; raises BarnlabError for bad input."""
        raise NotImplementedError

    def done_text(self, result: Any) -> str:
        raise NotImplementedError

    def _go(self) -> None:
        try:
            function = self.work()
        except BarnlabError as exc:
            show_error(self, exc, self.windowTitle())
            return
        self.task = Task(function, self.windowTitle().lower())
        self.task.signals.progress.connect(self._progress)
        self.task.signals.finished.connect(self._finished)
        self.task.signals.failed.connect(self._failed)
        self._set_running(True)
        self.status.setText("Working…")
        self.runner.start(self.task)

    def running(self) -> bool:
        return self.task is not None and not self.task.done.is_set()

    def cancel(self) -> None:
        if self.task is not None:
            self.task.cancel()
            self.status.setText("Cancelling…")

    def _set_running(self, running: bool) -> None:
        self.go.setEnabled(not running)
        self.stop.setEnabled(running)
        self.close_button.setEnabled(not running)
        for i in range(self.form.rowCount()):
            item = self.form.itemAt(i, QFormLayout.ItemRole.FieldRole)
            if item is not None and item.widget() is not None:
                item.widget().setEnabled(not running)

    def _progress(self, done: int, total: int, text: str) -> None:
        self.progress.setRange(0, max(total, 1))
        self.progress.setValue(done)
        if text:
            self.status.setText(f"{text} ({done} / {total})")

    def _finished(self, result: Any) -> None:
        self._set_running(False)
        self.progress.setValue(self.progress.maximum())
        self.status.setText(self.done_text(result))
        self.finishedWork.emit(result)

    def _failed(self, exc: BaseException) -> None:
        self._set_running(False)
        self.progress.setValue(0)
        if isinstance(exc, Cancelled):
            self.status.setText("Cancelled: nothing was written.")
        else:
            self.status.setText(f"Failed: {exc}")
            show_error(self, exc, self.windowTitle())

    def reject(self) -> None:
        if self.running():
            self.cancel()
            return
        super().reject()

    def closeEvent(self, event) -> None:
        if self.running():
            self.cancel()
            self.runner.shutdown()
        super().closeEvent(event)


class ExportDialog(TaskDialog):
    """Format, split and output folder for :func:`labeling.export.export`."""

    def __init__(self, project: Project, split: str | None = None, parent: QWidget | None = None):
        super().__init__("Export training set", "Export", parent)
        self.folder = project.location
        self.format = QComboBox()
        for key in FORMATS:
            self.format.addItem(f"{key} — {FORMAT_TEXT.get(key, key)}", key)
        self.split = QComboBox()
        self.split.addItem("no split: every annotated frame", None)
        for info in project.splits():
            self.split.addItem(info.name, info.name)
        if split is not None:
            self.split.setCurrentIndex(max(0, self.split.findData(split)))
        self.out = QLineEdit()
        self.out.setPlaceholderText("a new or empty folder")
        self.paths = QComboBox()
        for key in PATH_MODES:
            self.paths.addItem(PATHS_TEXT[key], key)
        self.paths.setToolTip("How folds/<i>/train.txt and the other lists name the images (semantic format)")
        self.force = QCheckBox("replace the folder if it is an earlier export")
        self.form.addRow("&Format", self.format)
        self.form.addRow("Image &paths", self.paths)
        self.form.addRow("&Split", self.split)
        self.form.addRow("&Output folder", _path_row(self.out, self._browse))
        self.form.addRow("", self.force)
        self.format.currentIndexChanged.connect(self._show_paths)
        self._show_paths()

    def _show_paths(self) -> None:
        """The path mode belongs to the semantic format's image lists only."""
        self.form.setRowVisible(self.paths, self.format.currentData() == "semantic")

    def _browse(self) -> None:
        path = QFileDialog.getExistingDirectory(self, "Export into folder")
        if path:
            self.out.setText(path)

    def work(self):
        out = self.out.text().strip()
        if not out:
            raise BarnlabError("choose an output folder for the export")
        folder, fmt, split = self.folder, self.format.currentData(), self.split.currentData()
        force = self.force.isChecked()
        paths = self.paths.currentData() if fmt == "semantic" else None

        def run(progress):
            with Project.open(folder, write=False) as project:
                return export(project, Path(out).expanduser(), fmt, split, force, progress, paths)

        return run

    def done_text(self, manifest: dict) -> str:
        counts = manifest["counts"]
        annotations = sum(counts["annotations"].values())
        return (f"Exported {counts['frames']} frames, {annotations} annotations "
                f"({manifest['format']}{', ' + manifest['paths'] + ' paths' if manifest.get('paths') else ''}, "
                f"split {manifest['split'] or 'none'}) to {self.out.text().strip()}")


class ImportCocoDialog(TaskDialog):
    """A COCO JSON file and an optional run for :func:`labeling.import_coco.import_coco`; shows the report."""

    def __init__(self, project: Project, parent: QWidget | None = None):
        super().__init__("Import COCO annotations", "Import", parent)
        self.folder = project.location
        self.file = QLineEdit()
        self.file.setPlaceholderText("instances JSON from CVAT, Label Studio or barnlab")
        self.run = QComboBox()
        self.run.addItem("any run (match by file name)", None)
        for info in project.runs():
            self.run.addItem(info.name, info.name)
        self.skip_invalid = QCheckBox("skip segmentations that do not fit their frame (default: import nothing)")
        self.form.addRow("&File", _path_row(self.file, self._browse))
        self.form.addRow("&Run", self.run)
        self.form.addRow("", self.skip_invalid)

    def _browse(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "COCO annotations", "", "COCO JSON (*.json);;All files (*)")
        if path:
            self.file.setText(path)

    def work(self):
        path = self.file.text().strip()
        if not path:
            raise BarnlabError("choose a COCO JSON file to import")
        folder, run, skip_invalid = self.folder, self.run.currentData(), self.skip_invalid.isChecked()

        def job(progress):
            with Project.open(folder) as project:
                return import_coco(project, Path(path).expanduser(), run, progress, skip_invalid)

        return job

    def done_text(self, report: ImportReport) -> str:
        per_class = ", ".join(f"{n} {name}" for name, n in sorted(report.per_class.items())) or "none"
        lines = [f"Imported {report.imported} annotations ({per_class}) on {report.matched_images} matched images."]
        for title, names in (("Unmatched images", report.unmatched_images),
                             ("Ambiguous images (several frames match)", report.ambiguous_images)):
            if names:
                shown = ", ".join(names[:5]) + (f", … ({len(names) - 5} more)" if len(names) > 5 else "")
                lines.append(f"{title}: {len(names)} — {shown}")
        if report.unknown_categories:
            lines.append("Unknown categories (no class of that name): " + ", ".join(
                f"{name} ({n})" for name, n in sorted(report.unknown_categories.items())))
        if report.skipped:
            lines.append("Skipped: " + ", ".join(f"{reason} ({n})" for reason, n in sorted(report.skipped.items())))
        lines += report.invalid[:5] + ([f"… ({len(report.invalid) - 5} more)"] if len(report.invalid) > 5 else [])
        return "\n".join(lines)
