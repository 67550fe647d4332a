"""The Classes menu (choose, show or hide, edit, add) and the class dialogs it and the classes panel open."""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtGui import QKeySequence
from PySide6.QtWidgets import QMenu

from app.classes_panel import ClassDialog
from app.error_dialog import show_error
from labeling.errors import BarnlabError


class ClassMenu:
    """Fills ``menu`` from the open project's classes each time it opens; edits go through ``window.editor``."""

    def __init__(self, menu: QMenu, window):
        self.menu, self.window = menu, window
        menu.aboutToShow.connect(self.fill)

    @property
    def editor(self):
        return self.window.editor

    def select_number(self, number: int) -> None:
        classes = self.editor.classes()
        if number <= len(classes):
            self.editor.select_class(classes[number - 1].name)

    def fill(self) -> None:
        menu, panel = self.menu, self.window.classes_panel
        menu.clear()
        for number, info in enumerate(self.editor.classes(), start=1):
            action = menu.addAction(f"{info.name}", lambda n=number: self.select_number(n))
            action.setCheckable(True)
            action.setChecked(info.name == self.editor.class_name)
            if number <= 9:
                action.setShortcut(QKeySequence(str(number)))
                action.setShortcutContext(Qt.ShortcutContext.WidgetShortcut)  # the window's actions own the keys
        menu.addSeparator()
        for info in self.editor.classes():
            shown = menu.addAction(f"Show {info.name}", lambda n=info.name: panel.set_hidden(n, n not in panel.hidden))
            shown.setCheckable(True)
            shown.setChecked(info.name not in panel.hidden)
        menu.addSeparator()
        menu.addAction("Edit current class…", lambda: self.edit(self.editor.class_name))
        menu.addAction("Add class…", self.add)

    def edit(self, name: str | None) -> None:
        if self.editor.project is None or name is None:
            return
        dialog = ClassDialog(self.editor.project.class_info(name), self.window)
        if dialog.exec():
            values = dialog.values()
            try:
                info = self.editor.project.update_class(name, new_name=values["name"] or None, color=values["color"],
                                                        priority=values["priority"], motion=values["motion"])
            except BarnlabError as exc:
                show_error(self.window, exc)
                return
            if self.editor.class_name == name:
                self.editor.class_name = info.name
            self.window.classes_panel.hidden.discard(name)
            self.window.classes_edited()

    def add(self) -> None:
        if self.editor.project is None:
            return
        dialog = ClassDialog(None, self.window)
        if dialog.exec():
            values = dialog.values()
            try:
                self.editor.project.add_class(values["name"], values["color"], values["priority"], values["motion"])
            except BarnlabError as exc:
                show_error(self.window, exc)
                return
            self.window.classes_edited()
