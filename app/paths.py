"""Where user data lives: the platform's standard places (QStandardPaths)."""

from __future__ import annotations

from pathlib import Path


def _location(kind: str) -> Path:
    from PySide6.QtCore import QCoreApplication, QStandardPaths

    QCoreApplication.setOrganizationName("barnlab")
    QCoreApplication.setApplicationName("barnlab")
    path = Path(QStandardPaths.writableLocation(getattr(QStandardPaths.StandardLocation, kind)))
    path.mkdir(parents=True, exist_ok=True)
    return path


def user_data_dir() -> Path:
    """Per-user data folder (e.g. ~/.local/share/barnlab/barnlab on Linux)."""
    return _location("AppDataLocation")


def default_demo_dir() -> Path:
    return user_data_dir() / "demo-project"


def default_models_dir() -> Path:
    """Default folder searched for SAM ONNX models (``NAME.encoder.onnx`` + ``NAME.decoder.onnx``)."""
    return user_data_dir() / "models"


def models_dir_for(explicit: str | None) -> Path:
    """The models folder of a command: ``--models``, else ``$BARNLAB_MODELS``, else the default one."""
    from labeling.segmenters.catalog import models_dir

    return models_dir(explicit) or default_models_dir()
