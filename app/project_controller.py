"""Opening, creating and filling projects from the window: Open, Open shared, New, Import run, the demo and the
recent list (which never holds a password)."""

from __future__ import annotations

import os
from pathlib import Path

from PySide6.QtGui import QAction
from PySide6.QtWidgets import QFileDialog, QMenu

from app.error_dialog import show_error
from labeling.errors import BarnlabError
from labeling.project import Project
from labeling.project_location import FRAMES_ROOT_ENV, is_url, public_url, server_label

RECENT_KEY, RECENT_MAX = "recentProjects", 8
FRAMES_ROOTS_KEY = "sharedFramesRoots"  # server host:port/db -> this computer's mount of its frames root


class ProjectController:
    """The Project menu's actions for ``window`` (its editor, settings, welcome page and status bar)."""

    def __init__(self, window):
        self.window = window
        self.recent_menu: QMenu | None = None

    @property
    def editor(self):
        return self.window.editor

    def open(self, folder: str | Path, frames_root: str | None = None) -> bool:
        """Open a project folder or a shared project's URL; False (after a dialog) when it fails.

        A shared project's frames root is ``frames_root``, else the one remembered for
        its server; it becomes this process's ``BARNLAB_FRAMES_ROOT``, so the workers
        that open the project again find the frames too.
        """
        try:
            if is_url(folder):
                self._use_frames_root(folder, frames_root)
            project = Project.open(folder, write=False)
            try:
                project.folder  # noqa: B018 (a shared project's frames root must be mounted: one clear message)
            except BarnlabError:
                project.close()
                raise
        except BarnlabError as exc:
            show_error(self.window, exc)
            return False
        self._remember(project.public_location)
        self.window.team.leave()
        self.editor.set_project(project)
        if project.readonly:
            self.window.statusBar().showMessage(f"{project.public_location} is read-only: you can look, but changes "
                                                "are not saved")
        return True

    def choose(self) -> None:
        folder = QFileDialog.getExistingDirectory(self.window, "Open project")
        if folder:
            self.open(folder)

    def choose_shared(self) -> None:
        from app.shared_project_dialog import SharedProjectDialog

        dialog = SharedProjectDialog(self.window, self.window.settings.value("lastSharedUrl", ""))
        while dialog.exec():
            try:
                url, frames_root = dialog.choice()
            except BarnlabError as exc:
                show_error(self.window, exc)
                continue
            self.window.settings.setValue("lastSharedUrl", public_url(url))
            self.open(url, frames_root)
            return

    def _use_frames_root(self, url: str, frames_root: str | None) -> None:
        roots = dict(self.window.settings.value(FRAMES_ROOTS_KEY, {}) or {})
        label = server_label(url)
        if frames_root:
            roots[label] = frames_root
            self.window.settings.setValue(FRAMES_ROOTS_KEY, roots)
        chosen = frames_root or roots.get(label)
        if chosen:
            os.environ[FRAMES_ROOT_ENV] = chosen

    def new(self) -> None:
        folder = QFileDialog.getExistingDirectory(self.window, "New project: choose an empty folder")
        if not folder:
            return
        try:
            project = Project.create(folder)
        except BarnlabError as exc:
            show_error(self.window, exc)
            return
        self._remember(project.public_location)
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
        folder = self.editor.project.location

        def job(progress):
            from labeling.sources import import_run

            with Project.open(folder) as project:
                return import_run(project, options.pop("source"), progress=progress, **options)

        self.editor.run_job(job, f"Importing {options['source'].name}", self._imported)

    def delete_run(self) -> None:
        """Delete the run on screen (its frames' files stay) after asking; a role that may not is told so."""
        from PySide6.QtWidgets import QMessageBox

        project, run = self.editor.project, self.editor.run
        if project is None or run is None:
            self.window.statusBar().showMessage("Open a run first", 5000)
            return
        answer = QMessageBox.question(self.window, "Delete run", f"Delete run {run.name!r} with its "
                                      f"{len(run.frames)} frames and their annotations from the project? "
                                      "The frames' files stay where they are.")
        if answer != QMessageBox.StandardButton.Yes:
            return
        try:
            project.delete_run(run.name)
        except BarnlabError as exc:
            show_error(self.window, exc)
            return
        self.editor.set_project(Project.open(project.location))
        self.window.statusBar().showMessage(f"Deleted run {run.name}", 8000)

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

    def _remember(self, folder: str) -> None:
        """Put ``folder`` (a folder, or a URL already without its password) first in the recent list."""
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
