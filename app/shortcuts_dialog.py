"""Help -> Shortcuts: the action table (:data:`app.actions.ACTIONS`) with its keys, grouped."""

from __future__ import annotations

from PySide6.QtWidgets import QDialog, QDialogButtonBox, QHeaderView, QTreeWidget, QTreeWidgetItem, QVBoxLayout

from app.actions import ACTIONS, keys_text


class ShortcutsDialog(QDialog):
    def __init__(self, parent=None):
        super().__init__(parent)
        self.setWindowTitle("Keyboard shortcuts")
        self.resize(560, 640)
        self.table = QTreeWidget()
        self.table.setHeaderLabels(["Keys", "Action"])
        self.table.setRootIsDecorated(False)
        groups: dict[str, QTreeWidgetItem] = {}
        for shortcut in ACTIONS:
            if shortcut.group not in groups:
                groups[shortcut.group] = QTreeWidgetItem(self.table, [shortcut.group, ""])
                font = groups[shortcut.group].font(0)
                font.setBold(True)
                groups[shortcut.group].setFont(0, font)
                groups[shortcut.group].setFirstColumnSpanned(True)
            QTreeWidgetItem(groups[shortcut.group], [keys_text(shortcut), shortcut.text])
        self.table.expandAll()
        self.table.setRootIsDecorated(False)
        self.table.header().setSectionResizeMode(0, QHeaderView.ResizeMode.ResizeToContents)
        buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Close)
        buttons.rejected.connect(self.reject)
        layout = QVBoxLayout(self)
        layout.addWidget(self.table)
        layout.addWidget(buttons)
