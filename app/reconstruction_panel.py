"""The 3D preview tab: reconstruct a run masked and unmasked, show both side by side, and the silage volume.

:func:`install` adds the panel to the main window as a "3D" tab and a
"Show in 3D" action to the Frame menu. Reconstructions run in the background
(cancellable) and land in the project's cache, so reopening the same settings
is instant. The 3D view is created the first time the tab is shown, because
VTK needs an OpenGL context (no offscreen Qt).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from PySide6.QtCore import QEvent, Qt, Signal
from PySide6.QtGui import QPixmap, QTransform
from PySide6.QtWidgets import (QComboBox, QDoubleSpinBox, QFormLayout, QHBoxLayout, QLabel, QProgressBar,
                               QPushButton, QVBoxLayout, QWidget)

from app.canvas import to_qimage
from app.profile_chart import ProfileChart
from app.workers import Task, TaskRunner
from labeling.errors import BarnlabError, Cancelled
from reconstruction.choices import CAMERA_PATHS, ODOMETRY_METHODS

if TYPE_CHECKING:
    from reconstruction.comparison import Comparison

MASKINGS = {  # label: (mask sources, policy for frames without annotations)
    "cow annotations (nearest labeled frame between)": ("annotations", "nearest"),
    "cow annotations (labeled frames only)": ("annotations", "skip"),
    "residual against the model (no labels)": ("residual", "skip"),
    "cow annotations + residual": ("annotations,residual", "nearest"),
}
COLOURINGS = ("images", "classes")


@dataclass
class Settings:
    run: str
    masking: str
    method: str
    voxel: float
    path: str = next(iter(CAMERA_PATHS))

    def config(self):
        from reconstruction.tracker import TrackerConfig

        return TrackerConfig(method=self.method, voxel_size=self.voxel, track_min_weight=CAMERA_PATHS[self.path])


def load_or_reconstruct(folder: Path, settings: Settings, build: bool, progress) -> Comparison | None:
    """The worker's job: open the project on this thread and compare (with ``build``, reconstruct) its run."""
    from labeling.project import Project
    from reconstruction.comparison import masked_vs_unmasked

    sources, missing = MASKINGS[settings.masking]
    with Project.open(folder) as project:
        return masked_vs_unmasked(project, settings.run, settings.config(), sources, missing, build=build,
                                  progress=progress)


