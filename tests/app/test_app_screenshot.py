"""Screenshot test: the window under Xvfb (xcb) with a frame, masks and a proposal; saved as a test artifact."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import cv2
import numpy as np

from tests.conftest import REPO


def test_screenshot_shows_frame_masks_and_proposal(artifacts):
    out = artifacts / "labeling_window.png"
    out.unlink(missing_ok=True)
    command = [sys.executable, "-m", "tests.support.gui_screenshot", str(out), "1360", "820"]
    env = dict(os.environ)
    if shutil.which("xvfb-run"):
        command = ["xvfb-run", "-a", "-s", "-screen 0 1600x1000x24", *command]
        env["QT_QPA_PLATFORM"] = "xcb"
    else:  # no X server to start: Qt's offscreen platform renders the same widgets
        env["QT_QPA_PLATFORM"] = "offscreen"
    result = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    image = cv2.imread(str(out), cv2.IMREAD_COLOR)[..., ::-1]
    assert image.shape[0] >= 700 and image.shape[1] >= 1200
    assert image.std() > 20  # not blank
    colours = np.unique(image.reshape(-1, 3) // 8, axis=0)
    assert len(colours) > 500
    for class_colour in ((230, 25, 75), (60, 180, 75)):  # the cow and silage outlines are drawn
        distance = np.abs(image.astype(int) - class_colour).sum(axis=2)
        assert (distance < 40).sum() > 200, class_colour
