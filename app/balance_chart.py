"""A small grouped bar chart of a split's class balance: per role, the share of frames showing each class."""

from __future__ import annotations

from PySide6.QtCore import QPointF, QRectF, QSize, Qt
from PySide6.QtGui import QColor, QFont, QPainter, QPaintEvent, QPen
from PySide6.QtWidgets import QSizePolicy, QWidget

from app.painted_chart import PaintedChart
from app.split_timeline import ROLE_COLORS
from labeling.split_balance import BalanceRow


class BalanceChart(PaintedChart):
    """Bars for ``rows`` (one fold's train/val/buffer rows and the test row), one bar per class in its colour."""

    LEFT, BOTTOM, TOP, RIGHT = 44, 40, 26, 10

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.rows: list[BalanceRow] = []
        self.classes: list[tuple[str, str]] = []
        self.title = ""
        self.setMinimumSize(360, 190)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Preferred)

    def set_rows(self, rows: list[BalanceRow], classes: list[tuple[str, str]], title: str = "") -> None:
        """Show ``rows``; ``classes`` are ``(name, colour)`` in the project's order."""
        self.rows, self.classes, self.title = rows, classes, title
        self.update()

    def sizeHint(self) -> QSize:
        return QSize(480, 210)

    def paintEvent(self, event: QPaintEvent) -> None:
        painter, text, dim = self._start_paint()
        if not self.rows or not self.classes:
            painter.setPen(dim)
            painter.drawText(self.rect(), Qt.AlignmentFlag.AlignCenter, "No balance to show")
            return
        plot = self._plot_rect()
        small = QFont(self.font())
        small.setPointSizeF(self.font().pointSizeF() * 0.85)
        painter.setFont(small)
        painter.setPen(text)
        painter.drawText(QRectF(self.LEFT, 2, self.width(), self.TOP - 6), Qt.AlignmentFlag.AlignLeft, self.title)
        self._paint_legend(painter, text)
        for share in (0.0, 0.5, 1.0):
            y = plot.bottom() - plot.height() * share
            painter.setPen(QPen(dim, 1, Qt.PenStyle.SolidLine if share == 0 else Qt.PenStyle.DotLine))
            painter.drawLine(QPointF(plot.left(), y), QPointF(plot.right(), y))
            painter.drawText(QRectF(0, y - 8, self.LEFT - 6, 16),
                             Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter, f"{share:.0%}")
        group_width = plot.width() / len(self.rows)
        bar_width = min(28.0, group_width * 0.7 / len(self.classes))
        for g, row in enumerate(self.rows):
            center = plot.left() + group_width * (g + 0.5)
            left = center - bar_width * len(self.classes) / 2
            for c, (name, color) in enumerate(self.classes):
                height = plot.height() * row.fraction.get(name, 0.0)
                bar = QRectF(left + c * bar_width + 1, plot.bottom() - height, bar_width - 2, height)
                painter.fillRect(bar, QColor(color))
                if height == 0 and row.frames:
                    painter.setPen(QColor(color))
                    painter.drawText(QRectF(bar.left() - 4, plot.bottom() - 16, bar.width() + 8, 14),
                                     Qt.AlignmentFlag.AlignHCenter | Qt.AlignmentFlag.AlignBottom, "0")
                hover = QRectF(bar.left(), plot.top(), bar.width(), plot.height())
                self._bars.append((hover, f"{row.role}: {name} in {row.fraction.get(name, 0.0):.0%} of "
                                          f"{row.frames} frames, {row.pixels.get(name, 0):,} pixels"))
            painter.fillRect(QRectF(center - 20, plot.bottom() + 6, 40, 3), QColor(ROLE_COLORS[row.role]))
            painter.setPen(text)
            label = QRectF(center - group_width / 2, plot.bottom() + 10, group_width, self.BOTTOM - 10)
            painter.drawText(label, Qt.AlignmentFlag.AlignHCenter | Qt.AlignmentFlag.AlignTop,
                             f"{row.role}\n{row.frames} frames")
        painter.end()

    def _paint_legend(self, painter: QPainter, text: QColor) -> None:
        metrics = painter.fontMetrics()
        x = float(self.width() - self.RIGHT)
        for name, color in reversed(self.classes):
            x -= metrics.horizontalAdvance(name) + 4
            painter.setPen(text)
            painter.drawText(QRectF(x, 2, metrics.horizontalAdvance(name) + 4, self.TOP - 6),
                             Qt.AlignmentFlag.AlignLeft, name)
            x -= 15
            painter.fillRect(QRectF(x, 2 + (metrics.height() - 10) / 2, 10, 10), QColor(color))
            x -= 12
