"""A small bar chart of the silage volume per metre along the alley (a :class:`VolumeProfile`)."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPointF, QRectF, QSize, Qt
from PySide6.QtGui import QBrush, QColor, QFont, QPainter, QPaintEvent, QPen
from PySide6.QtWidgets import QSizePolicy, QWidget

from app.painted_chart import PaintedChart
from reconstruction.volume_profile import VolumeProfile

COLOURS = {"observed": "#6aa84f", "partly observed": "#b6d7a8"}


def ticks(low: float, high: float, count: int) -> list[float]:
    """About ``count`` round tick values (1, 2 or 5 times a power of ten) between ``low`` and ``high``."""
    from matplotlib.ticker import MaxNLocator

    values = MaxNLocator(nbins=count, steps=[1, 2, 5, 10]).tick_values(low, high)
    return [float(v) for v in values if low - 1e-9 <= v <= high + 1e-9]


class ProfileChart(PaintedChart):
    """Bars of m³ per metre against position along the alley; unobserved bins hatched grey, hover for numbers."""

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.profile: VolumeProfile | None = None
        self.setMinimumSize(240, 160)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Fixed)

    def set_profile(self, profile: VolumeProfile | None) -> None:
        self.profile = profile
        self.update()

    def sizeHint(self) -> QSize:
        return QSize(290, 160)

    def paintEvent(self, event: QPaintEvent) -> None:
        painter, text, dim = self._start_paint()
        small = QFont(self.font())
        small.setPointSizeF(self.font().pointSizeF() * 0.8)
        painter.setFont(small)
        profile = self.profile
        if profile is None or not len(profile.starts):
            painter.setPen(dim)
            painter.drawText(self.rect(), Qt.AlignmentFlag.AlignCenter, "No profile to show")
            return
        plot = self._plot_rect()
        x0, x1 = float(profile.starts[0]), float(profile.starts[-1] + profile.bin_width)
        per_metre = np.nan_to_num(profile.per_metre)
        top = max(float(per_metre.max(initial=0.0)), 1e-3) * 1.1
        to_x = lambda x: plot.left() + (x - x0) / (x1 - x0) * plot.width()  # noqa: E731
        to_y = lambda y: plot.bottom() - y / top * plot.height()  # noqa: E731
        self._axes(painter, plot, x0, x1, top, to_x, to_y, text, dim)
        for start, value, share, status in zip(profile.starts, per_metre, profile.observed, profile.statuses()):
            left, right = to_x(start), to_x(start + profile.bin_width)
            if status == "unobserved":
                bar = QRectF(left, plot.top(), right - left, plot.height())
                painter.fillRect(bar, QBrush(dim, Qt.BrushStyle.BDiagPattern))
                tip = f"{start:.2f}–{start + profile.bin_width:.2f} m: not observed"
            else:
                bar = QRectF(left, to_y(value), max(right - left - 1, 1.0), plot.bottom() - to_y(value))
                painter.fillRect(bar, QColor(COLOURS[status]))
                tip = (f"{start:.2f}–{start + profile.bin_width:.2f} m: {value:.3f} m³/m "
                       f"({share:.0%} observed)")
            self._bars.append((QRectF(left, plot.top(), right - left, plot.height()), tip))
        painter.end()

    def _axes(self, painter: QPainter, plot: QRectF, x0: float, x1: float, top: float, to_x, to_y,
              text: QColor, dim: QColor) -> None:
        for y in ticks(0.0, top, 3):
            painter.setPen(QPen(dim, 1, Qt.PenStyle.SolidLine if y == 0 else Qt.PenStyle.DotLine))
            painter.drawLine(QPointF(plot.left(), to_y(y)), QPointF(plot.right(), to_y(y)))
            painter.setPen(text)
            painter.drawText(QRectF(0, to_y(y) - 8, self.LEFT - 4, 16),
                             Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter, f"{y:.2f}")
        for x in ticks(x0, x1, 5):
            painter.setPen(QPen(dim, 1))
            painter.drawLine(QPointF(to_x(x), plot.bottom()), QPointF(to_x(x), plot.bottom() + 3))
            painter.setPen(text)
            painter.drawText(QRectF(to_x(x) - 20, plot.bottom() + 3, 40, 14), Qt.AlignmentFlag.AlignHCenter,
                             f"{x:g}")
        painter.drawText(QRectF(0, self.height() - 14, self.width(), 14), Qt.AlignmentFlag.AlignHCenter,
                         "metres along the alley from the first camera")
        painter.drawText(QRectF(0, 0, self.width(), self.TOP), Qt.AlignmentFlag.AlignLeft, "m³ per metre")
