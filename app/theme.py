"""The app's look: Fusion with a dark palette, so masks and frames stand out."""

from __future__ import annotations

from PySide6.QtGui import QColor, QPalette
from PySide6.QtWidgets import QApplication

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


def apply_theme(app: QApplication) -> None:
    app.setStyle("Fusion")
    palette = QPalette()
    colors = {
        QPalette.ColorRole.Window: "#25272b", QPalette.ColorRole.WindowText: "#e3e5e8",
        QPalette.ColorRole.Base: "#1e1f22", QPalette.ColorRole.AlternateBase: "#2a2c30",
        QPalette.ColorRole.ToolTipBase: "#2b2d31", QPalette.ColorRole.ToolTipText: "#e3e5e8",
        QPalette.ColorRole.Text: "#e3e5e8", QPalette.ColorRole.Button: "#2e3035",
        QPalette.ColorRole.ButtonText: "#e3e5e8", QPalette.ColorRole.BrightText: "#ff5555",
        QPalette.ColorRole.Highlight: "#3d6fb4", QPalette.ColorRole.HighlightedText: "#ffffff",
        QPalette.ColorRole.Link: "#6ea8fe", QPalette.ColorRole.PlaceholderText: "#80848c",
    }
    for role, color in colors.items():
        palette.setColor(role, QColor(color))
    for role in (QPalette.ColorRole.WindowText, QPalette.ColorRole.Text, QPalette.ColorRole.ButtonText):
        palette.setColor(QPalette.ColorGroup.Disabled, role, QColor("#6b6f76"))
    app.setPalette(palette)
    app.setStyleSheet(STYLE_SHEET)
