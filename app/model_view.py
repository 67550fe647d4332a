"""Two reconstructions side by side in one pyvistaqt QtInteractor, with linked cameras.

Each side shows a :class:`reconstruction.preview.Preview`: the mesh (integrated
colour or class colours with a legend), the camera path as a line with recovered,
relocalised and lost frames marked, and the ground-truth path beside it. Clicking a point
of a camera path emits :attr:`ModelView.frameClicked` with that frame's index.
"""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import Signal
from PySide6.QtWidgets import QVBoxLayout, QWidget

from reconstruction.preview import Preview, camera_view, nearest_frame, overview_direction

PATH_COLOR, TRUTH_COLOR = "#ffd23f", "#3fa7ff"
MARK_COLORS = {"recovered": "#ff9f1c", "relocalised": "#c77dff", "lost": "#ff3b3b"}
BACKGROUND = "#1e2126"


class ModelView(QWidget):
    """``show_preview(side, preview, title)`` fills side 0 (left) or 1 (right); ``set_colors`` recolours a side."""

    frameClicked = Signal(int)

    def __init__(self, parent: QWidget | None = None):
        from pyvistaqt import QtInteractor

        super().__init__(parent)
        self.plotter = QtInteractor(self, shape=(1, 2), border=True, border_color="#8a93a3", border_width=3,
                                    auto_update=False)
        self.plotter.set_background(BACKGROUND)
        self.plotter.link_views()
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.plotter.interactor)
        self.previews: list[Preview | None] = [None, None]
        self._meshes: list[object | None] = [None, None]
        self.plotter.enable_point_picking(self._picked, left_clicking=True, show_message=False, show_point=False,
                                          use_picker=True, pickable_window=False)

    def show_preview(self, side: int, preview: Preview | None, title: str) -> None:
        """Draw ``preview`` (None clears the side) with ``title`` above it."""
        import pyvista as pv

        self.plotter.subplot(0, side)
        self.plotter.renderer.clear_actors()
        self.plotter.add_text(title, position="upper_left", font_size=10, color="white", name="title")
        self.previews[side] = preview
        self._meshes[side] = None
        if preview is None:
            self.plotter.render()
            return
        if len(preview.faces):
            mesh = pv.PolyData.from_regular_faces(preview.vertices, preview.faces)
            mesh.point_data["rgb"] = preview.colors
            self._meshes[side] = mesh
            self.plotter.add_mesh(mesh, scalars="rgb", rgb=True, name="mesh", pickable=False, show_scalar_bar=False)
        if len(preview.positions) > 1:
            self.plotter.add_mesh(pv.lines_from_points(preview.positions), color=PATH_COLOR, line_width=3,
                                  name="path", pickable=False)
        self.plotter.add_mesh(pv.PolyData(preview.positions), color=PATH_COLOR, point_size=7,
                              render_points_as_spheres=True, name="frames", pickable=True)
        for status, color in MARK_COLORS.items():
            marked = preview.marked(status)
            if len(marked):
                self.plotter.add_mesh(pv.PolyData(marked), color=color, point_size=13,
                                      render_points_as_spheres=True, name=status, pickable=False)
        if preview.groundtruth is not None and len(preview.groundtruth) > 1:
            self.plotter.add_mesh(pv.lines_from_points(preview.groundtruth), color=TRUTH_COLOR, line_width=2,
                                  name="truth", pickable=False)
        self._legend(side, None)
        self.plotter.render()

    def set_colors(self, side: int, colors: np.ndarray | None, legend: list[tuple[str, str]] | None) -> None:
        """Colour side ``side``'s mesh per vertex (None: back to the integrated colour) and show ``legend``."""
        mesh, preview = self._meshes[side], self.previews[side]
        if mesh is None or preview is None:
            return
        mesh.point_data["rgb"] = preview.colors if colors is None else colors
        self.plotter.subplot(0, side)
        self._legend(side, legend)
        self.plotter.render()

    def _legend(self, side: int, legend: list[tuple[str, str]] | None) -> None:
        entries = [["camera path", PATH_COLOR]] + [[f"{s} frames", c] for s, c in MARK_COLORS.items()
                                                    if len(self.previews[side].marked(s))]
        if self.previews[side].groundtruth is not None:
            entries.append(["ground truth", TRUTH_COLOR])
        entries += [[name, color] for name, color in legend or ()]
        self.plotter.add_legend(entries, bcolor=BACKGROUND, border=False, size=(0.3, 0.06 * len(entries)),
                                loc="lower left", name="legend", face="circle")

    def reset_camera(self) -> None:
        """Look at the whole model from behind and above the first camera."""
        for side, preview in enumerate(self.previews):
            if preview is not None and len(preview.positions):
                self.plotter.subplot(0, side)
                self.plotter.view_vector(*overview_direction(preview))
                self.plotter.reset_camera()
                self.plotter.camera.zoom(1.3)
                break
        self.plotter.render()

    def look_from(self, pose: np.ndarray) -> None:
        """Put the (linked) viewer camera at a recorded camera pose."""
        position, focal, up = camera_view(pose)
        self.plotter.subplot(0, 0)
        self.plotter.camera_position = [tuple(position), tuple(focal), tuple(up)]
        self.plotter.render()

    def _picked(self, point) -> None:
        if point is None:
            return
        frame = nearest_frame([p for p in self.previews if p is not None], point)
        if frame is not None:
            self.frameClicked.emit(frame)

    def close_view(self) -> None:
        self.plotter.close()

