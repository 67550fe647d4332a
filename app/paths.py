"""Where user data lives: the platform's standard places, as Qt's ``QStandardPaths.AppDataLocation`` gives them.

Computed without Qt (the headless CLI verbs use it): the XDG base directory on
Linux, Application Support on macOS, %APPDATA% on Windows; then
``barnlab/barnlab`` (organisation and application name, as the GUI sets them).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ORGANISATION = APPLICATION = "barnlab"


def _data_home() -> Path:
    if sys.platform == "win32":
        return Path(os.environ.get("APPDATA") or Path.home() / "AppData" / "Roaming")
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Application Support"
    return Path(os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share")


def user_data_dir() -> Path:
    """Per-user data folder (e.g. ~/.local/share/barnlab/barnlab on Linux), made if missing."""
    path = _data_home() / ORGANISATION / APPLICATION
    path.mkdir(parents=True, exist_ok=True)
    return path


def default_demo_dir() -> Path:
    return user_data_dir() / "demo-project"


def default_models_dir() -> Path:
    """Default folder searched for SAM ONNX models (``NAME.encoder.onnx`` + ``NAME.decoder.onnx``)."""
    return user_data_dir() / "models"


def models_dir_for(explicit: str | None) -> Path:
    """The models folder of a command: ``--models``, else ``$BARNLAB_MODELS``, else the default one."""
    from labeling.segmenters.catalog import models_dir

    return models_dir(explicit) or default_models_dir()
