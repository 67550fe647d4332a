"""The import dialog: every option of labeling.sources.import_run, for every format."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtWidgets import (QComboBox, QDialog, QDoubleSpinBox, QFileDialog, QFormLayout,
                               QHBoxLayout, QLabel, QLineEdit, QPushButton, QSpinBox, QWidget)

from app.dialog_buttons import ok_cancel
from labeling.errors import BarnlabError
from labeling.sources import describe_recording
from labeling.sources.tum import CAMERAS

FORMAT_HELP = {
    "": "detect from the source",
    "tum": "TUM RGB-D folder (rgb.txt, depth.txt)",
    "folders": "image folders (color/ or rgb/ or images/, optional depth/)",
    "realsense": "RealSense recording (.bag, .db3)",
    "video": "video file (.mp4 …), colour only",
}


class ImportDialog(QDialog):
    def __init__(self, parent=None):
        super().__init__(parent)
        self.setWindowTitle("Import run")
        self.setMinimumWidth(520)
        self.source = QLineEdit()
        self.source.setPlaceholderText("recording folder or file")
        folder = QPushButton("Folder…")
        folder.clicked.connect(self._browse_folder)
        file = QPushButton("File…")
        file.clicked.connect(self._browse_file)
        row = QHBoxLayout()
        row.setContentsMargins(0, 0, 0, 0)
        row.addWidget(self.source, 1)
        row.addWidget(folder)
        row.addWidget(file)
        source_row = QWidget()
        source_row.setLayout(row)
        self.recording = QLabel()
        self.recording.setWordWrap(True)
        self.recording.hide()
        self.source.editingFinished.connect(self._describe)
        self.name = QLineEdit()
        self.name.setPlaceholderText("default: the source's name")
        self.format = QComboBox()
        for key, text in FORMAT_HELP.items():
            self.format.addItem(f"{key or 'auto'} — {text}", key)
        self.stride = QSpinBox()
        self.stride.setRange(1, 1000)
        self.stride.setToolTip("label every n-th frame (all frames are kept for reconstruction)")
        self.camera = QComboBox()
        self.camera.addItem("from the folder name (TUM)", None)
        for name in CAMERAS:
            self.camera.addItem(f"{name} preset", name)
        self.camera.setToolTip("TUM camera preset: intrinsics and distortion of the freiburg sensors")
        self.intrinsics = QLineEdit()
        self.intrinsics.setPlaceholderText("fx fy cx cy — default: from the source")
        self.depth_scale = QDoubleSpinBox()
        self.depth_scale.setRange(0.0, 100000.0)
        self.depth_scale.setDecimals(1)
        self.depth_scale.setSpecialValueText("from the source")
        self.depth_scale.setToolTip("depth units per metre (TUM: 5000, RealSense: 1000)")
        self.fps = QDoubleSpinBox()
        self.fps.setRange(0.0, 1000.0)
        self.fps.setSpecialValueText("from the source")
        form = QFormLayout(self)
        form.addRow("&Source", source_row)
        form.addRow("&Name", self.name)
        form.addRow("&Format", self.format)
        form.addRow("S&tride", self.stride)
        form.addRow("&Camera", self.camera)
        form.addRow("&Intrinsics", self.intrinsics)
        form.addRow("&Depth scale", self.depth_scale)
        form.addRow("Frame &rate", self.fps)
        self.start = QDoubleSpinBox()
        self.start.setRange(0.0, 1e6)
        self.start.setSuffix(" s")
        self.start.setToolTip("RealSense: skip this much of the recording's start")
        self.duration = QDoubleSpinBox()
        self.duration.setRange(0.0, 1e6)
        self.duration.setSuffix(" s")
        self.duration.setSpecialValueText("to the end")
        self.duration.setToolTip("RealSense: import this much of the recording")
        form.insertRow(1, "", self.recording)
        form.addRow("St&art at", self.start)
        form.addRow("D&uration", self.duration)
        form.addRow(ok_cancel(self, "Import"))

    def _browse_folder(self) -> None:
        path = QFileDialog.getExistingDirectory(self, "Recording folder")
        if path:
            self.source.setText(path)
            self._describe()

    def _browse_file(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Recording file", "",
                                              "Recordings (*.bag *.db3 *.mp4 *.avi *.mov *.mkv);;All files (*)")
        if path:
            self.source.setText(path)
            self._describe()

    def _describe(self) -> None:
        """Show a RealSense recording's device, streams and duration under the source."""
        text = self.source.text().strip()
        try:
            description = describe_recording(text) if text else None
        except BarnlabError as exc:
            description = str(exc)
        self.recording.setText(description or "")
        self.recording.setVisible(bool(description))

    def options(self) -> dict:
        """Keyword arguments for ``import_run`` (after ``project``); raises BarnlabError on bad input."""
        source = self.source.text().strip()
        if not source:
            raise BarnlabError("choose a recording to import")
        intrinsics = None
        if self.intrinsics.text().strip():
            try:
                values = tuple(float(v) for v in self.intrinsics.text().replace(",", " ").split())
            except ValueError:
                values = ()
            if len(values) != 4:
                raise BarnlabError(f"intrinsics must be four numbers fx fy cx cy, got {self.intrinsics.text()!r}")
            intrinsics = values
        return {"source": Path(source).expanduser(), "name": self.name.text().strip() or None,
                "format": self.format.currentData() or None, "stride": self.stride.value(),
                "camera": self.camera.currentData(), "intrinsics": intrinsics,
                "depth_scale": self.depth_scale.value() or None, "fps": self.fps.value() or None,
                "start": self.start.value(), "duration": self.duration.value() or None}
