"""Render the labeling window of one annotator while a second one works on the same project, and save a PNG.

Anna's window shows frame 4, which greta has open and has saved masks on: the strip hatches greta's frames,
the frame label says "in progress: greta", the status bar gives each one's progress, and anna's stale save
is refused with the dialog naming greta. Run as ``python -m tests.support.team_screenshot OUT.png`` under
``xvfb-run -a`` with QT_QPA_PLATFORM=xcb (the screen is grabbed, so the dialog is in the picture).
"""

from __future__ import annotations

import sys
import time

from PySide6.QtWidgets import QApplication

from labeling.demo.demo_run import exact_masks
from labeling.project import Project
from labeling.project_team import EditConflict
from tests.support.demo_subset import demo_subset_project
from tests.support.gui_screenshot import FRAMES, screenshot_session, wait


def settle(app: QApplication, seconds: float = 0.4) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        app.processEvents()
        time.sleep(0.02)


def main(out: str, width: int = 1360, height: int = 820) -> int:
    from app.conflict_dialog import conflict_box
    from app.main_window import MainWindow

    with screenshot_session() as (app, folder):
        project, _ = demo_subset_project(folder, FRAMES, labeled=())
        project.user = "anna"
        run = project.run("demo")
        for index in (0, 1, 2):
            for name, found in exact_masks(run, index).items():
                for mask in found:
                    project.add_annotation("demo", index, name, mask, "prompt")
            project.set_frame_status("demo", index, "done")
        project.close()

        window = MainWindow()
        window.resize(width, height)
        window.move(0, 0)
        window.show()
        wait(app, lambda: window.editor.segmenter is not None)
        window.open_project(folder)
        window.team.set_user("anna")
        window.editor.go_to(3)
        settle(app)
        greta = Project.open(folder)  # the second annotator, as another process would
        greta.user = "greta"
        for index in (4, 7):
            greta.claim_frame("demo", index)
        greta.add_annotation("demo", 4, "silage", exact_masks(run, 4)["silage"][0], "prompt")
        window.editor.go_to(4)
        settle(app)
        for mask in exact_masks(run, 4)["cow"][1:]:  # greta goes on while anna looks at the frame
            greta.add_annotation("demo", 4, "cow", mask, "prompt")
        try:  # anna saves on frame 4 before her window looked again: refused
            window.editor.project.add_annotation("demo", 4, "cow", exact_masks(run, 4)["cow"][0], "manual")
            raise AssertionError("the stale save was not refused")
        except EditConflict as conflict:
            box, _reload = conflict_box(window, conflict)
        wait(app, lambda: window.team.others == {4: "greta", 7: "greta"} and len(window.editor.annotations) > 1)
        box.show()
        settle(app, 0.8)
        geometry = window.frameGeometry()
        app.primaryScreen().grabWindow(0, geometry.x(), geometry.y(), geometry.width(), geometry.height()).save(out)
        box.close()
        greta.close()
        window.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], *map(int, sys.argv[2:4])))
