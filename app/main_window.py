"""The labeling app's main window and ``run_app``.

Other panels plug in with :meth:`MainWindow.add_panel` (a dock) or :meth:`MainWindow.add_tab` (a central tab),
and reach the menus by name through :meth:`MainWindow.menu`. ``window.editor.project`` is the open project;
``window.editor.projectChanged`` fires when it changes.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable

from PySide6.QtCore import QSettings, Qt
from PySide6.QtGui import QAction, QIcon
from PySide6.QtWidgets import (QApplication, QDockWidget, QHBoxLayout, QLabel, QMainWindow, QMenu, QSizePolicy,
                               QStackedWidget, QTabWidget, QVBoxLayout, QWidget)

from app.window_actions import build_actions, build_menus, build_toolbar
from app.canvas import Canvas
from app.classes_panel import ClassesPanel
from app.conflict_dialog import show_conflict
from app.error_dialog import install_excepthook, show_error
from app.frame_strip import STATE_TEXT, FrameStrip, StateLegend
from app.label_editor import LabelEditor
from app.project_controller import ProjectController
from app.run_browser import RunBrowser
from app.shortcuts_dialog import ShortcutsDialog
from app.status_bar import StatusWidgets
from app.team_watch import TeamWatch
import assets
from app import reconstruction_panel, splits_panel
from app.theme import apply_theme
from app.welcome import WelcomePage
from labeling import overlay
from labeling.project_team import EditConflict
from labeling.segmenters.base import Segmenter

SegmenterLoader = Callable[[str, "Path | None"], Segmenter]


def _load_segmenter(name: str, models_dir: Path | None) -> Segmenter:
    from labeling.segmenters.catalog import load_segmenter

    return load_segmenter(name, models_dir)


class MainWindow(QMainWindow):
    def __init__(self, segmenter_loader: SegmenterLoader = _load_segmenter, segmenter_name: str | None = None,
                 models_dir: Path | None = None):
        super().__init__()
        self.setWindowTitle("barnlab")
        self.resize(1400, 880)
        self.settings = QSettings("barnlab", "barnlab")
        self.segmenter_loader = segmenter_loader
        self.editor = LabelEditor(self)
        self.team = TeamWatch(self.editor, self.settings, self)
        self.projects = ProjectController(self)
        self.editor.models_dir = models_dir or self._default_models_dir()
        self.opacity = 0.45
        self.depth_view = False
        self.masks_visible = True
        self.actions_by_name: dict[str, QAction] = {}
        self.menus: dict[str, QMenu] = {}
        self._build_central()
        build_actions(self)
        build_menus(self)
        self.toolbar = build_toolbar(self)
        self._build_docks()
        self._build_status_bar()
        self._connect_editor()
        splits_panel.install(self)
        reconstruction_panel.install(self)
        self.set_tool("points")
        self._show_project()
        self.load_segmenter(segmenter_name or self.settings.value("segmenter", "builtin"))

    # ----- building ------------------------------------------------------

    def _build_central(self) -> None:
        self.canvas = Canvas()
        self.strip = FrameStrip()
        self.frame_label = QLabel()
        self.frame_label.setObjectName("frameLabel")
        # long frame text is cut, not allowed to widen the window past small screens
        self.frame_label.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
        label_page = QWidget()
        layout = QVBoxLayout(label_page)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(2)
        layout.addWidget(self.canvas, 1)
        layout.addWidget(self.strip)
        below = QHBoxLayout()
        below.addWidget(self.frame_label, 1)
        below.addWidget(StateLegend())
        layout.addLayout(below)
        self.welcome = WelcomePage()
        self.stack = QStackedWidget()
        self.stack.addWidget(self.welcome)
        self.stack.addWidget(label_page)
        self.tabs = QTabWidget()
        self.tabs.setDocumentMode(True)
        self.tabs.setTabBarAutoHide(True)
        self.tabs.addTab(self.stack, "Label")
        self.setCentralWidget(self.tabs)
        self.canvas.pointAdded.connect(self.editor.add_point)
        self.canvas.boxDrawn.connect(self.editor.set_box)
        self.canvas.strokeDrawn.connect(self.editor.stroke)
        self.canvas.hovered.connect(self._hover)
        self.canvas.left.connect(self._unhover)
        self.strip.frameChosen.connect(self.editor.go_to)
        self.welcome.newRequested.connect(self.projects.new)
        self.welcome.openRequested.connect(self.projects.choose)
        self.welcome.sharedRequested.connect(self.projects.choose_shared)
        self.welcome.demoRequested.connect(self.projects.open_demo)
        self.welcome.recentChosen.connect(self.open_project)

    def scale_brush(self, factor: float) -> None:
        """Tools -> Smaller/Larger brush: the radius times ``factor``, by at least one pixel."""
        value = self.radius.value()
        self.radius.setValue(max(1, round(value * factor)) if factor < 1 else max(value + 1, round(value * factor)))

    def change_opacity(self, step: int) -> None:
        self.opacity_slider.setValue(self.opacity_slider.value() + step)

    def _build_docks(self) -> None:
        self.runs = RunBrowser()
        self.runs.runChosen.connect(self._choose_run)
        self.add_panel("Runs", self.runs, Qt.DockWidgetArea.LeftDockWidgetArea)
        self.classes_panel = ClassesPanel()
        self.classes_panel.classChosen.connect(self.editor.select_class)
        self.classes_panel.visibilityChanged.connect(self._show_overlay)
        self.classes_panel.editRequested.connect(self.class_menu.edit)
        self.classes_panel.addRequested.connect(self.class_menu.add)
        self.classes_panel.annotationChosen.connect(self.editor.select_annotation)
        self.add_panel("Classes", self.classes_panel, Qt.DockWidgetArea.RightDockWidgetArea)
        self.runs.setMinimumWidth(220)
        self.classes_panel.setMinimumWidth(270)

    def _build_status_bar(self) -> None:
        self.status = StatusWidgets(self.statusBar(), self.editor.jobs.cancel_all)

    def _connect_editor(self) -> None:
        e = self.editor
        e.projectChanged.connect(self._show_project)
        e.runChanged.connect(self._show_run)
        e.frameChanged.connect(self._show_frame)
        e.annotationsChanged.connect(self._show_annotations)
        e.hoverChanged.connect(self._show_hover)
        e.countsChanged.connect(self._show_counts)
        e.proposalChanged.connect(self._show_proposal)
        e.statesChanged.connect(self._show_states)
        e.classChanged.connect(self._show_classes)
        e.segmenterChanged.connect(lambda: self.status.show_segmenter(self.editor.segmenter))
        e.embeddingProgress.connect(self.status.show_embeddings)
        e.busy.connect(self.status.show_busy)
        e.error.connect(self._show_error)
        self.team.changed.connect(self._show_team)
        e.message.connect(lambda text: self.statusBar().showMessage(text, 5000))

    # ----- extension points ----------------------------------------------

    def add_panel(self, title: str, widget: QWidget,
                  area: Qt.DockWidgetArea = Qt.DockWidgetArea.RightDockWidgetArea) -> QDockWidget:
        """Add ``widget`` as a dock (with a toggle in the View menu) and return the dock."""
        dock = QDockWidget(title, self)
        dock.setObjectName(f"{title}Dock")
        dock.setWidget(widget)
        self.addDockWidget(area, dock)
        if "view" in self.menus:
            self.menus["view"].addAction(dock.toggleViewAction())
        return dock

    def add_tab(self, widget: QWidget, title: str) -> int:
        """Add a central tab beside the labeling view (the tab bar appears once there are two)."""
        return self.tabs.addTab(widget, title)

    def menu(self, name: str) -> QMenu:
        """A top-level menu by its name ("project", "edit", "frame", "tools", "view", "help", …)."""
        return self.menus[name.lower()]

    def open_project(self, folder: str | Path) -> bool:
        """Open the project in ``folder`` (:meth:`ProjectController.open`); False (after a dialog) when it fails."""
        return self.projects.open(folder)

    def _default_models_dir(self) -> Path | None:
        from app.paths import default_models_dir
        from labeling.segmenters.catalog import models_dir

        return models_dir(self.settings.value("modelsDir") or None, default_models_dir())

    # ----- segmenter -----------------------------------------------------

    def load_segmenter(self, name: str) -> None:
        models_dir, loader = self.editor.models_dir, self.segmenter_loader
        self.status.segmenter_label.setText(f"Segmenter: loading {name}…")

        def done(segmenter: Segmenter) -> None:
            self.settings.setValue("segmenter", name)
            self.editor.set_segmenter(segmenter, name, models_dir)

        task = self.editor.run_job(lambda _progress: loader(name, models_dir), f"Loading segmenter {name}", done)
        task.signals.failed.connect(lambda _exc: self._segmenter_failed(name))

    def _segmenter_failed(self, name: str) -> None:
        if self.editor.segmenter is None and name != "builtin":
            self.load_segmenter("builtin")
        else:
            self.status.show_segmenter(self.editor.segmenter)

    # ----- classes -------------------------------------------------------

    def classes_edited(self) -> None:
        """A class was added or changed: show the new names, colours and counts."""
        self._show_classes()
        self._show_project_runs()
        if self.editor.index is not None:
            self.editor.annotations_changed(self.editor.selected_id)

    # ----- tools and view -------------------------------------------------

    def set_tool(self, tool: str) -> None:
        self.actions_by_name[f"tool.{tool}"].setChecked(True)
        self.canvas.set_tool(tool)

    def radius_changed(self, value: int) -> None:
        self.editor.radius = value
        self.canvas.set_radius(value)

    def opacity_changed(self, value: int) -> None:
        self.opacity = value / 100
        self._show_overlay()

    def toggle_depth(self) -> None:
        self.depth_view = not self.depth_view
        self.actions_by_name["view.depth"].setChecked(self.depth_view)
        if self.depth_view and self.editor.frame is not None and self.editor.frame.depth is None:
            self.statusBar().showMessage("This frame has no depth image", 5000)
        self._show_image()

    def toggle_masks(self) -> None:
        self.masks_visible = not self.masks_visible
        self.actions_by_name["view.masks"].setChecked(self.masks_visible)
        self.canvas.set_overlay_visible(self.masks_visible)

    def delete_annotation(self) -> None:
        e = self.editor
        selected = e.selected_annotation()
        if selected is None and self.canvas.underMouse():
            pos = self.canvas.mapToScene(self.canvas.mapFromGlobal(self.cursor().pos()))
            selected = e.annotation_at(pos.x(), pos.y(), self.classes_panel.hidden)
        e.delete(selected)

    def show_shortcuts(self) -> None:
        ShortcutsDialog(self).exec()

    def about(self) -> None:
        from PySide6.QtWidgets import QMessageBox

        QMessageBox.about(self, "About barnlab", "barnlab: label cows and silage in RGB-D barn runs.\n"
                                                 "Press F1 for the keyboard shortcuts.")

    # ----- showing the editor's state ---------------------------------------

    def _show_project(self) -> None:
        project = self.editor.project
        self.stack.setCurrentIndex(1 if project is not None else 0)
        self.welcome.set_recent(self.projects.recent())
        self.setWindowTitle(f"barnlab — {project.public_location}" if project else "barnlab")
        self._show_project_runs()

    def _show_project_runs(self) -> None:
        run = self.editor.run
        self.runs.refresh(self.editor.project, run.name if run else None)

    def _choose_run(self, name: str) -> None:
        if self.editor.run is None or self.editor.run.name != name:
            self.editor.open_run(name)

    def _show_run(self) -> None:
        self._show_project_runs()
        self._show_states()
        self._show_classes()

    def _show_states(self) -> None:
        self.strip.set_frames(self.editor.order, self.editor.states)
        self._show_frame_label()

    def _show_team(self) -> None:
        project = self.editor.project
        self.strip.set_claims(self.team.others)
        self.status.show_team(project.user if project else None, self.team.progress)
        self._show_frame_label()

    def _show_error(self, exc: BaseException) -> None:
        if isinstance(exc, EditConflict):
            show_conflict(self, exc, self.team.reload)
        else:
            show_error(self, exc)

    def _show_frame(self) -> None:
        self.strip.set_current(self.editor.index)
        self._show_image()
        self._show_frame_label()

    def _show_frame_label(self) -> None:
        e = self.editor
        if e.run is None or e.index is None:
            self.frame_label.setText("  No run: import one with Project → Import run (Ctrl+I)"
                                     if e.project else "")
            return
        position = e.order.index(e.index) + 1 if e.index in e.order else 0
        ref = e.run.frames[e.index]
        state = STATE_TEXT[e.states.get(e.index, "todo")]
        labeled = sum(1 for s in e.states.values() if s != "todo")
        self.frame_label.setText(f"  {e.run.name}  ·  frame {e.index}  ({position} / {len(e.order)})"
                                 f"{self.team.frame_note()}  ·  {state}  ·  {len(e.order) - labeled} to do  ·  "
                                 f"t = {ref.timestamp - e.run.frames[0].timestamp:.3f} s")
        self.frame_label.setToolTip(f"{labeled} of {len(e.order)} frames labeled, done or skipped")

    def _show_image(self) -> None:
        frame = self.editor.frame
        if frame is None:
            self.canvas.set_image(None)
        elif self.depth_view and frame.depth is not None:
            self.canvas.set_image(overlay.depth_colormap(frame.depth))
        else:
            self.canvas.set_image(frame.color)

    def _show_overlay(self) -> None:
        self.canvas.set_overlay(self.editor.overlay(self.opacity, self.classes_panel.hidden))
        self._show_hover()

    def _show_hover(self) -> None:
        self.canvas.set_hover(self.editor.hover_overlay(self.classes_panel.hidden))

    def _show_annotations(self) -> None:
        self._show_overlay()
        colors = {c.name: c.color for c in self.editor.classes()}
        self.classes_panel.set_annotations(self.editor.annotations, colors, self.editor.selected_id)

    def _show_counts(self) -> None:
        self._show_classes()
        self._show_project_runs()

    def _show_proposal(self) -> None:
        colors = {c.name: c.color for c in self.editor.classes()}
        self.canvas.set_proposal(self.editor.proposal_outline(), colors.get(self.editor.class_name, "#ffffff"))
        self.canvas.set_prompts(self.editor.prompts)
        self.status.show_choice(self.editor.proposal)

    def _show_classes(self) -> None:
        e = self.editor
        counts = e.project.labeled_counts(e.run.name) if e.project and e.run else {}
        self.classes_panel.set_classes(e.classes(), e.class_name, counts)

    def _hover(self, x: float, y: float) -> None:
        e = self.editor
        if e.frame is None:
            return
        if not e.inside(x, y):
            self._unhover()
            return
        depth = overlay.depth_at(e.frame.depth, x, y, e.run.depth_scale)
        text = f"x {int(x)}, y {int(y)}  ·  " + (f"depth {depth:.3f} m" if depth is not None else "no depth")
        under = e.annotation_at(x, y, self.classes_panel.hidden)
        e.hover(under)
        if under is not None:
            text += f"  ·  {under.class_name} #{under.id}"
        self.status.position_label.setText(text)

    def _unhover(self) -> None:
        self.status.position_label.setText("")
        self.editor.hover(None)

    # ----- closing -------------------------------------------------------

    def closeEvent(self, event) -> None:
        """Cancel background work, wait for it, then close the project."""
        self.statusBar().showMessage("Stopping background work…")
        self.team.leave()
        self.editor.shut_down()
        super().closeEvent(event)


def run_app(project: str | None = None) -> int:
    """Open the labeling app (on ``project`` when given) and run it until the window closes."""
    app = QApplication.instance() or QApplication(sys.argv[:1])
    app.setOrganizationName("barnlab")
    app.setApplicationName("barnlab")
    app.setDesktopFileName("barnlab")
    app.setWindowIcon(QIcon(str(Path(assets.__file__).parent / "barnlab.png")))
    apply_theme(app)
    install_excepthook()
    window = MainWindow()
    window.show()
    if project:
        window.open_project(project)
    return app.exec()
