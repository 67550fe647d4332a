"""The start page shown while no project is open: new, open, open shared, demo, recent projects."""

from __future__ import annotations

from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import QHBoxLayout, QLabel, QListWidget, QPushButton, QVBoxLayout, QWidget


class WelcomePage(QWidget):
    newRequested = Signal()
    openRequested = Signal()
    sharedRequested = Signal()
    demoRequested = Signal()
    recentChosen = Signal(str)

    def __init__(self, parent=None):
        super().__init__(parent)
        title = QLabel("barnlab")
        title.setObjectName("welcomeTitle")
        subtitle = QLabel("Label cows and silage in RGB-D barn runs.")
        buttons = QHBoxLayout()
        for text, signal in (("New project…  (Ctrl+N)", self.newRequested),
                             ("Open project…  (Ctrl+O)", self.openRequested),
                             ("Open shared project…", self.sharedRequested),
                             ("Open demo project", self.demoRequested)):
            button = QPushButton(text)
            button.setMinimumHeight(36)
            button.clicked.connect(signal.emit)
            buttons.addWidget(button)
        self.recent = QListWidget()
        self.recent.setMaximumWidth(640)
        self.recent.itemActivated.connect(lambda item: self.recentChosen.emit(item.text()))
        column = QVBoxLayout()
        column.addStretch()
        column.addWidget(title)
        column.addWidget(subtitle)
        column.addSpacing(16)
        column.addLayout(buttons)
        column.addSpacing(16)
        column.addWidget(QLabel("Recent projects (double-click or Enter to open)"))
        column.addWidget(self.recent)
        column.addWidget(QLabel("F1 lists every keyboard shortcut."))
        column.addStretch()
        outer = QHBoxLayout(self)
        outer.addStretch()
        outer.addLayout(column)
        outer.addStretch()
        title.setStyleSheet("font-size: 28pt; font-weight: 600;")
        subtitle.setAlignment(Qt.AlignmentFlag.AlignLeft)

    def set_recent(self, folders: list[str]) -> None:
        self.recent.clear()
        self.recent.addItems(folders)
