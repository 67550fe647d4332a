"""The app's look: Fusion with a dark palette, so masks and frames stand out."""

from __future__ import annotations

from PySide6.QtCore import QPointF, QRectF, Qt
from PySide6.QtGui import QColor, QPainter, QPalette, QPen
from PySide6.QtWidgets import QApplication, QProxyStyle, QStyle

STYLE_SHEET = """
QToolBar { spacing: 4px; padding: 3px; border: none; }
QToolButton { padding: 4px 8px; border-radius: 4px; }
QToolButton:checked { background: #3d6fb4; color: white; }
QToolButton:hover:!checked { background: #3a3d42; }
QDockWidget::title { padding: 6px; background: #2b2d31; }
QLabel#frameLabel { color: #b8bcc4; padding: 2px 4px; }
QStatusBar QLabel { padding: 0 6px; }
QProgressBar { border: 1px solid #4a4d52; border-radius: 3px; text-align: center; height: 16px; }
QProgressBar::chunk { background: #3d6fb4; border-radius: 2px; }
"""


CHECK_ELEMENTS = (QStyle.PrimitiveElement.PE_IndicatorCheckBox, QStyle.PrimitiveElement.PE_IndicatorItemViewItemCheck)


class DarkStyle(QProxyStyle):
    """Fusion, with check boxes that stand out on the dark palette (Fusion outlines them darker than the window)."""

    def drawPrimitive(self, element, option, painter, widget=None) -> None:
        if element not in CHECK_ELEMENTS:
            super().drawPrimitive(element, option, painter, widget)
            return
        state = option.state
        on, partial = bool(state & QStyle.StateFlag.State_On), bool(state & QStyle.StateFlag.State_NoChange)
        enabled = bool(state & QStyle.StateFlag.State_Enabled)
        side = min(option.rect.width(), option.rect.height(), 14) - 1
        box = QRectF(0, 0, side, side)
        box.moveCenter(QRectF(option.rect).center())
        painter.save()
        painter.setRenderHint(QPainter.RenderHint.Antialiasing)
        painter.setPen(QPen(QColor("#8db4ea" if on or partial else "#9aa0a8"), 1.2))
        painter.setBrush(QColor("#3d6fb4" if on or partial else "#1e1f22"))
        painter.setOpacity(1.0 if enabled else 0.45)
        painter.drawRoundedRect(box.adjusted(0.5, 0.5, -0.5, -0.5), 2.5, 2.5)
        painter.setPen(QPen(QColor("#ffffff"), 1.8, Qt.PenStyle.SolidLine, Qt.PenCapStyle.RoundCap,
                            Qt.PenJoinStyle.RoundJoin))
        x, y, s = box.left(), box.top(), box.width()
        if on:
            painter.drawPolyline([QPointF(x + 0.25 * s, y + 0.52 * s), QPointF(x + 0.43 * s, y + 0.7 * s),
                                  QPointF(x + 0.76 * s, y + 0.3 * s)])
        elif partial:
            painter.drawLine(QPointF(x + 0.28 * s, y + 0.5 * s), QPointF(x + 0.72 * s, y + 0.5 * s))
        painter.restore()


def apply_theme(app: QApplication) -> None:
    app.setStyle(DarkStyle("Fusion"))
    app.setPalette(dark_palette())
    app.setStyleSheet(STYLE_SHEET)


def dark_palette() -> QPalette:
    """The app's colours: dark greys, light text, a blue highlight."""
    palette = QPalette()
    colors = {
        QPalette.ColorRole.Window: "#25272b", QPalette.ColorRole.WindowText: "#e3e5e8",
        QPalette.ColorRole.Base: "#1e1f22", QPalette.ColorRole.AlternateBase: "#2a2c30",
        QPalette.ColorRole.ToolTipBase: "#2b2d31", QPalette.ColorRole.ToolTipText: "#e3e5e8",
        QPalette.ColorRole.Text: "#e3e5e8", QPalette.ColorRole.Button: "#2e3035",
        QPalette.ColorRole.ButtonText: "#e3e5e8", QPalette.ColorRole.BrightText: "#ff5555",
        QPalette.ColorRole.Highlight: "#3d6fb4", QPalette.ColorRole.HighlightedText: "#ffffff",
        QPalette.ColorRole.Link: "#6ea8fe", QPalette.ColorRole.PlaceholderText: "#80848c",
        # the 3D shades Fusion draws frames and the tab bar's base line with (white by default)
        QPalette.ColorRole.Light: "#4a4d52", QPalette.ColorRole.Midlight: "#3a3d42",
        QPalette.ColorRole.Mid: "#2e3035", QPalette.ColorRole.Dark: "#1a1b1e", QPalette.ColorRole.Shadow: "#111214",
    }
    for role, color in colors.items():
        palette.setColor(role, QColor(color))
    for role in (QPalette.ColorRole.WindowText, QPalette.ColorRole.Text, QPalette.ColorRole.ButtonText):
        palette.setColor(QPalette.ColorGroup.Disabled, role, QColor("#6b6f76"))
    return palette
