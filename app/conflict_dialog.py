"""The dialog of a refused save: who changed the frame first, and a Reload button."""

from __future__ import annotations

from typing import Callable

from PySide6.QtWidgets import QMessageBox, QPushButton, QWidget

from labeling.project_team import EditConflict


def conflict_box(parent: QWidget | None, conflict: EditConflict) -> tuple[QMessageBox, QPushButton]:
    """The message box naming who saved the frame first, and its Reload button."""
    box = QMessageBox(QMessageBox.Icon.Warning, "Frame changed by someone else", str(conflict),
                      QMessageBox.StandardButton.NoButton, parent)
    reload_button = box.addButton("Reload", QMessageBox.ButtonRole.AcceptRole)
    box.addButton("Not now", QMessageBox.ButtonRole.RejectRole)
    box.setDefaultButton(reload_button)
    return box, reload_button


def show_conflict(parent: QWidget | None, conflict: EditConflict, reload: Callable[[EditConflict], None]) -> None:
    """Show the refused save; Reload reads the frame again (the unsaved proposal stays to be accepted again)."""
    box, reload_button = conflict_box(parent, conflict)
    box.exec()
    if box.clickedButton() is reload_button:
        reload(conflict)
