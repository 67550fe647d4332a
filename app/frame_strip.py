"""The frame strip: one cell per labeling frame, coloured by its state, hatched where someone else has it open;
click or drag to seek."""

from __future__ import annotations

from PySide6.QtCore import QRectF, QSize, Qt, Signal
from PySide6.QtGui import QBrush, QColor, QPainter, QPen
from PySide6.QtWidgets import QHBoxLayout, QLabel, QSizePolicy, QWidget

from labeling.claims import in_progress

STATE_COLORS = {
    "todo": "#3a3d42",
    "labeled": "#4a90d9",
    "in_progress": "#e0a030",
    "done": "#43a047",
    "skipped": "#8e8e8e",
}
STATE_TEXT = {"todo": "unlabeled", "labeled": "labeled", "in_progress": "in progress", "done": "done",
              "skipped": "skipped"}
CLAIM_COLOR = "#c77dff"  # frames open in another annotator's window


class FrameStrip(QWidget):
    frameChosen = Signal(int)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.order: list[int] = []
        self.states: dict[int, str] = {}
        self.claims: dict[int, str] = {}  # frame index -> who else has it open
        self.current: int | None = None
        self.setMinimumHeight(30)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Fixed)
        self.setMouseTracking(True)
        self.setCursor(Qt.CursorShape.PointingHandCursor)

    def sizeHint(self) -> QSize:
        return QSize(600, 30)

    def set_frames(self, order: list[int], states: dict[int, str]) -> None:
        self.order, self.states = order, states
        self.update()

    def set_claims(self, claims: dict[int, str]) -> None:
        self.claims = claims
        self.update()

    def set_current(self, index: int | None) -> None:
        self.current = index
        self.update()

    def _position_at(self, x: float) -> int | None:
        if not self.order:
            return None
        return max(0, min(len(self.order) - 1, int(x / max(self.width(), 1) * len(self.order))))

    def paintEvent(self, _event) -> None:
        painter = QPainter(self)
        painter.fillRect(self.rect(), QColor("#1e1f22"))
        n = len(self.order)
        if not n:
            return
        cell = self.width() / n
        gap = 1.0 if cell >= 4 else 0.0
        for position, index in enumerate(self.order):
            color = QColor(STATE_COLORS[self.states.get(index, "todo")])
            painter.fillRect(QRectF(position * cell, 4, max(cell - gap, 1.0), self.height() - 8), color)
            if index in self.claims:
                painter.fillRect(QRectF(position * cell, 4, max(cell - gap, 1.0), self.height() - 8),
                                 QBrush(QColor(CLAIM_COLOR), Qt.BrushStyle.BDiagPattern))
                painter.fillRect(QRectF(position * cell, 4, max(cell - gap, 1.0), 4), QColor(CLAIM_COLOR))
        if self.current in self.order:
            position = self.order.index(self.current)
            painter.setPen(QPen(QColor("#ffffff"), 2))
            painter.drawRect(QRectF(position * cell, 1, max(cell, 3.0), self.height() - 2))

    def mousePressEvent(self, event) -> None:
        self._choose(event.position().x())

    def mouseMoveEvent(self, event) -> None:
        position = self._position_at(event.position().x())
        if position is not None:
            index = self.order[position]
            claim = f", {in_progress(self.claims[index])}" if index in self.claims else ""
            self.setToolTip(f"frame {index}: {STATE_TEXT[self.states.get(index, 'todo')]}{claim}")
        if event.buttons() & Qt.MouseButton.LeftButton:
            self._choose(event.position().x())

    def _choose(self, x: float) -> None:
        position = self._position_at(x)
        if position is not None and self.order[position] != self.current:
            self.frameChosen.emit(self.order[position])


class StateLegend(QWidget):
    """A key to the strip's colours."""

    def __init__(self, parent=None):
        super().__init__(parent)
        layout = QHBoxLayout(self)
        layout.setContentsMargins(0, 0, 6, 0)
        for color, label in [*((STATE_COLORS[s], STATE_TEXT[s]) for s in STATE_COLORS),
                             (CLAIM_COLOR, "open elsewhere")]:
            swatch = QLabel()
            swatch.setFixedSize(10, 10)
            swatch.setStyleSheet(f"background: {color}; border: 1px solid #5a5d62;")
            layout.addWidget(swatch)
            text = QLabel(label)
            text.setStyleSheet("color: #9a9ea6;")
            layout.addWidget(text)
            layout.addSpacing(6)
