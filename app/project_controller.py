"""Opening, creating and filling projects from the window: Open, New, Import run, the demo and the recent list."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtGui import QAction
from PySide6.QtWidgets import QFileDialog, QMenu

from app.error_dialog import show_error
from labeling.errors import BarnlabError
from labeling.project import Project

RECENT_KEY, RECENT_MAX = "recentProjects", 8


class ProjectController:
    """The Project menu's actions for ``window`` (its editor, settings, welcome page and status bar)."""

    def __init__(self, window):
        self.window = window
        self.recent_menu: QMenu | None = None

    @property
    def editor(self):
        return self.window.editor

    def open(self, folder: str | Path) -> bool:
        try:
            project = Project.open(folder, write=False)
        except BarnlabError as exc:
            show_error(self.window, exc)
            return False
        self._remember(project.folder)
        self.window.team.leave()
        self.editor.set_project(project)
        if project.readonly:
            self.window.statusBar().showMessage(f"{project.folder} is read-only: you can look, but changes are not "
                                                "saved")
        return True

    def choose(self) -> None:
        folder = QFileDialog.getExistingDirectory(self.window, "Open project")
        if folder:
            self.open(folder)

    def new(self) -> None:
        folder = QFileDialog.getExistingDirectory(self.window, "New project: choose an empty folder")
        if not folder:
            return
        try:
            project = Project.create(folder)
        except BarnlabError as exc:
            show_error(self.window, exc)
            return
        self._remember(project.folder)
        self.window.team.leave()
        self.editor.set_project(project)

    def import_run(self) -> None:
        from app.import_dialog import ImportDialog

        if self.editor.project is None:
            self.window.statusBar().showMessage("Open or create a project first", 5000)
            return
        dialog = ImportDialog(self.window)
        while dialog.exec():
            try:
                options = dialog.options()
                break
            except BarnlabError as exc:
                show_error(self.window, exc)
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
        self.window.statusBar().showMessage(f"Imported run {info.name}: {info.frame_count} frames", 8000)

    def open_demo(self) -> None:
        from app.paths import default_demo_dir
        from labeling.project import DB_NAME

        folder = default_demo_dir()
        if (folder / DB_NAME).is_file():
            self.open(folder)
            return

        def job(progress):
            from labeling.demo import create_demo_project

            create_demo_project(folder, progress=progress).close()
            return folder

        self.editor.run_job(job, "Creating the demo project", self.open)

    def recent(self) -> list[str]:
        value = self.window.settings.value(RECENT_KEY, [])
        return [value] if isinstance(value, str) else list(value or [])

    def _remember(self, folder: Path) -> None:
        recent = [str(folder)] + [p for p in self.recent() if p != str(folder)]
        self.window.settings.setValue(RECENT_KEY, recent[:RECENT_MAX])
        self.window.welcome.set_recent(self.recent())

    def add_recent_menu(self, menu: QMenu, before: QAction) -> None:
        """Put Open recent into ``menu`` before ``before``, filled each time it opens."""
        self.recent_menu = QMenu("Open &recent", self.window)
        menu.insertMenu(before, self.recent_menu)
        self.recent_menu.aboutToShow.connect(self._fill_recent)

    def _fill_recent(self) -> None:
        self.recent_menu.clear()
        for folder in self.recent():
            self.recent_menu.addAction(folder, lambda f=folder: self.open(f))
        if self.recent_menu.isEmpty():
            self.recent_menu.addAction("(none)").setEnabled(False)
