"""Helpers for the GUI tests: a window with a chosen segmenter, clicks and drags in image pixels."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from PySide6.QtCore import Qt

from app.main_window import MainWindow


@pytest.fixture(autouse=True)
def isolated_settings(tmp_path, monkeypatch):
    """Keep QSettings (recent projects, segmenter) and the claim ledger out of the user's real configuration."""
    from PySide6.QtCore import QSettings

    QSettings.setPath(QSettings.Format.NativeFormat, QSettings.Scope.UserScope, str(tmp_path / "settings"))
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "settings"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))


def make_window(qtbot, loader=None, **kwargs) -> MainWindow:
    window = MainWindow(segmenter_loader=loader, **kwargs) if loader else MainWindow(**kwargs)
    qtbot.addWidget(window)
    window.show()
    qtbot.waitExposed(window)
    window.activateWindow()
    qtbot.waitUntil(lambda: window.editor.segmenter is not None, timeout=10000)
    return window


def double_loader(segmenter):
    return lambda _name, _models_dir: segmenter


def key(qtbot, window, key, modifier=Qt.KeyboardModifier.NoModifier) -> None:
    qtbot.keyClick(window.canvas, key, modifier)


def click(qtbot, window, x: float, y: float, button=Qt.MouseButton.LeftButton,
          modifier=Qt.KeyboardModifier.NoModifier) -> None:
    """Click image pixel (x, y) on the canvas."""
    view_point = window.canvas.mapFromScene(x + 0.5, y + 0.5)
    qtbot.mouseClick(window.canvas.viewport(), button, modifier, view_point)


def settle(qtbot, editor) -> None:
    """Wait until pending proposals are computed and their results delivered."""
    qtbot.waitUntil(lambda: not editor.proposer.busy(), timeout=20000)
    qtbot.wait(30)


def drag(qtbot, window, start: tuple[float, float], end: tuple[float, float]) -> None:
    """Drag with the left button from image pixel ``start`` to ``end``."""
    a, b = window.canvas.mapFromScene(*start), window.canvas.mapFromScene(*end)
    qtbot.mousePress(window.canvas.viewport(), Qt.MouseButton.LeftButton, pos=a)
    qtbot.mouseMove(window.canvas.viewport(), b)
    qtbot.mouseRelease(window.canvas.viewport(), Qt.MouseButton.LeftButton, pos=b)


def interior_point(mask: np.ndarray) -> tuple[int, int]:
    """The pixel of ``mask`` farthest from its border, as (x, y)."""
    distance = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 5)
    y, x = np.unravel_index(np.argmax(distance), distance.shape)
    return int(x), int(y)
