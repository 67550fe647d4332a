"""Screenshot test: anna's window under Xvfb while greta works on the same project; saved as a test artifact."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import cv2
import numpy as np
import pytest

from app.frame_strip import CLAIM_COLOR
from tests.conftest import REPO


def test_screenshot_shows_the_frames_open_elsewhere_and_the_refused_save(artifacts):
    if not shutil.which("xvfb-run"):
        pytest.skip("needs xvfb-run: the dialog is a window of its own, only a screen grab shows it")
    out = artifacts / "team_window.png"
    out.unlink(missing_ok=True)
    command = ["xvfb-run", "-a", "-s", "-screen 0 1600x1000x24", sys.executable, "-m",
               "tests.support.team_screenshot", str(out), "1360", "820"]
    result = subprocess.run(command, cwd=REPO, env={**os.environ, "QT_QPA_PLATFORM": "xcb"}, capture_output=True,
                            text=True, timeout=180)
    assert result.returncode == 0, result.stderr[-2000:]
    image = cv2.imread(str(out), cv2.IMREAD_COLOR)[..., ::-1].astype(int)
    assert image.shape[0] >= 700 and image.shape[1] >= 1200 and image.std() > 20
    claim = np.array([int(CLAIM_COLOR[i:i + 2], 16) for i in (1, 3, 5)])
    hatched = np.abs(image - claim).sum(axis=2) < 30
    rows, columns = np.nonzero(hatched)
    assert hatched.sum() > 300  # the two frames greta has open, and the legend's swatch
    assert rows.min() > image.shape[0] * 0.8  # in the strip and legend below the frame
    assert columns.max() - columns.min() > 150  # frames 4 and 7 apart
    # the dialog's plain dark panel lies over the middle of the (textured) frame, below its message
    height, width = image.shape[:2]
    panel = image[int(height * 0.47):int(height * 0.50), int(width * 0.32):int(width * 0.52)]
    assert panel.std(axis=(0, 1)).max() < 3 and panel.mean() < 80
