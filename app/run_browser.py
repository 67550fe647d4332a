"""The run browser: every run with its frame count and labeled frames per class."""

from __future__ import annotations

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QColor
from PySide6.QtWidgets import QAbstractItemView, QHeaderView, QTreeWidget, QTreeWidgetItem

from labeling.project import Project


class RunBrowser(QTreeWidget):
    runChosen = Signal(str)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setRootIsDecorated(False)
        self.header().setStretchLastSection(False)  # the run name column takes the spare width
        self.setAlternatingRowColors(True)
        self.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setSelectionMode(QAbstractItemView.SelectionMode.SingleSelection)
        self.itemActivated.connect(lambda item, _col: self.runChosen.emit(item.text(0)))
        self.itemClicked.connect(lambda item, _col: self.runChosen.emit(item.text(0)))

    def refresh(self, project: Project | None, current: str | None) -> None:
        self.clear()
        if project is None:
            self.setHeaderLabels(["Run"])
            return
        classes = project.classes()
        self.setHeaderLabels(["Run", "Frames", *[c.name for c in classes]])
        for column, info in enumerate(classes, start=2):
            self.headerItem().setForeground(column, QColor(info.color))
        for info in project.runs():
            counts = project.labeled_counts(info.name)
            item = QTreeWidgetItem([info.name, str(info.labeling_count),
                                    *[str(counts.get(c.name, 0)) for c in classes]])
            item.setToolTip(0, f"{info.name}: {info.frame_count} frames ({info.labeling_count} for labeling), "
                               f"format {info.source_format}")
            for column in range(1, 2 + len(classes)):
                item.setTextAlignment(column, Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
            self.addTopLevelItem(item)
            if info.name == current:
                self.setCurrentItem(item)
        self.header().setSectionResizeMode(0, QHeaderView.ResizeMode.Stretch)
        for column in range(1, self.columnCount()):
            self.header().setSectionResizeMode(column, QHeaderView.ResizeMode.ResizeToContents)
