"""The common part of the small QPainter charts: plot area inside margins, text colours, tooltips on hover."""

from __future__ import annotations

from PySide6.QtCore import QRectF
from PySide6.QtGui import QColor, QPainter
from PySide6.QtWidgets import QToolTip, QWidget


class PaintedChart(QWidget):
    """A chart whose ``paintEvent`` starts with :meth:`_start_paint` and fills ``self._bars`` with
    ``(QRectF, tooltip text)`` pairs; the text of the one under the mouse pointer shows."""

    LEFT, BOTTOM, TOP, RIGHT = 40, 30, 16, 8  # margins around the plot area

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self._bars: list[tuple[QRectF, str]] = []
        self.setMouseTracking(True)

    def _plot_rect(self) -> QRectF:
        return QRectF(self.LEFT, self.TOP, self.width() - self.LEFT - self.RIGHT,
                      self.height() - self.TOP - self.BOTTOM)

    def _start_paint(self) -> tuple[QPainter, QColor, QColor]:
        """A painter on the widget, the text colour and a dimmed one; the tooltips are cleared."""
        text = self.palette().windowText().color()
        dim = QColor(text)
        dim.setAlpha(140)
        self._bars = []
        return QPainter(self), text, dim

    def mouseMoveEvent(self, event) -> None:
        pos = event.position()
        text = next((t for rect, t in self._bars if rect.contains(pos)), None)
        if text is None:
            QToolTip.hideText()
        else:
            QToolTip.showText(event.globalPosition().toPoint(), text, self)
