"""The layers are enforced: pyproject.toml's import-linter contracts pass, and catch a Qt import in labeling/."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")


def lint_imports(folder: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(LINT_IMPORTS), "--no-cache"], cwd=folder, capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(folder)})


def copy_tree(folder: Path) -> None:
    """The three packages and the contracts, copied into ``folder`` to break on purpose."""
    for name in ("app", "labeling", "reconstruction"):
        shutil.copytree(ROOT / name, folder / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", folder)


def test_the_import_contracts_are_kept():
    result = lint_imports(ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "3 kept, 0 broken" in result.stdout


def test_a_qt_import_in_labeling_breaks_the_contracts(tmp_path):
    copy_tree(tmp_path)
    assert lint_imports(tmp_path).returncode == 0  # the copy is as clean as the tree
    masks = tmp_path / "labeling" / "masks.py"
    masks.write_text("from PySide6.QtGui import QImage  # noqa: F401\n" + masks.read_text())
    result = lint_imports(tmp_path)
    assert result.returncode == 1
    assert "Qt and VTK only under app/ BROKEN" in result.stdout
    assert "labeling.masks -> PySide6" in result.stdout


def test_a_reconstruction_import_in_labeling_breaks_the_layers(tmp_path):
    copy_tree(tmp_path)
    propagation = tmp_path / "labeling" / "propagation.py"
    propagation.write_text(propagation.read_text() + "\n\ndef pose():\n    from reconstruction import odometry\n")
    result = lint_imports(tmp_path)
    assert result.returncode == 1 and "one way BROKEN" in result.stdout
    assert "labeling.propagation -> reconstruction.odometry" in result.stdout


def test_user_data_folders_are_the_ones_qt_gives(tmp_path):
    """app.paths computes QStandardPaths.AppDataLocation without Qt: the same folder, with and without XDG_DATA_HOME."""
    code = ("from PySide6.QtCore import QCoreApplication, QStandardPaths; from app import paths; "
            "QCoreApplication.setOrganizationName('barnlab'); QCoreApplication.setApplicationName('barnlab'); "
            "print(QStandardPaths.writableLocation(QStandardPaths.StandardLocation.AppDataLocation)); "
            "print(paths.user_data_dir())")
    env = {k: v for k, v in os.environ.items() if k != "XDG_DATA_HOME"}
    for extra in ({"HOME": str(tmp_path / "home")}, {"XDG_DATA_HOME": str(tmp_path / "data")},
                  {"XDG_DATA_HOME": ""}):
        out = subprocess.run([sys.executable, "-c", code], env={**env, "HOME": str(tmp_path), **extra}, cwd=ROOT,
                             check=True, capture_output=True, text=True).stdout.split("\n")
        assert out[0] == out[1] and Path(out[1]).is_dir(), extra
        assert Path(out[1]).is_relative_to(tmp_path), extra
