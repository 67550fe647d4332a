"""The GUI and the CLI store the same thing for the same user action (both call :mod:`labeling.actions`)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import Qt

from app.cli import main
from labeling.demo.demo_run import exact_masks
from labeling.project import Project
from labeling.segmenters.evaluation import box_of
from tests.support.app_gui import isolated_settings  # noqa: F401 (autouse fixture)
from tests.support.app_gui import drag, key, make_window, settle
from tests.support.demo_subset import demo_subset_template


@pytest.fixture(scope="module")
def demo_template(tmp_path_factory) -> Path:
    return demo_subset_template(tmp_path_factory.mktemp("demo") / "project", [0, 8])


def stored_rows(folder: Path) -> tuple[list[tuple], dict[int, str]]:
    """Every annotation of the project without its id and times, and the frame statuses."""
    with Project.open(folder, write=False) as project:
        rows = [(a.run, a.frame_index, a.class_name, a.rle, a.area, a.source, a.prompts)
                for a in project.annotations()]
        return rows, project.frame_statuses("demo")


def test_a_box_accepted_in_the_window_is_stored_like_barnlab_label(qtbot, demo_template, tmp_path):
    gui, cli = (Path(shutil.copytree(demo_template, tmp_path / name)) for name in ("gui", "cli"))
    with Project.open(gui, write=False) as project:
        truth = max(exact_masks(project.run("demo"), 0)["cow"], key=np.count_nonzero)
    x0, y0, x1, y1 = box_of(truth)

    window = make_window(qtbot)  # the real built-in segmenter, as `barnlab label` loads it
    assert window.open_project(gui)
    window.editor.select_class("cow")
    key(qtbot, window, Qt.Key.Key_R)
    drag(qtbot, window, (x0, y0), (x1, y1))
    settle(qtbot, window.editor)
    key(qtbot, window, Qt.Key.Key_Return)
    window.close()
    [(*_, prompts)], _ = gui_rows = stored_rows(gui)

    box = ",".join(repr(v) for v in prompts["box"])
    assert main(["label", str(cli), "--run", "demo", "--frame", "0", "--class", "cow", "--box", box]) == 0
    cli_rows = stored_rows(cli)
    assert cli_rows == gui_rows
    [(*_, source, prompts)], statuses = cli_rows
    assert source == "prompt" and prompts["segmenter"] == "builtin" and {"score", "choices"} <= prompts.keys()
    assert statuses[0] == "in_progress"  # both start the frame, not only the GUI
