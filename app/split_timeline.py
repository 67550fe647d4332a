"""A picture of one fold of a split: each run as a horizontal bar, its annotated frames coloured by role."""

from __future__ import annotations

from dataclasses import dataclass

from PySide6.QtCore import QPoint, QRectF, QSize, Qt
from PySide6.QtGui import QColor, QFont, QPainter, QPaintEvent
from PySide6.QtWidgets import QSizePolicy, QToolTip, QWidget

ROLE_COLORS = {"train": "#3d7dd8", "val": "#f0a030", "buffer": "#8a8f98", "test": "#a66cc9"}
ROLE_TEXT = {"train": "train", "val": "validation", "buffer": "buffer (left out)", "test": "test"}
GAP_COLOR = "#34373c"  # frames without annotations: in no split


@dataclass(frozen=True)
class RunTrack:
    """One run's bar: ``spans`` are ``(first_frame, last_frame, role)`` as SplitResult.timeline gives them."""

    name: str
    frame_count: int
    spans: list[tuple[int, int, str]]


class SplitTimeline(QWidget):
    """Per-run bars over frame index 0..frame_count, coloured by role; hovering names the frame and role."""

    LABEL_WIDTH, BAR_HEIGHT, ROW_HEIGHT, TOP, MARGIN = 150, 20, 44, 34, 12

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.tracks: list[RunTrack] = []
        self.counts: dict[str, int] = {}
        self.setMouseTracking(True)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Preferred)

    def set_tracks(self, tracks: list[RunTrack], counts: dict[str, int] | None = None) -> None:
        """Show ``tracks``; ``counts`` (frames per role in this fold) goes into the legend."""
        self.tracks = tracks
        self.counts = counts or {}
        self.updateGeometry()
        self.update()

    def sizeHint(self) -> QSize:
        return QSize(640, self.TOP + self.ROW_HEIGHT * max(1, len(self.tracks)) + 8)

    def minimumSizeHint(self) -> QSize:
        return QSize(360, self.sizeHint().height())

    # ----- geometry --------------------------------------------------------

    def _bar_rect(self, row: int) -> QRectF:
        left = self.LABEL_WIDTH
        top = self.TOP + row * self.ROW_HEIGHT
        return QRectF(left, top, max(1.0, self.width() - left - self.MARGIN), self.BAR_HEIGHT)

    def _x(self, bar: QRectF, frame_count: int, frame: float) -> float:
        return bar.left() + bar.width() * frame / max(1, frame_count)

    def frame_point(self, run: str, frame: int) -> QPoint:
        """The widget pixel at the middle of ``frame``'s slot in ``run``'s bar."""
        row = next(i for i, t in enumerate(self.tracks) if t.name == run)
        bar, count = self._bar_rect(row), self.tracks[row].frame_count
        x = (self._x(bar, count, frame) + self._x(bar, count, frame + 1)) / 2
        return QPoint(int(x), int(bar.center().y()))

    def _frame_at(self, pos: QPoint) -> tuple[RunTrack, int, str | None] | None:
        for row, track in enumerate(self.tracks):
            bar = self._bar_rect(row)
            if bar.top() <= pos.y() <= bar.bottom() and bar.left() <= pos.x() < bar.right():
                frame = int((pos.x() - bar.left()) / bar.width() * track.frame_count)
                role = next((r for first, last, r in track.spans if first <= frame <= last), None)
                return track, frame, role
        return None

    # ----- painting --------------------------------------------------------

    def paintEvent(self, event: QPaintEvent) -> None:
        painter = QPainter(self)
        painter.setRenderHint(QPainter.RenderHint.Antialiasing, False)
        text_color = self.palette().windowText().color()
        dim = QColor(text_color)
        dim.setAlpha(150)
        if not self.tracks:
            painter.setPen(dim)
            painter.drawText(self.rect(), Qt.AlignmentFlag.AlignCenter, "No split selected")
            return
        self._paint_legend(painter, text_color)
        small = QFont(self.font())
        small.setPointSizeF(self.font().pointSizeF() * 0.85)
        for row, track in enumerate(self.tracks):
            bar = self._bar_rect(row)
            painter.setPen(text_color)
            painter.setFont(self.font())
            label = QRectF(4, bar.top() - 4, self.LABEL_WIDTH - 12, bar.height() + 8)
            name = painter.fontMetrics().elidedText(track.name, Qt.TextElideMode.ElideMiddle, int(label.width()))
            painter.drawText(label, Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter, name)
            painter.fillRect(bar, QColor(GAP_COLOR))
            for first, last, role in track.spans:
                x0 = self._x(bar, track.frame_count, first)
                x1 = max(self._x(bar, track.frame_count, last + 1), x0 + 1)
                painter.fillRect(QRectF(x0, bar.top(), x1 - x0, bar.height()), QColor(ROLE_COLORS[role]))
            painter.setFont(small)
            painter.setPen(dim)
            below = QRectF(bar.left(), bar.bottom() + 1, bar.width(), self.ROW_HEIGHT - self.BAR_HEIGHT - 4)
            painter.drawText(below, Qt.AlignmentFlag.AlignLeft | Qt.AlignmentFlag.AlignTop, "frame 0")
            painter.drawText(below, Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignTop,
                             f"{track.frame_count - 1}")
        painter.end()

    def _paint_legend(self, painter: QPainter, text_color: QColor) -> None:
        x = float(self.LABEL_WIDTH)
        metrics = painter.fontMetrics()
        entries = [(ROLE_COLORS[r], ROLE_TEXT[r] + (f"  {self.counts[r]}" if r in self.counts else ""))
                   for r in ROLE_COLORS] + [(GAP_COLOR, "not annotated")]
        for color, text in entries:
            painter.fillRect(QRectF(x, 9, 12, 12), QColor(color))
            painter.setPen(text_color)
            painter.drawText(QRectF(x + 17, 4, metrics.horizontalAdvance(text) + 4, 22),
                             Qt.AlignmentFlag.AlignVCenter, text)
            x += 17 + metrics.horizontalAdvance(text) + 20

    def mouseMoveEvent(self, event) -> None:
        found = self._frame_at(event.position().toPoint())
        if found is None:
            QToolTip.hideText()
            return
        track, frame, role = found
        text = f"{track.name} · frame {frame} · {ROLE_TEXT[role] if role else 'not annotated'}"
        QToolTip.showText(event.globalPosition().toPoint(), text, self)
