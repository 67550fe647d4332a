"""pytest-qt tests of the 3D tab, and its screenshot; they need an OpenGL context, so they run under Xvfb.

``tests/test_reconstruction_panel.py`` runs this file with ``xvfb-run -a`` and
QT_QPA_PLATFORM=xcb (VTK cannot render on Qt's offscreen platform). Run as
``python -m tests.support.reconstruction_gui OUT.png`` (under Xvfb too) for the README
screenshot: more frames and 1 cm voxels.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QSettings
from PySide6.QtWidgets import QApplication

from tests.support.demo_subset import demo_subset_project

TEST_FRAMES = list(range(0, 36, 3))  # cows eat in front of the camera in these frames
SCREENSHOT = "reconstruction_side_by_side.png"
PROFILE_SCREENSHOT = "volume_profile_chart.png"


def open_window(folder: Path, settings_dir: str):
    """The main window on the project in ``folder``, showing the 3D tab."""
    from app.main_window import MainWindow

    QSettings.setPath(QSettings.Format.NativeFormat, QSettings.Scope.UserScope, settings_dir)
    window = MainWindow(segmenter_name="builtin")
    window.resize(1500, 760)
    window.show()
    window.open_project(folder)
    window.tabs.setCurrentWidget(window.reconstruction_panel)
    return window


def reconstruct_from_panel(panel, voxel_cm: float, wait) -> None:
    """Choose the settings, press Reconstruct and wait until both models are on screen."""
    wait(lambda: not panel.busy())
    panel.voxel_box.setValue(voxel_cm)
    wait(lambda: not panel.busy())
    panel.reconstruct_button.click()
    wait(lambda: panel.current is not None and not panel.busy())


def save_view(panel, path: Path) -> np.ndarray:
    """Screenshot of the side-by-side 3D view (both models), saved as PNG."""
    import cv2

    image = panel.view.plotter.screenshot(return_img=True)
    cv2.imwrite(str(path), image[..., ::-1])
    return image


@pytest.fixture
def demo_project(tmp_path):
    project, _ = demo_subset_project(tmp_path / "demo", TEST_FRAMES, labeled=tuple(range(len(TEST_FRAMES))))
    project.close()
    return tmp_path / "demo"


def test_panel_reconstructs_shows_side_by_side_and_navigates(qtbot, tmp_path, demo_project):
    window = open_window(demo_project, str(tmp_path / "settings"))
    qtbot.addWidget(window)
    panel = window.reconstruction_panel
    wait = lambda condition: qtbot.waitUntil(condition, timeout=120000)  # noqa: E731
    wait(lambda: panel.view is not None)
    reconstruct_from_panel(panel, 2.0, wait)
    masked, unmasked = panel.current.previews
    assert masked.mask_sources and not unmasked.mask_sources
    assert len(masked.vertices) > 1000 and len(unmasked.vertices) > len(masked.vertices)
    assert panel.view.previews == [masked, unmasked]
    assert "m³" in panel.volume_label.text() and panel.height_map.pixmap() is not None
    profile = panel.profile_chart.profile
    assert panel.profile_chart.isVisible() and profile.total_m3 == pytest.approx(panel.current.volume.volume_m3,
                                                                                  rel=1e-6)
    mesh = Path(masked.folder).relative_to(demo_project) / "mesh.ply"  # a short run: shown whole
    assert f"full mesh: {len(masked.faces) / 1e6:.3g} M triangles, {mesh}" in panel.status.text()

    panel.colour_box.setCurrentText("classes")
    artifacts = Path(os.environ.get("BARNLAB_ARTIFACTS", tmp_path))
    save_view(panel, artifacts / SCREENSHOT)
    panel.profile_chart.grab().save(str(artifacts / PROFILE_SCREENSHOT))

    panel.view.frameClicked.emit(6)  # what a click on the camera path's 7th point emits
    assert window.editor.index == 6 and window.tabs.currentIndex() == 0
    show_in_3d = next(a for a in window.menu("frame").actions() if a.text() == "Show in 3D")
    show_in_3d.trigger()
    assert window.tabs.currentWidget() is panel
    position = np.array(panel.view.plotter.camera_position[0])
    assert np.allclose(position, masked.pose_of(6)[:3, 3], atol=1e-6)

    panel.masking_box.setCurrentIndex(1)  # other settings: nothing cached yet
    wait(lambda: not panel.busy())
    assert "not reconstructed" in panel.status.text()
    panel.masking_box.setCurrentIndex(0)  # back: reopened from the cache without reconstructing
    wait(lambda: not panel.busy() and "masked:" in panel.status.text())


def test_cancel_stops_the_reconstruction_and_writes_nothing(qtbot, tmp_path, demo_project):
    window = open_window(demo_project, str(tmp_path / "settings"))
    qtbot.addWidget(window)
    panel = window.reconstruction_panel
    qtbot.waitUntil(lambda: not panel.busy(), timeout=60000)
    panel.reconstruct_button.click()
    qtbot.waitUntil(lambda: panel.progress.maximum() > 1, timeout=60000)
    panel.cancel_button.click()
    qtbot.waitUntil(lambda: not panel.busy(), timeout=60000)
    assert panel.current is None
    cache = demo_project / "cache" / "reconstructions"
    assert not cache.exists() or not any(p.name[0] != "." for p in cache.rglob("status.json"))


def main(out: str) -> int:
    """Render the README screenshot: the demo's first 60 frames (every third), 1 cm voxels."""
    app = QApplication.instance() or QApplication(sys.argv[:1])
    from app.theme import apply_theme

    apply_theme(app)
    frames = list(range(0, 60, 3))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "barn-demo"
        project, _ = demo_subset_project(folder, frames, labeled=tuple(range(0, len(frames), 2)))
        project.close()
        window = open_window(folder, tmp)

        def wait(condition, timeout: float = 600.0):
            import time

            end = time.monotonic() + timeout
            while not condition():
                if time.monotonic() > end:
                    raise TimeoutError("the panel did not finish")
                app.processEvents()
                time.sleep(0.02)

        panel = window.reconstruction_panel
        wait(lambda: panel.view is not None)
        reconstruct_from_panel(panel, 1.0, wait)
        panel.colour_box.setCurrentText("images")
        for _ in range(20):
            app.processEvents()
        window.grab().save(out)
        panel.colour_box.setCurrentText("classes")
        save_view(panel, Path(out).with_name(Path(out).stem + "-classes.png"))
        window.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
