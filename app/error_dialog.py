"""Errors in dialogs: user errors (BarnlabError) as a warning, anything unexpected with its traceback."""

from __future__ import annotations

import sys
import traceback

from PySide6.QtWidgets import QApplication, QMessageBox, QWidget

from labeling.errors import BarnlabError, Cancelled


def show_error(parent: QWidget | None, exc: BaseException, title: str = "barnlab") -> None:
    """Show ``exc`` in a message box (nothing for a cancellation); the app keeps running."""
    if isinstance(exc, Cancelled):
        return
    if isinstance(exc, (BarnlabError, OSError)):
        QMessageBox.warning(parent, title, str(exc))
        return
    box = QMessageBox(QMessageBox.Icon.Critical, title, f"Unexpected error: {type(exc).__name__}: {exc}",
                      QMessageBox.StandardButton.Ok, parent)
    box.setDetailedText("".join(traceback.format_exception(exc)))
    box.exec()


def install_excepthook() -> None:
    """Show uncaught exceptions (e.g. in slots) in a dialog instead of printing a traceback."""

    def hook(exc_type, exc, tb):
        if issubclass(exc_type, KeyboardInterrupt):
            sys.__excepthook__(exc_type, exc, tb)
            return
        show_error(QApplication.activeWindow(), exc.with_traceback(tb))

    sys.excepthook = hook
