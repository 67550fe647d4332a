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
from PySide6.QtGui import QAction, QActionGroup, QIcon, QKeySequence
from PySide6.QtWidgets import (QApplication, QDockWidget, QFileDialog, QHBoxLayout, QLabel, QMainWindow, QMenu,
                               QProgressBar, QPushButton, QSizePolicy, QSlider, QSpinBox, QStackedWidget, QTabWidget,
                               QToolBar, QVBoxLayout, QWidget)

from app.canvas import TOOLS, Canvas
from app.classes_panel import ClassDialog, ClassesPanel
from app.error_dialog import install_excepthook, show_error
from app.frame_strip import STATE_TEXT, FrameStrip, StateLegend
from app.label_editor import LabelEditor
from app.run_browser import RunBrowser
from app.shortcuts import BY_NAME, SHORTCUTS
from app.shortcuts_dialog import ShortcutsDialog
import assets
from app import reconstruction_panel, splits_panel
from app.theme import apply_theme
from app.welcome import WelcomePage
from labeling import overlay
from labeling.errors import BarnlabError
from labeling.project import Project
from labeling.segmenters.base import Segmenter

RECENT_KEY, RECENT_MAX = "recentProjects", 8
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
        self.editor.models_dir = models_dir or self._default_models_dir()
        self.opacity = 0.45
        self.depth_view = False
        self.masks_visible = True
        self.actions_by_name: dict[str, QAction] = {}
        self.menus: dict[str, QMenu] = {}
        self._build_central()
        self._build_actions()
        self._build_menus()
        self._build_toolbar()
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
        self.welcome.newRequested.connect(self.new_project)
        self.welcome.openRequested.connect(self.choose_project)
        self.welcome.demoRequested.connect(self.open_demo)
        self.welcome.recentChosen.connect(self.open_project)

    def _build_actions(self) -> None:
        e = self.editor
        slots = {
            "project.new": self.new_project, "project.open": self.choose_project,
            "project.import": self.import_run, "project.quit": self.close,
            "frame.prev": lambda: e.step(-1), "frame.next": lambda: e.step(1),
            "frame.next_unlabeled": e.go_next_unlabeled,
            "frame.done": lambda: e.set_status("done"), "frame.skip": lambda: e.set_status("skipped"),
            "tool.points": lambda: self.set_tool("points"), "tool.box": lambda: self.set_tool("box"),
            "tool.brush": lambda: self.set_tool("brush"), "tool.eraser": lambda: self.set_tool("eraser"),
            "tool.smaller": lambda: self.radius.setValue(max(1, round(self.radius.value() / 1.25))),
            "tool.larger": lambda: self.radius.setValue(max(self.radius.value() + 1,
                                                            round(self.radius.value() * 1.25))),
            "edit.accept": e.accept, "edit.clear": e.clear_prompts, "edit.next_choice": e.next_choice,
            "edit.delete": self.delete_annotation,
            "edit.select_next": e.select_next_annotation,
            "edit.propagate": e.propagate, "edit.undo": e.undo_stack.undo, "edit.redo": e.undo_stack.redo,
            "view.depth": self.toggle_depth, "view.masks": self.toggle_masks,
            "view.less_opaque": lambda: self.opacity_slider.setValue(self.opacity_slider.value() - 10),
            "view.more_opaque": lambda: self.opacity_slider.setValue(self.opacity_slider.value() + 10),
            "view.fit": self.canvas.fit, "help.shortcuts": self.show_shortcuts,
        }
        for shortcut in SHORTCUTS:
            if shortcut.name in slots:
                self._add_action(shortcut.name, shortcut.text, shortcut.keys, slots[shortcut.name])
        for number, key in enumerate(BY_NAME["class.select"].keys, start=1):
            self._add_action(f"class.select.{number}", f"Class {number}", (key,),
                             lambda n=number: self.select_class_number(n))
        # Tab picks a mask only while the frame has the keyboard focus; elsewhere (the 3D tab's form) it moves it
        next_choice = self.actions_by_name["edit.next_choice"]
        next_choice.setShortcutContext(Qt.ShortcutContext.WidgetShortcut)
        self.canvas.addAction(next_choice)
        tools = QActionGroup(self)
        for tool in TOOLS:
            action = self.actions_by_name[f"tool.{tool}"]
            action.setCheckable(True)
            tools.addAction(action)
        for name in ("view.depth", "view.masks"):
            self.actions_by_name[name].setCheckable(True)
        self.actions_by_name["view.masks"].setChecked(True)
        e.undo_stack.canUndoChanged.connect(self.actions_by_name["edit.undo"].setEnabled)
        e.undo_stack.canRedoChanged.connect(self.actions_by_name["edit.redo"].setEnabled)
        self.actions_by_name["edit.undo"].setEnabled(False)
        self.actions_by_name["edit.redo"].setEnabled(False)

    def _add_action(self, name: str, text: str, keys: tuple[str, ...], slot) -> QAction:
        action = QAction(text, self)
        action.setShortcuts([QKeySequence(k) for k in keys])
        action.setShortcutContext(Qt.ShortcutContext.WindowShortcut)
        action.triggered.connect(lambda _checked=False: slot())
        self.addAction(action)
        self.actions_by_name[name] = action
        return action

    def _build_menus(self) -> None:
        a = self.actions_by_name
        groups = {
            "Project": ["project.new", "project.open", None, "project.import", None, "project.quit"],
            "Edit": ["edit.undo", "edit.redo", None, "edit.accept", "edit.clear", "edit.next_choice",
                     "edit.select_next", "edit.delete", None, "edit.propagate"],
            "Frame": ["frame.prev", "frame.next", "frame.next_unlabeled", None, "frame.done", "frame.skip"],
            "Tools": ["tool.points", "tool.box", "tool.brush", "tool.eraser", None, "tool.smaller", "tool.larger"],
            "Classes": [],
            "Segmenter": [],
            "View": ["view.depth", "view.masks", "view.less_opaque", "view.more_opaque", "view.fit", None],
            "Help": ["help.shortcuts"],
        }
        for title, names in groups.items():
            menu = self.menuBar().addMenu(f"&{title}")
            self.menus[title.lower()] = menu
            for name in names:
                menu.addSeparator() if name is None else menu.addAction(a[name])
        self.recent_menu = QMenu("Open &recent", self)
        self.menus["project"].insertMenu(a["project.import"], self.recent_menu)
        self.recent_menu.aboutToShow.connect(self._fill_recent)
        self.menus["classes"].aboutToShow.connect(self._fill_classes_menu)
        self.menus["segmenter"].aboutToShow.connect(self._fill_segmenter_menu)
        self.menus["help"].addAction("Open &demo project", self.open_demo)
        self.menus["help"].addAction("&About barnlab", self._about)

    def _build_toolbar(self) -> None:
        a = self.actions_by_name
        bar = QToolBar("Tools")
        bar.setObjectName("toolsBar")
        bar.setMovable(False)
        bar.setToolButtonStyle(Qt.ToolButtonStyle.ToolButtonTextOnly)
        for name, text in (("tool.points", "Points"), ("tool.box", "Box"), ("tool.brush", "Brush"),
                           ("tool.eraser", "Eraser")):
            a[name].setIconText(text)
            bar.addAction(a[name])
        bar.addWidget(QLabel("  Radius "))
        self.radius = QSpinBox()
        self.radius.setRange(1, 200)
        self.radius.setValue(8)
        self.radius.setSuffix(" px")
        self.radius.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
        self.radius.valueChanged.connect(self._radius_changed)
        self.radius.editingFinished.connect(self.canvas.setFocus)  # back to the keyboard shortcuts
        bar.addWidget(self.radius)
        bar.addSeparator()
        for name, text in (("edit.accept", "Accept"), ("edit.clear", "Clear"), ("edit.propagate", "Propagate"),
                           ("edit.undo", "Undo"), ("edit.redo", "Redo")):
            a[name].setIconText(text)
            bar.addAction(a[name])
        bar.addSeparator()
        a["view.depth"].setIconText("Depth")
        bar.addAction(a["view.depth"])
        bar.addWidget(QLabel("  Opacity "))
        self.opacity_slider = QSlider(Qt.Orientation.Horizontal)
        self.opacity_slider.setRange(0, 100)
        self.opacity_slider.setValue(round(self.opacity * 100))
        self.opacity_slider.setFixedWidth(120)
        self.opacity_slider.setFocusPolicy(Qt.FocusPolicy.NoFocus)
        self.opacity_slider.valueChanged.connect(self._opacity_changed)
        bar.addWidget(self.opacity_slider)
        for name in ("edit.accept", "edit.clear", "edit.propagate", "tool.points", "tool.box", "tool.brush",
                     "tool.eraser", "view.depth", "edit.undo", "edit.redo"):
            keys = a[name].shortcut().toString(QKeySequence.SequenceFormat.NativeText)
            a[name].setToolTip(f"{a[name].text()} ({keys})")
        self.addToolBar(bar)
        self.toolbar = bar

    def _build_docks(self) -> None:
        self.runs = RunBrowser()
        self.runs.runChosen.connect(self._choose_run)
        self.add_panel("Runs", self.runs, Qt.DockWidgetArea.LeftDockWidgetArea)
        self.classes_panel = ClassesPanel()
        self.classes_panel.classChosen.connect(self.editor.select_class)
        self.classes_panel.visibilityChanged.connect(self._show_overlay)
        self.classes_panel.editRequested.connect(self.edit_class)
        self.classes_panel.addRequested.connect(self.add_class)
        self.classes_panel.annotationChosen.connect(self.editor.select_annotation)
        self.add_panel("Classes", self.classes_panel, Qt.DockWidgetArea.RightDockWidgetArea)
        self.runs.setMinimumWidth(220)
        self.classes_panel.setMinimumWidth(270)

    def _build_status_bar(self) -> None:
        bar = self.statusBar()
        self.position_label = QLabel()
        self.position_label.setMinimumWidth(260)
        self.segmenter_label = QLabel("Segmenter: loading…")
        self.choice_label = QLabel()  # which of the segmenter's masks for these prompts is shown
        self.choice_label.hide()
        self.embedding_bar = QProgressBar()
        self.embedding_bar.setFixedWidth(330)
        self.embedding_bar.setFormat("Embeddings %v/%m")
        self.embedding_bar.setRange(0, 1)
        self.embedding_bar.hide()
        self.busy_label = QLabel()
        self.busy_bar = QProgressBar()
        self.busy_bar.setFixedWidth(140)
        self.cancel_button = QPushButton("Cancel")
        self.cancel_button.setFocusPolicy(Qt.FocusPolicy.NoFocus)
        self.cancel_button.clicked.connect(self.editor.jobs.cancel_all)
        for widget in (self.busy_label, self.busy_bar, self.cancel_button):
            widget.hide()
        for widget in (self.choice_label, self.position_label, self.busy_label, self.busy_bar, self.cancel_button,
                       self.segmenter_label, self.embedding_bar):
            bar.addPermanentWidget(widget)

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
        e.segmenterChanged.connect(self._show_segmenter)
        e.embeddingProgress.connect(self._show_embeddings)
        e.busy.connect(self._show_busy)
        e.error.connect(lambda exc: show_error(self, exc))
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

    # ----- project -------------------------------------------------------

    def open_project(self, folder: str | Path) -> bool:
        try:
            project = Project.open(folder, write=False)
        except BarnlabError as exc:
            show_error(self, exc)
            return False
        self._remember(project.folder)
        self.editor.set_project(project)
        if project.readonly:
            self.statusBar().showMessage(f"{project.folder} is read-only: you can look, but changes are not saved")
        return True

    def choose_project(self) -> None:
        folder = QFileDialog.getExistingDirectory(self, "Open project")
        if folder:
            self.open_project(folder)

    def new_project(self) -> None:
        folder = QFileDialog.getExistingDirectory(self, "New project: choose an empty folder")
        if not folder:
            return
        try:
            project = Project.create(folder)
        except BarnlabError as exc:
            show_error(self, exc)
            return
        self._remember(project.folder)
        self.editor.set_project(project)

    def import_run(self) -> None:
        from app.import_dialog import ImportDialog

        if self.editor.project is None:
            self.statusBar().showMessage("Open or create a project first", 5000)
            return
        dialog = ImportDialog(self)
        while dialog.exec():
            try:
                options = dialog.options()
                break
            except BarnlabError as exc:
                show_error(self, exc)
        else:
            return
        folder = self.editor.project.folder

        def job(progress):
            from labeling.sources import import_run

            with Project.open(folder) as project:
                return import_run(project, options.pop("source"), progress=progress, **options)

        self.editor.run_job(job, f"Importing {options['source'].name}", self._imported)

    def _imported(self, info) -> None:
        self.editor.open_run(info.name)
        self._show_project_runs()
        self.statusBar().showMessage(f"Imported run {info.name}: {info.frame_count} frames", 8000)

    def open_demo(self) -> None:
        from app.paths import default_demo_dir
        from labeling.project import DB_NAME

        folder = default_demo_dir()
        if (folder / DB_NAME).is_file():
            self.open_project(folder)
            return

        def job(progress):
            from labeling.demo import create_demo_project

            create_demo_project(folder, progress=progress).close()
            return folder

        self.editor.run_job(job, "Creating the demo project", self.open_project)

    def _remember(self, folder: Path) -> None:
        recent = [str(folder)] + [p for p in self.recent_projects() if p != str(folder)]
        self.settings.setValue(RECENT_KEY, recent[:RECENT_MAX])
        self.welcome.set_recent(self.recent_projects())

    def recent_projects(self) -> list[str]:
        value = self.settings.value(RECENT_KEY, [])
        return [value] if isinstance(value, str) else list(value or [])

    def _fill_recent(self) -> None:
        self.recent_menu.clear()
        for folder in self.recent_projects():
            self.recent_menu.addAction(folder, lambda f=folder: self.open_project(f))
        if self.recent_menu.isEmpty():
            self.recent_menu.addAction("(none)").setEnabled(False)

    def _default_models_dir(self) -> Path | None:
        from app.paths import default_models_dir
        from labeling.segmenters.catalog import models_dir

        return models_dir(self.settings.value("modelsDir") or None, default_models_dir())

    # ----- segmenter -----------------------------------------------------

    def load_segmenter(self, name: str) -> None:
        models_dir, loader = self.editor.models_dir, self.segmenter_loader
        self.segmenter_label.setText(f"Segmenter: loading {name}…")

        def done(segmenter: Segmenter) -> None:
            self.settings.setValue("segmenter", name)
            self.editor.set_segmenter(segmenter, name, models_dir)

        task = self.editor.run_job(lambda _progress: loader(name, models_dir), f"Loading segmenter {name}", done)
        task.signals.failed.connect(lambda _exc: self._segmenter_failed(name))

    def _segmenter_failed(self, name: str) -> None:
        if self.editor.segmenter is None and name != "builtin":
            self.load_segmenter("builtin")
        else:
            self._show_segmenter()

    def _fill_segmenter_menu(self) -> None:
        """Built-in plus every ``NAME.encoder.onnx`` in the models folder (checked when chosen, not here)."""
        from labeling.segmenters.catalog import ENCODER_SUFFIX

        menu = self.menus["segmenter"]
        menu.clear()
        group = QActionGroup(menu)
        folder = self.editor.models_dir
        names = sorted(p.name[:-len(ENCODER_SUFFIX)] for p in folder.glob("*" + ENCODER_SUFFIX)) \
            if folder is not None and folder.is_dir() else []
        for name in ["builtin", *names]:
            text = "Built-in (colour + depth GrabCut, no model file)" if name == "builtin" else f"SAM model {name}"
            action = menu.addAction(text, lambda n=name: self.load_segmenter(n))
            action.setCheckable(True)
            action.setChecked(name == self.editor.segmenter_name and self.editor.segmenter is not None)
            group.addAction(action)
        menu.addSeparator()
        where = menu.addAction(f"Models folder: {folder or 'none'}…", self._choose_models_dir)
        where.setToolTip("a folder with NAME.encoder.onnx and NAME.decoder.onnx pairs")

    def _choose_models_dir(self) -> None:
        folder = QFileDialog.getExistingDirectory(self, "Folder with NAME.encoder.onnx and NAME.decoder.onnx")
        if folder:
            self.settings.setValue("modelsDir", folder)
            self.editor.models_dir = Path(folder)

    def _show_segmenter(self) -> None:
        from labeling.segmenters.catalog import execution_provider

        segmenter = self.editor.segmenter
        if segmenter is None:
            self.segmenter_label.setText("Segmenter: none")
            return
        model = getattr(segmenter, "encoder_path", None)
        provider = execution_provider(segmenter).removeprefix(f"{segmenter.name} ")
        self.segmenter_label.setText(f"Segmenter: {segmenter.name} · {model.name if model else 'no model file'}"
                                     f" · {provider}")
        self.segmenter_label.setToolTip(f"model files: {model}, {segmenter.decoder_path}" if model
                                        else "the built-in segmenter needs no model file")

    # ----- classes -------------------------------------------------------

    def select_class_number(self, number: int) -> None:
        classes = self.editor.classes()
        if number <= len(classes):
            self.editor.select_class(classes[number - 1].name)

    def _fill_classes_menu(self) -> None:
        menu = self.menus["classes"]
        menu.clear()
        for number, info in enumerate(self.editor.classes(), start=1):
            action = menu.addAction(f"{info.name}", lambda n=number: self.select_class_number(n))
            action.setCheckable(True)
            action.setChecked(info.name == self.editor.class_name)
            if number <= 9:
                action.setShortcut(QKeySequence(str(number)))
                action.setShortcutContext(Qt.ShortcutContext.WidgetShortcut)  # the window's actions own the keys
        menu.addSeparator()
        for info in self.editor.classes():
            shown = menu.addAction(f"Show {info.name}", lambda n=info.name: self.toggle_class_visibility(n))
            shown.setCheckable(True)
            shown.setChecked(info.name not in self.classes_panel.hidden)
        menu.addSeparator()
        menu.addAction("Edit current class…", lambda: self.edit_class(self.editor.class_name))
        menu.addAction("Add class…", self.add_class)

    def toggle_class_visibility(self, name: str) -> None:
        self.classes_panel.set_hidden(name, name not in self.classes_panel.hidden)

    def edit_class(self, name: str | None) -> None:
        if self.editor.project is None or name is None:
            return
        dialog = ClassDialog(self.editor.project.class_info(name), self)
        if dialog.exec():
            values = dialog.values()
            try:
                info = self.editor.project.update_class(name, new_name=values["name"] or None, color=values["color"],
                                                        priority=values["priority"], motion=values["motion"])
            except BarnlabError as exc:
                show_error(self, exc)
                return
            if self.editor.class_name == name:
                self.editor.class_name = info.name
            self.classes_panel.hidden.discard(name)
            self._after_class_edit()

    def add_class(self) -> None:
        if self.editor.project is None:
            return
        dialog = ClassDialog(None, self)
        if dialog.exec():
            values = dialog.values()
            try:
                self.editor.project.add_class(values["name"], values["color"], values["priority"], values["motion"])
            except BarnlabError as exc:
                show_error(self, exc)
                return
            self._after_class_edit()

    def _after_class_edit(self) -> None:
        self._show_classes()
        self._show_project_runs()
        if self.editor.index is not None:
            self.editor.annotations_changed(self.editor.selected_id)

    # ----- tools and view -------------------------------------------------

    def set_tool(self, tool: str) -> None:
        self.actions_by_name[f"tool.{tool}"].setChecked(True)
        self.canvas.set_tool(tool)

    def _radius_changed(self, value: int) -> None:
        self.editor.radius = value
        self.canvas.set_radius(value)

    def _opacity_changed(self, value: int) -> None:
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

    def _about(self) -> None:
        from PySide6.QtWidgets import QMessageBox

        QMessageBox.about(self, "About barnlab", "barnlab: label cows and silage in RGB-D barn runs.\n"
                                                 "Press F1 for the keyboard shortcuts.")

    # ----- showing the editor's state ---------------------------------------

    def _show_project(self) -> None:
        project = self.editor.project
        self.stack.setCurrentIndex(1 if project is not None else 0)
        self.welcome.set_recent(self.recent_projects())
        self.setWindowTitle(f"barnlab — {project.folder}" if project else "barnlab")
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
        self.frame_label.setText(f"  {e.run.name}  ·  frame {e.index}  ({position} / {len(e.order)})  ·  "
                                 f"t = {ref.timestamp - e.run.frames[0].timestamp:.3f} s  ·  {state}  ·  "
                                 f"{len(e.order) - labeled} to do")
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
        self._show_choice()

    def _show_choice(self) -> None:
        proposal = self.editor.proposal
        offered = proposal is not None and proposal.choices > 1
        self.choice_label.setVisible(offered)
        if offered:
            keys = BY_NAME["edit.next_choice"].keys[0]
            self.choice_label.setText(f"mask {proposal.choice + 1} of {proposal.choices} ({keys}: next)")

    def _show_classes(self) -> None:
        e = self.editor
        counts = e.project.labeled_counts(e.run.name) if e.project and e.run else {}
        self.classes_panel.set_classes(e.classes(), e.class_name, counts)

    def _show_embeddings(self, done: int, total: int, rate: str) -> None:
        self.embedding_bar.setVisible(total > 0)
        self.embedding_bar.setMaximum(max(total, 1))
        self.embedding_bar.setValue(done)
        self.embedding_bar.setFormat(f"Embeddings %v/%m · {rate}" if rate and done < total else "Embeddings %v/%m")
        self.embedding_bar.setToolTip(f"{done} of {total} labeling frames of the run have a cached embedding")

    def _show_busy(self, text: str, done: int, total: int) -> None:
        working = total != 0
        for widget in (self.busy_label, self.busy_bar, self.cancel_button):
            widget.setVisible(working)
        if working:
            self.busy_label.setText(text)
            self.busy_bar.setRange(0, max(total, 0))  # (0, 0): a busy indicator until progress arrives
            self.busy_bar.setValue(done)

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
        self.position_label.setText(text)

    def _unhover(self) -> None:
        self.position_label.setText("")
        self.editor.hover(None)

    # ----- closing -------------------------------------------------------

    def closeEvent(self, event) -> None:
        """Cancel background work, wait for it, then close the project."""
        self.statusBar().showMessage("Stopping background work…")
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
