"""The splits panel: stored split plans, the selected fold's timeline per run, its class balance and warnings.

:func:`install` adds it to the main window as a tab with a Dataset menu (New split, Export, Import COCO).
"""

from __future__ import annotations

import html
import time

from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import (QComboBox, QFrame, QHBoxLayout, QLabel, QMessageBox, QPushButton, QScrollArea,
                               QTabBar, QVBoxLayout, QWidget)

from app.balance_chart import BalanceChart
from app.error_dialog import show_error
from app.split_timeline import RunTrack, SplitTimeline
from labeling.errors import BarnlabError
from labeling.project import Project
from labeling.split_balance import BalanceReport, balance_report
from labeling.splits import SplitResult, describe_split, load_split


def _heading(text: str) -> QLabel:
    label = QLabel(text)
    label.setStyleSheet("color: #9aa0a8; font-weight: bold; padding-top: 6px;")
    return label


class SplitsPanel(QWidget):
    """Shows the project's splits; New, Export and Import ask the window for the dataset dialogs (signals)."""

    newRequested = Signal()
    exportRequested = Signal()
    importRequested = Signal()

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.project: Project | None = None
        self.result: SplitResult | None = None
        self.report: BalanceReport | None = None
        self.splits = QComboBox()
        self.splits.setMinimumWidth(180)
        self.splits.currentIndexChanged.connect(self._split_chosen)
        buttons = {}
        for key, text in (("new", "New split…"), ("delete", "Delete"), ("export", "Export…"),
                          ("import", "Import COCO…")):
            buttons[key] = QPushButton(text)
        buttons["new"].clicked.connect(self.newRequested)
        buttons["delete"].clicked.connect(self.delete_selected)
        buttons["export"].clicked.connect(self.exportRequested)
        buttons["import"].clicked.connect(self.importRequested)
        self.buttons = buttons
        top = QHBoxLayout()
        top.addWidget(QLabel("Split"))
        top.addWidget(self.splits)
        for key in ("new", "delete"):
            top.addWidget(buttons[key])
        top.addStretch(1)
        for key in ("export", "import"):
            top.addWidget(buttons[key])
        self.params = QLabel()
        self.params.setObjectName("splitParams")
        self.params.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.folds = QTabBar()
        self.folds.setExpanding(False)
        self.folds.setDrawBase(False)
        self.folds.currentChanged.connect(self._show_fold)
        self.timeline = SplitTimeline()
        scroll = QScrollArea()
        scroll.setWidget(self.timeline)
        scroll.setWidgetResizable(True)
        scroll.setFrameShape(QFrame.Shape.NoFrame)
        self.chart = BalanceChart()
        self.warnings = QLabel()
        self.warnings.setObjectName("splitWarnings")
        self.warnings.setWordWrap(True)
        self.warnings.setAlignment(Qt.AlignmentFlag.AlignTop | Qt.AlignmentFlag.AlignLeft)
        self.warnings.setMinimumWidth(260)
        self.warnings.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.warnings.setStyleSheet("QLabel#splitWarnings { background: #2b2d31; border-radius: 6px; padding: 10px; }")
        bottom = QHBoxLayout()
        bottom.addWidget(self.chart, 2)
        bottom.addSpacing(12)
        bottom.addWidget(self.warnings, 1)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(12, 10, 12, 10)
        layout.addLayout(top)
        layout.addWidget(self.params)
        layout.addSpacing(4)
        layout.addWidget(self.folds)
        layout.addWidget(_heading("Timeline: each run's annotated frames by role in the selected fold"))
        layout.addWidget(scroll)
        layout.addWidget(_heading("Class balance"))
        layout.addLayout(bottom, 1)
        self.scroll = scroll
        self.set_project(None)

    # ----- state -----------------------------------------------------------

    def set_project(self, project: Project | None, select: str | None = None) -> None:
        """Show ``project``'s splits, selecting ``select`` (default: the current one, else the newest)."""
        self.project = project
        keep = select or self.current()
        self.splits.blockSignals(True)
        self.splits.clear()
        names = [s.name for s in project.splits()] if project else []
        for name in names:
            self.splits.addItem(name, name)
        if names:
            self.splits.setCurrentIndex(names.index(keep) if keep in names else len(names) - 1)
        self.splits.blockSignals(False)
        for key in ("new", "export", "import"):
            self.buttons[key].setEnabled(project is not None)
        self._split_chosen()

    def current(self) -> str | None:
        return self.splits.currentData()

    def refresh(self) -> None:
        """Re-read the splits and the balance (after annotations changed)."""
        self.set_project(self.project)

    def delete_selected(self) -> None:
        name = self.current()
        if self.project is None or name is None:
            return
        answer = QMessageBox.question(self, "Delete split", f"Delete the split {name!r}? Exports made from it "
                                                            "stay where they are.")
        if answer != QMessageBox.StandardButton.Yes:
            return
        try:
            self.project.delete_split(name)
        except BarnlabError as exc:
            show_error(self, exc)
        self.set_project(self.project)

    def _split_chosen(self) -> None:
        name = self.current()
        self.buttons["delete"].setEnabled(name is not None)
        self.result = self.report = None
        if self.project is not None and name is not None:
            try:
                self.result = load_split(self.project, name)
                self.report = balance_report(self.project, self.result)
            except BarnlabError as exc:
                show_error(self, exc)
        self._show_split(name)

    # ----- showing -----------------------------------------------------------

    def _show_split(self, name: str | None) -> None:
        fold = self.folds.currentIndex()
        self.folds.blockSignals(True)
        while self.folds.count():
            self.folds.removeTab(0)
        if self.result is not None:
            for k in range(self.result.folds):
                self.folds.addTab(f"Fold {k}")
            self.folds.setCurrentIndex(min(max(fold, 0), self.result.folds - 1))
        self.folds.blockSignals(False)
        self.folds.setVisible(self.result is not None)
        if self.result is None:
            hint = "Open a project first." if self.project is None else \
                "No split yet: Dataset → New split… cuts each run into temporal blocks with buffers."
            self.params.setText(hint)
            self.warnings.setText("")
        else:
            created = next(s.created for s in self.project.splits() if s.name == name)
            self.params.setText(f"<b>{name}</b>  ·  {describe_split(self.result.params)}  ·  created "
                                f"{time.strftime('%Y-%m-%d %H:%M', time.localtime(created))}")
            self._show_warnings(self.report.warnings)
        self._show_fold(self.folds.currentIndex())

    def _show_warnings(self, warnings: list[str]) -> None:
        if warnings:
            items = "".join(f"<li>{html.escape(w, quote=False)}</li>" for w in warnings)
            self.warnings.setText(f"<b style='color:#f0a030'>⚠ {len(warnings)} balance warning"
                                  f"{'s' if len(warnings) != 1 else ''}</b><ul style='margin-left:-20px'>{items}</ul>")
        else:
            self.warnings.setText("<b style='color:#5cb85c'>✓ Balanced</b><br>Every class appears in the "
                                  "training and validation set of every fold.")

    def _show_fold(self, fold: int) -> None:
        if self.result is None or fold < 0:
            self.timeline.set_tracks([])
            self.scroll.setMinimumHeight(self.timeline.sizeHint().height())
            self.chart.set_rows([], [])
            return
        spans = self.result.timeline(fold)
        counts = {r.name: r.frame_count for r in self.project.runs()}
        tracks = [RunTrack(run, counts[run], spans[run]) for run in self.result.runs()]
        rows = [r for r in self.report.rows if r.fold in (fold, None)]
        self.timeline.set_tracks(tracks, {r.role: r.frames for r in rows})
        self.scroll.setMinimumHeight(min(self.timeline.sizeHint().height(), 320))
        classes = [(c.name, c.color) for c in self.project.classes()]
        self.chart.set_rows(rows, classes, f"Fold {fold}: share of frames showing each class")