class ReconstructionPanel(QWidget):
    """Settings, Reconstruct/Cancel with progress, the side-by-side 3D view, colouring and silage volume."""

    frameClicked = Signal(str, int)  # run, frame index
    shown = Signal()  # a result is on screen

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.folder: Path | None = None
        self.view = None  # ModelView, created on first show
        self._creating_view = False
        self.current: Comparison | None = None
        self.current_settings: Settings | None = None
        self.task: Task | None = None
        self.jobs = TaskRunner(1, self)
        self.run_box, self.masking_box, self.method_box, self.path_box = (QComboBox() for _ in range(4))
        self.masking_box.addItems(list(MASKINGS))
        self.method_box.addItems(list(ODOMETRY_METHODS))
        self.path_box.addItems(list(CAMERA_PATHS))
        self.path_box.setToolTip("Along an alley the model's young edge is left out of tracking, which holds the "
                                 "heading over a long pass; a hand-held camera needs all the surface")
        self.voxel_box = QDoubleSpinBox()
        self.voxel_box.setRange(0.5, 5.0)
        self.voxel_box.setSingleStep(0.5)
        self.voxel_box.setValue(1.0)
        self.voxel_box.setSuffix(" cm")
        self.colour_box = QComboBox()
        self.colour_box.addItems(list(COLOURINGS))
        self.reconstruct_button = QPushButton("Reconstruct")
        self.cancel_button = QPushButton("Cancel")
        self.progress = QProgressBar()
        self.status = QLabel("Open a project with an RGB-D run, then press Reconstruct.")
        self.status.setWordWrap(True)
        self.volume_label = QLabel()
        self.volume_label.setWordWrap(True)
        self.profile_label = QLabel()
        self.profile_label.setWordWrap(True)
        self.profile_chart = ProfileChart()
        self.height_caption = QLabel()
        self.height_map = QLabel()
        self.height_map.setAlignment(Qt.AlignmentFlag.AlignCenter)
        self.placeholder = QLabel("The masked (left) and unmasked (right) models appear here.")
        self.placeholder.setAlignment(Qt.AlignmentFlag.AlignCenter)
        self._layout()
        self.cancel_button.setEnabled(False)
        self.progress.hide()
        self.reconstruct_button.clicked.connect(lambda: self.start(build=True))
        self.cancel_button.clicked.connect(self.cancel)
        for box in (self.run_box, self.masking_box, self.method_box, self.path_box):
            box.currentIndexChanged.connect(lambda _i: self.start(build=False))
        self.voxel_box.valueChanged.connect(lambda _v: self.start(build=False))
        self.colour_box.currentIndexChanged.connect(lambda _i: self._colour())

    def _layout(self) -> None:
        form = QFormLayout()
        form.addRow("Run", self.run_box)
        form.addRow("Masks", self.masking_box)
        form.addRow("Method", self.method_box)
        form.addRow("Camera", self.path_box)
        form.addRow("Voxel", self.voxel_box)
        form.addRow("Colour by", self.colour_box)
        buttons = QHBoxLayout()
        buttons.addWidget(self.reconstruct_button)
        buttons.addWidget(self.cancel_button)
        side = QVBoxLayout()
        side.addLayout(form)
        side.addLayout(buttons)
        side.addWidget(self.progress)
        side.addWidget(self.status)
        heading = QLabel("Silage volume")
        heading.setStyleSheet("font-weight: bold; padding-top: 8px;")
        side.addWidget(heading)
        side.addWidget(self.volume_label)
        side.addWidget(self.profile_label)
        side.addWidget(self.profile_chart)
        side.addWidget(self.height_caption)
        side.addWidget(self.height_map)
        side.addStretch(1)
        controls = QWidget()
        controls.setLayout(side)
        controls.setFixedWidth(300)
        self.body = QHBoxLayout(self)
        self.body.setContentsMargins(4, 4, 4, 4)
        self.body.addWidget(controls)
        self.body.addWidget(self.placeholder, 1)

    # ----- project and settings --------------------------------------------

    def set_project(self, project) -> None:
        """Show ``project``'s runs that have depth (None: none)."""
        self.cancel()
        self.folder = project.location if project is not None else None
        self.run_box.blockSignals(True)
        self.run_box.clear()
        if project is not None:
            self.run_box.addItems([r.name for r in project.runs()])
        self.run_box.blockSignals(False)
        self.start(build=False)

    def settings(self) -> Settings | None:
        if self.folder is None or not self.run_box.currentText():
            return None
        return Settings(self.run_box.currentText(), self.masking_box.currentText(), self.method_box.currentText(),
                        round(self.voxel_box.value() / 100.0, 4), self.path_box.currentText())

    def ensure_view(self) -> None:
        """Create the 3D view (needs an OpenGL context, so only once the tab is shown)."""
        if self.view is not None or self._creating_view:
            return
        from app.model_view import ModelView

        self._creating_view = True  # creating the GL widget delivers show events again
        try:
            self.view = ModelView(self)
        finally:
            self._creating_view = False
        self.view.frameClicked.connect(lambda index: self.frameClicked.emit(self.current_settings.run, index))
        self.body.replaceWidget(self.placeholder, self.view)
        self.placeholder.hide()
        if self.current is not None:
            self._draw()

    # ----- background work -------------------------------------------------

    def start(self, build: bool) -> None:
        """Open the cached results for the current settings; with ``build`` reconstruct what is missing."""
        settings = self.settings()
        self.cancel()
        if settings is None:
            return
        what = f"Reconstructing {settings.run}" if build else f"Opening {settings.run}"
        task = Task(lambda progress: load_or_reconstruct(self.folder, settings, build, progress), what)
        task.signals.progress.connect(lambda done, total, text, t=task: self._progress(t, done, total, text))
        task.signals.finished.connect(lambda shown, t=task: self._finished(t, settings, shown))
        task.signals.failed.connect(lambda exc, t=task: self._failed(t, exc))
        self.task = task
        self.progress.setVisible(build)
        self.progress.setRange(0, 0)
        self.cancel_button.setEnabled(True)
        self.status.setText(what + "…")
        self.jobs.start(task)

    def cancel(self) -> None:
        if self.task is not None:
            self.task.cancel()
            self.task = None
        self.cancel_button.setEnabled(False)
        self.progress.hide()

    def busy(self) -> bool:
        return self.task is not None or self.jobs.busy()

    def _progress(self, task: Task, done: int, total: int, text: str) -> None:
        if task is self.task:
            self.progress.setRange(0, max(total, 1))
            self.progress.setValue(done)
            self.status.setText(text)

    def _finished(self, task: Task, settings: Settings, shown: Comparison | None) -> None:
        if task is not self.task:
            return
        self.task = None
        self.cancel_button.setEnabled(False)
        self.progress.hide()
        if shown is None:
            self.status.setText(f"{settings.run}: not reconstructed with these settings yet; press Reconstruct.")
            return
        self.current, self.current_settings = shown, settings
        lines = [f"{side}: {preview.share.text()}; {preview.describe(self.folder)}"
                 for side, preview in zip(("masked", "unmasked"), shown.previews)]
        lines += [f"{side}: {preview.share.warning()}" for side, preview in zip(("masked", "unmasked"), shown.previews)
                  if preview.share.low]
        self.status.setText("\n".join(lines + ["Click a point of a camera path to open that frame."]))
        self._show_volume()
        if self.view is not None or self.isVisible():
            self.ensure_view()
            self._draw()

    def _failed(self, task: Task, exc: BaseException) -> None:
        if task is not self.task:
            return
        self.task = None
        self.cancel_button.setEnabled(False)
        self.progress.hide()
        if isinstance(exc, Cancelled):
            self.status.setText("Cancelled; nothing was written.")
            return
        self.status.setText(str(exc))
        if not isinstance(exc, BarnlabError):
            raise exc

    # ----- showing ---------------------------------------------------------

    def _draw(self) -> None:
        shown = self.current
        titles = [f"masked: {', '.join(shown.previews[0].mask_sources) or 'none'}", "unmasked"]
        for side, preview in enumerate(shown.previews):
            self.view.show_preview(side, preview, titles[side])
        self.view.reset_camera()
        self._colour()
        self.shown.emit()

    def _colour(self) -> None:
        if self.view is None or self.current is None:
            return
        by_class = self.colour_box.currentText() == "classes"
        for side in (0, 1):
            colors = self.current.class_colors[side] if by_class else None
            self.view.set_colors(side, colors, self.current.legends[side] if by_class else None)

    def _show_volume(self) -> None:
        volume, profile = self.current.volume, self.current.profile
        self.profile_chart.set_profile(profile)
        self.profile_chart.setVisible(profile is not None)
        self.profile_label.setText(f"Along the alley, {profile.bin_width:g} m bins (hatched: not seen):"
                                   if profile is not None else "")
        if volume is None:
            self.volume_label.setText(self.current.volume_problem)
            self.height_caption.clear()
            self.height_map.clear()
            return
        self.volume_label.setText(volume.describe() if profile is not None else
                                  f"{volume.describe()}<br>{self.current.volume_problem}")
        self.height_caption.setText("height map (alley left to right):")
        pixmap = QPixmap.fromImage(to_qimage(volume.height_image())).transformed(QTransform().rotate(-90))
        self.height_map.setPixmap(pixmap.scaled(280, 120, Qt.AspectRatioMode.KeepAspectRatio,
                                                Qt.TransformationMode.SmoothTransformation))

    def show_frame(self, run: str, index: int) -> bool:
        """Centre the 3D view on frame ``index``'s camera pose; False when no result of ``run`` is shown."""
        if self.current is None or self.current_settings.run != run:
            return False
        pose = self.current.previews[0].pose_of(index)
        if pose is None:
            return False
        self.ensure_view()
        self.view.look_from(pose)
        return True

    def showEvent(self, event) -> None:
        super().showEvent(event)
        self.ensure_view()

    def eventFilter(self, watched, event) -> bool:
        """Stop background work when the main window (which installs this filter) closes."""
        if event.type() == QEvent.Type.Close:
            self.shut_down()
        return False

    def shut_down(self) -> None:
        self.cancel()
        self.jobs.shutdown()
        if self.view is not None:
            self.view.close_view()


def install(window) -> ReconstructionPanel:
    """Add the panel as a "3D" tab of ``window`` (a MainWindow) and "Show in 3D" to its Frame menu."""
    panel = ReconstructionPanel()
    window.reconstruction_panel = panel
    window.add_tab(panel, "3D")
    editor = window.editor
    editor.projectChanged.connect(lambda: panel.set_project(editor.project))

    def open_frame(run: str, index: int) -> None:
        editor.show_frame(run, index)
        window.tabs.setCurrentIndex(0)

    def show_in_3d() -> None:
        if editor.run is None or editor.index is None:
            return
        window.tabs.setCurrentWidget(panel)
        if not panel.show_frame(editor.run.name, editor.index):
            window.statusBar().showMessage("Reconstruct this run in the 3D tab first", 5000)

    panel.frameClicked.connect(open_frame)
    window.menu("frame").addSeparator()
    window.menu("frame").addAction("Show in 3D", show_in_3d)
    window.installEventFilter(panel)
    return panel
