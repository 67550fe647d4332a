"""The Segmenter menu: the built-in segmenter and the SAM pairs of the models folder, and the folder itself."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtGui import QActionGroup
from PySide6.QtWidgets import QFileDialog, QMenu

from labeling.segmenters.catalog import BUILTIN, model_names


class SegmenterMenu:
    """Fills ``menu`` from :func:`labeling.segmenters.catalog.model_names` each time it opens; choosing an entry
    asks ``window.load_segmenter`` (a pair is checked when loaded, not here). The loaded one says where it runs,
    its tooltip what it is."""

    def __init__(self, menu: QMenu, window):
        self.menu, self.window = menu, window
        menu.setToolTipsVisible(True)
        menu.aboutToShow.connect(self.fill)

    def fill(self) -> None:
        editor, menu = self.window.editor, self.menu
        menu.clear()
        group = QActionGroup(menu)
        for name in [BUILTIN, *model_names(editor.models_dir)]:
            text = "Built-in (colour + depth GrabCut, no model file)" if name == BUILTIN else f"SAM model {name}"
            loaded = editor.segmenter if name == editor.segmenter_name else None
            action = menu.addAction(f"{text} · {loaded.provider}" if loaded else text,
                                    lambda n=name: self.window.load_segmenter(n))
            action.setCheckable(True)
            action.setChecked(loaded is not None)
            if loaded:
                action.setToolTip(loaded.describe())
            group.addAction(action)
        menu.addSeparator()
        where = menu.addAction(f"Models folder: {editor.models_dir or 'none'}…", self.choose_models_dir)
        where.setToolTip("a folder with NAME.encoder.onnx and NAME.decoder.onnx pairs")

    def choose_models_dir(self) -> None:
        folder = QFileDialog.getExistingDirectory(self.window, "Folder with NAME.encoder.onnx and NAME.decoder.onnx")
        if folder:
            self.window.settings.setValue("modelsDir", folder)
            self.window.editor.models_dir = Path(folder)
