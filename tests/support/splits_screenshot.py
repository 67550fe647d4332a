"""Render the splits panel (dark theme) on a labeled four-run project with a 5-fold split and save a PNG.

Run as ``python -m tests.support.splits_screenshot OUT.png [WIDTH HEIGHT]``; the screenshot test does so and
``assets/screenshots/splits.png`` is made the same way.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
from PySide6.QtWidgets import QApplication

RUNS = {"2026-03-14_morning": 240, "2026-03-14_noon": 180, "2026-03-15_morning": 200, "2026-03-16_evening": 150}


def main(out: str, width: int = 1100, height: int = 640) -> int:
    from app.splits_panel import SplitsPanel
    from app.theme import apply_theme
    from labeling import masks
    from labeling.splits import SplitPlan, plan_split, save_split
    from tests.support.labeled_project import make_project

    app = QApplication.instance() or QApplication(sys.argv[:1])
    apply_theme(app)
    with tempfile.TemporaryDirectory() as tmp:
        project = make_project(Path(tmp) / "barn", RUNS, seed=3, labeled=0.35, images=False)
        project.add_class("calf", "#ffe119", 3)
        calf = np.zeros((48, 64), bool)
        calf[10:20, 10:25] = True
        frames = project.labeled_frames("2026-03-14_morning")[:20]
        project.add_annotations([("2026-03-14_morning", i, "calf", masks.encode(calf), "manual", {})
                                 for i in frames])
        plan = SplitPlan(folds=5, buffer_frames=6, test_runs=("2026-03-16_evening",), seed=3)
        save_split(project, "barn-5fold", plan_split(project, plan))
        panel = SplitsPanel()
        panel.resize(width, height)
        panel.set_project(project)
        panel.folds.setCurrentIndex(1)
        panel.show()
        for _ in range(10):
            app.processEvents()
        panel.grab().save(out)
        panel.close()
        project.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], *map(int, sys.argv[2:4])))
