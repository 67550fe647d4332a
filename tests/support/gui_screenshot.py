"""Render the labeling window on a few demo frames (masks, a proposal, prompts) and save a PNG.

Run as ``python -m tests.support.gui_screenshot OUT.png [WIDTH HEIGHT]``, e.g. under ``xvfb-run -a`` with
QT_QPA_PLATFORM=xcb; the screenshot test does so.
"""

from __future__ import annotations

import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from PySide6.QtCore import QSettings
from PySide6.QtWidgets import QApplication

from labeling.demo.demo_run import exact_masks
from tests.support.demo_subset import demo_subset_project

FRAMES = [0, 8, 16, 24, 32, 40, 48, 56, 64, 72, 80, 88]


def wait(app: QApplication, condition, timeout: float = 30.0) -> None:
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            raise TimeoutError("the window did not reach the expected state")
        app.processEvents()
        time.sleep(0.01)


@contextmanager
def screenshot_session() -> Iterator[tuple[QApplication, Path]]:
    """The themed app, with its settings and a project folder (not made yet) in a temporary folder."""
    from app.theme import apply_theme

    app = QApplication.instance() or QApplication(sys.argv[:1])
    apply_theme(app)
    with tempfile.TemporaryDirectory() as tmp:
        QSettings.setPath(QSettings.Format.NativeFormat, QSettings.Scope.UserScope, tmp)
        yield app, Path(tmp) / "barn-2026-03-14"


def main(out: str, width: int = 1360, height: int = 820) -> int:
    from app.main_window import MainWindow

    with screenshot_session() as (app, folder):
        project, _ = demo_subset_project(folder, FRAMES, labeled=(0, 1, 2))
        project.set_frame_status("demo", 0, "done")
        project.set_frame_status("demo", 1, "done")
        project.set_frame_status("demo", 5, "skipped")
        run = project.run("demo")
        target = 3
        masks = exact_masks(run, target)
        for mask in masks["silage"]:
            project.add_annotation("demo", target, "silage", mask, "prompt")
        cows = sorted(masks["cow"], key=lambda m: -m.sum())
        for mask in cows[1:]:
            project.add_annotation("demo", target, "cow", mask, "prompt")
        project.close()

        window = MainWindow()
        window.resize(width, height)
        window.show()
        wait(app, lambda: window.editor.segmenter is not None)
        window.open_project(folder)
        window.editor.go_to(target)
        window.editor.select_class("cow")
        ys, xs = cows[0].nonzero()
        window.editor.add_point(float(xs.mean()), float(ys.mean()), True)
        window.editor.set_box(float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1))
        wait(app, lambda: window.editor.proposal is not None and not window.editor.proposer.busy())
        wait(app, lambda: not window.editor.embedder.busy())
        window._hover(float(xs.mean()) - 30, float(ys.mean()))
        for _ in range(20):
            app.processEvents()
            time.sleep(0.02)
        window.grab().save(out)
        window.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], *map(int, sys.argv[2:4])))
