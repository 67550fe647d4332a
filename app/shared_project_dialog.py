"""Project -> Open shared project: a PostgreSQL URL and this computer's mount of the project's frames root."""

from __future__ import annotations

from PySide6.QtWidgets import QDialog, QFileDialog, QFormLayout, QHBoxLayout, QLabel, QLineEdit, QPushButton

from app.dialog_buttons import ok_cancel
from labeling.errors import InputError
from labeling.project_location import is_url, public_url

PASSWORD_NOTE = ("The password comes from PGPASSWORD, ~/.pgpass or PGSERVICE (libpq's own sources); "
                 "barnlab never stores one.")


class SharedProjectDialog(QDialog):
    """Asks for the server URL and the frames root; :meth:`choice` checks them."""

    def __init__(self, parent=None, url: str = "", frames_root: str = ""):
        super().__init__(parent)
        self.setWindowTitle("Open shared project")
        self.url = QLineEdit(url)
        self.url.setPlaceholderText("postgresql://db.barn.example/herd?sslmode=require")
        self.url.setMinimumWidth(420)
        self.frames_root = QLineEdit(frames_root)
        self.frames_root.setPlaceholderText("/mnt/barn-frames (where this computer mounts the shared frames)")
        browse = QPushButton("Browse…")
        browse.clicked.connect(self._browse)
        root_row = QHBoxLayout()
        root_row.addWidget(self.frames_root)
        root_row.addWidget(browse)
        note = QLabel(PASSWORD_NOTE)
        note.setWordWrap(True)
        form = QFormLayout(self)
        form.addRow("Server URL", self.url)
        form.addRow("Frames root", root_row)
        form.addRow(note)
        form.addRow(ok_cancel(self, "Open"))

    def _browse(self) -> None:
        folder = QFileDialog.getExistingDirectory(self, "Frames root: your mount of the shared frames")
        if folder:
            self.frames_root.setText(folder)

    def choice(self) -> tuple[str, str | None]:
        """``(url, frames root or None)``; InputError where the URL is no PostgreSQL URL."""
        url = self.url.text().strip()
        if not is_url(url):
            raise InputError(public_url(url) or "(empty)", "is not a PostgreSQL URL; write "
                                                           "postgresql://HOST[:PORT]/DATABASE")
        return url, self.frames_root.text().strip() or None