def install(window) -> SplitsPanel:
    """Add the splits panel as a tab of ``window`` (a MainWindow) and a Dataset menu before Help."""
    from app.dataset_dialogs import ExportDialog, ImportCocoDialog, NewSplitDialog

    panel = SplitsPanel()
    window.splits_panel = panel
    window.add_tab(panel, "Splits")
    editor = window.editor

    def project():
        if editor.project is None:
            window.statusBar().showMessage("Open or create a project first", 5000)
        return editor.project

    def new_split() -> None:
        if project() is not None:
            dialog = NewSplitDialog(editor.project, window)
            if dialog.exec():
                panel.set_project(editor.project, dialog.created)
                window.tabs.setCurrentWidget(panel)

    def export_set() -> None:
        if project() is not None:
            ExportDialog(editor.project, panel.current(), window).exec()

    def import_annotations() -> None:
        if project() is not None:
            dialog = ImportCocoDialog(editor.project, window)
            dialog.finishedWork.connect(lambda _report: imported())
            dialog.exec()

    def imported() -> None:
        if editor.run is not None:
            editor.annotations_changed(editor.selected_id)
        panel.refresh()

    panel.newRequested.connect(new_split)
    panel.exportRequested.connect(export_set)
    panel.importRequested.connect(import_annotations)
    editor.projectChanged.connect(lambda: panel.set_project(editor.project))
    window.tabs.currentChanged.connect(lambda _i: window.tabs.currentWidget() is panel and panel.refresh())
    menu = window.menuBar().addMenu("&Dataset")
    window.menuBar().insertMenu(window.menu("help").menuAction(), menu)
    window.menus["dataset"] = menu
    window.actions_by_name["dataset.new_split"] = menu.addAction("&New split…", new_split)
    window.actions_by_name["dataset.export"] = menu.addAction("&Export…", export_set)
    window.actions_by_name["dataset.import_coco"] = menu.addAction("&Import COCO…", import_annotations)
    panel.set_project(editor.project)
    return panel
