"""The classes panel: pick the current class, show or hide classes, edit them; the current frame's masks."""

from __future__ import annotations

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QColor, QIcon, QPixmap
from PySide6.QtWidgets import (QColorDialog, QComboBox, QDialog, QFormLayout, QHBoxLayout,
                               QLabel, QLineEdit, QListWidget, QListWidgetItem, QPushButton, QSpinBox,
                               QVBoxLayout, QWidget)

from app.dialog_buttons import ok_cancel
from labeling.project import Annotation, ClassInfo
from labeling.project_classes import MOTIONS


def swatch(color: str, size: int = 14) -> QIcon:
    """A square of the class colour, shown unchanged in selected rows too (no highlight tint)."""
    pixmap = QPixmap(size, size)
    pixmap.fill(QColor(color))
    icon = QIcon(pixmap)
    icon.addPixmap(pixmap, QIcon.Mode.Selected)
    return icon


class ClassDialog(QDialog):
    """Edit (or create) a class: name, colour, priority (higher wins where masks overlap), motion."""

    def __init__(self, info: ClassInfo | None, parent=None):
        super().__init__(parent)
        self.setWindowTitle("Class settings" if info else "New class")
        self.setMinimumWidth(340)
        self.color = info.color if info else "#4363d8"
        self.name = QLineEdit(info.name if info else "")
        self.color_button = QPushButton()
        self.color_button.clicked.connect(self._pick_color)
        self.priority = QSpinBox()
        self.priority.setRange(0, 99)
        self.priority.setValue(info.priority if info else 1)
        self.priority.setToolTip("Where masks of two classes overlap, the higher priority wins")
        self.motion = QComboBox()
        self.motion.addItems(MOTIONS)
        self.motion.setCurrentText(info.motion if info else "moving")
        self.motion.setToolTip("moving classes are masked out of reconstructions; static ones are warped "
                               "by depth when propagating")
        form = QFormLayout(self)
        form.addRow("&Name", self.name)
        form.addRow("&Colour", self.color_button)
        form.addRow("&Priority", self.priority)
        form.addRow("&Motion", self.motion)
        form.addRow(ok_cancel(self))
        self._show_color()

    def _pick_color(self) -> None:
        color = QColorDialog.getColor(QColor(self.color), self, "Class colour")
        if color.isValid():
            self.color = color.name()
            self._show_color()

    def _show_color(self) -> None:
        self.color_button.setIcon(swatch(self.color))
        self.color_button.setText(self.color)

    def values(self) -> dict:
        return {"name": self.name.text().strip(), "color": self.color, "priority": self.priority.value(),
                "motion": self.motion.currentText()}


class ClassesPanel(QWidget):
    classChosen = Signal(str)
    visibilityChanged = Signal()
    editRequested = Signal(str)
    addRequested = Signal()
    annotationChosen = Signal(object)  # annotation id or None

    def __init__(self, parent=None):
        super().__init__(parent)
        self.hidden: set[str] = set()
        self.classes = QListWidget()
        self.classes.setToolTip("Digit keys pick a class; the checkbox shows or hides it; double-click to edit")
        self.classes.currentItemChanged.connect(self._current_changed)
        self.classes.itemChanged.connect(self._item_changed)
        self.classes.itemDoubleClicked.connect(
            lambda item: self.editRequested.emit(item.data(Qt.ItemDataRole.UserRole)))
        edit = QPushButton("Edit…")
        edit.clicked.connect(self._edit_current)
        add = QPushButton("Add…")
        add.clicked.connect(self.addRequested.emit)
        self.masks = QListWidget()
        self.masks.setToolTip("Masks on this frame; brush and eraser edit the selected one, Del deletes it")
        self.masks.currentItemChanged.connect(self._mask_changed)
        for view in (self.classes, self.masks):
            view.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
            view.setTextElideMode(Qt.TextElideMode.ElideRight)
        buttons = QHBoxLayout()
        buttons.addWidget(edit)
        buttons.addWidget(add)
        buttons.addStretch()
        layout = QVBoxLayout(self)
        layout.setContentsMargins(6, 6, 6, 6)
        layout.addWidget(self.classes, 2)
        layout.addLayout(buttons)
        layout.addWidget(QLabel("Masks on this frame"))
        layout.addWidget(self.masks, 3)
        self._filling = False

    def set_classes(self, classes: list[ClassInfo], current: str | None, counts: dict[str, int]) -> None:
        self._filling = True
        self.classes.clear()
        for number, info in enumerate(classes, start=1):
            key = f"{number}  " if number <= 9 else "    "
            item = QListWidgetItem(swatch(info.color), f"{key}{info.name}   ·  {counts.get(info.name, 0)} frames")
            item.setData(Qt.ItemDataRole.UserRole, info.name)
            item.setFlags(item.flags() | Qt.ItemFlag.ItemIsUserCheckable)
            item.setCheckState(Qt.CheckState.Unchecked if info.name in self.hidden else Qt.CheckState.Checked)
            item.setToolTip(f"{info.name}: priority {info.priority}, {info.motion}")
            self.classes.addItem(item)
            if info.name == current:
                self.classes.setCurrentItem(item)
        self._filling = False

    def set_annotations(self, annotations: list[Annotation], colors: dict[str, str], selected: int | None) -> None:
        self._filling = True
        self.masks.clear()
        for annotation in reversed(annotations):  # topmost first
            item = QListWidgetItem(swatch(colors.get(annotation.class_name, "#888888")),
                                   f"{annotation.class_name} #{annotation.id}  ·  {annotation.area} px  ·  "
                                   f"{annotation.source}")
            item.setData(Qt.ItemDataRole.UserRole, annotation.id)
            self.masks.addItem(item)
            if annotation.id == selected:
                self.masks.setCurrentItem(item)
        self._filling = False

    def set_hidden(self, name: str, hidden: bool) -> None:
        """Show or hide class ``name`` (its checkbox follows)."""
        for row in range(self.classes.count()):
            item = self.classes.item(row)
            if item.data(Qt.ItemDataRole.UserRole) == name:
                item.setCheckState(Qt.CheckState.Unchecked if hidden else Qt.CheckState.Checked)

    def _current_changed(self, item, _previous) -> None:
        if item is not None and not self._filling:
            self.classChosen.emit(item.data(Qt.ItemDataRole.UserRole))

    def _item_changed(self, item) -> None:
        if self._filling:
            return
        name = item.data(Qt.ItemDataRole.UserRole)
        if item.checkState() == Qt.CheckState.Checked:
            self.hidden.discard(name)
        else:
            self.hidden.add(name)
        self.visibilityChanged.emit()

    def _edit_current(self) -> None:
        item = self.classes.currentItem()
        if item is not None:
            self.editRequested.emit(item.data(Qt.ItemDataRole.UserRole))

    def _mask_changed(self, item, _previous) -> None:
        if not self._filling:
            self.annotationChosen.emit(None if item is None else item.data(Qt.ItemDataRole.UserRole))
