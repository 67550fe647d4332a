"""The 3D tab under Xvfb (VTK needs OpenGL): reconstruct from the panel, then check its side-by-side screenshot."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from tests.conftest import REPO
from tests.support.reconstruction_gui import PROFILE_SCREENSHOT, SCREENSHOT


def test_panel_under_xvfb_and_side_by_side_screenshot(artifacts):
    if shutil.which("xvfb-run") is None:
        if os.environ.get("CI") == "true":
            pytest.fail("xvfb-run is needed for the 3D panel tests under CI=true")
        pytest.skip("xvfb-run is not installed")
    import cv2

    shot = artifacts / SCREENSHOT
    shot.unlink(missing_ok=True)
    (artifacts / PROFILE_SCREENSHOT).unlink(missing_ok=True)
    env = {**os.environ, "QT_QPA_PLATFORM": "xcb", "BARNLAB_ARTIFACTS": str(artifacts)}
    command = ["xvfb-run", "-a", "-s", "-screen 0 1600x1000x24", sys.executable, "-m", "pytest", "-q", "-x",
               "-p", "no:cacheprovider", "-o", "faulthandler_timeout=100", "tests/support/reconstruction_gui.py"]
    result = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    image = cv2.imread(str(shot))[..., ::-1]
    assert image.std() > 20
    assert len(np.unique(image.reshape(-1, 3) // 8, axis=0)) > 200
    background = image[0, image.shape[1] // 2 - 2]  # the gap between the two views
    for half in (image[:, : image.shape[1] // 2], image[:, image.shape[1] // 2:]):
        drawn = np.abs(half.astype(int) - background).sum(axis=2) > 40
        assert drawn.mean() > 0.1  # a model fills a good part of each side
    reds = []  # the class colouring paints cows red (the demo's cow colour), shaded by the lighting
    for half in (image[:, : image.shape[1] // 2], image[:, image.shape[1] // 2:]):
        r, g, b = (half[..., k].astype(int) for k in range(3))
        reds.append(((r > 120) & (r > 2 * g) & (r > 1.5 * b)).mean())
    assert reds[1] > 0.008 and reds[0] < reds[1] / 10  # cows in the unmasked model only
    chart = cv2.imread(str(artifacts / PROFILE_SCREENSHOT))[..., ::-1].astype(int)
    bars = (np.abs(chart - [0x6a, 0xa8, 0x4f]).sum(axis=2) < 30).mean()  # the profile's observed bins
    assert 0.1 < bars < 0.8
