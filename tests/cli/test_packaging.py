"""Invariants of the desktop build that hold without building it (packaging/)."""

from __future__ import annotations

import ast
import configparser
import os
import shlex
import stat
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from PIL import Image

from app.cli import COMMAND_MODULES

ROOT = Path(__file__).resolve().parents[2]
PACKAGING = ROOT / "packaging"
# Optional extras the desktop build leaves out on purpose: Ray (`barnlab batch --engine ray`, the cluster
# extra of a development install; the desktop program runs batches on its local process pool).
OPTIONAL_IMPORTS = {"ray"}


def _spec_analysis() -> dict:
    """Run packaging/barnlab.spec with PyInstaller's build steps replaced by recorders; Analysis's arguments."""
    recorded: dict = {}

    def analysis(scripts, **kwargs):
        recorded.update(kwargs, scripts=scripts)
        return type("AnalysisRecord", (), {"pure": [], "scripts": [], "binaries": [], "datas": []})()

    def step(*_args, **_kwargs):
        return None

    spec = PACKAGING / "barnlab.spec"
    namespace = {"SPECPATH": str(PACKAGING), "Analysis": analysis, "PYZ": step, "EXE": step, "COLLECT": step,
                 "__file__": str(spec)}
    exec(compile(spec.read_text(), str(spec), "exec"), namespace)
    return recorded


@pytest.fixture(scope="module")
def analysis() -> dict:
    return _spec_analysis()


def test_every_command_module_is_registered_and_frozen(analysis):
    on_disk = {p.stem for p in (ROOT / "app" / "commands").glob("*.py") if p.stem != "__init__"}
    assert on_disk == set(COMMAND_MODULES)
    missing = {f"app.commands.{name}" for name in COMMAND_MODULES} - set(analysis["hiddenimports"])
    assert not missing


def test_spec_collects_lazy_vtk_modules_and_open3d_resources(analysis):
    hidden = set(analysis["hiddenimports"])
    # pyvista imports these by name; pyvistaqt's render window needs them.
    assert {"vtkmodules.vtkRenderingOpenGL2", "vtkmodules.vtkInteractionStyle",
            "vtkmodules.vtkRenderingFreeType"} <= hidden or "vtkmodules.all" in hidden
    targets = {target for _source, target in analysis["datas"]}
    assert "assets" in targets
    assert any(t.startswith(os.path.join("open3d", "resources")) for t in targets)
    assert any(t.startswith("barnlab") and t.endswith(("dist-info", "egg-info")) for t in targets)  # --version
    assert Path(analysis["scripts"][0]).is_file()


def test_build_leaves_out_nothing_barnlab_imports(analysis):
    imported = set()
    for package in ("app", "labeling", "reconstruction"):
        for path in (ROOT / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Import):
                    imported |= {alias.name for alias in node.names}
                elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                    imported.add(node.module)
    excluded = set(analysis["excludes"]) - OPTIONAL_IMPORTS
    clashes = {name for name in imported if any(name == x or name.startswith(x + ".") for x in excluded)}
    assert not clashes
    assert all(Path(hook).is_file() for hook in analysis["runtime_hooks"])


def _desktop_entry(path: Path) -> configparser.SectionProxy:
    parser = configparser.ConfigParser(interpolation=None)
    parser.optionxform = str  # keys are case-sensitive
    parser.read_string(path.read_text())
    return parser["Desktop Entry"]


def test_desktop_entry_names_program_and_icon():
    entry = _desktop_entry(PACKAGING / "barnlab.desktop")
    assert entry["Type"] == "Application" and entry["Name"] == "barnlab"
    assert shlex.split(entry["Exec"]) == ["barnlab", "%f"]  # install_desktop.sh fills in the path
    assert entry["Icon"] == "barnlab"
    assert entry["Categories"].endswith(";")


def test_icons_exist():
    with Image.open(ROOT / "assets" / "barnlab.png") as png:
        assert png.format == "PNG" and png.size == (256, 256)
    assert ET.parse(ROOT / "assets" / "barnlab.svg").getroot().tag.endswith("svg")


def test_build_outputs_are_not_tracked():
    ignored = subprocess.run(["git", "check-ignore", "dist/barnlab", "build/pyinstaller"], cwd=ROOT,
                             capture_output=True, text=True)
    if ignored.returncode == 128:
        pytest.skip("not a git checkout")
    assert ignored.stdout.split() == ["dist/barnlab", "build/pyinstaller"]


def test_install_desktop_into_a_home(tmp_path):
    built = tmp_path / "dist" / "barnlab"
    built.mkdir(parents=True)
    fake_program = built / "barnlab"  # test double of the frozen program
    fake_program.write_text("#!/bin/sh\necho fake barnlab \"$@\"\n")
    fake_program.chmod(fake_program.stat().st_mode | stat.S_IXUSR)
    home = tmp_path / "home dir"
    env = {"HOME": str(home), "PATH": os.environ["PATH"]}
    script = PACKAGING / "install_desktop.sh"
    subprocess.run(["bash", str(script), str(built)], env=env, check=True, capture_output=True)

    entry = _desktop_entry(home / ".local/share/applications/barnlab.desktop")
    program, code = shlex.split(entry["Exec"])
    assert program == str(home / ".local/opt/barnlab/barnlab") and code == "%f"
    assert subprocess.run([program, "proj"], capture_output=True, text=True).stdout == "fake barnlab proj\n"
    assert Path(entry["Icon"]) == home / ".local/share/icons/hicolor/256x256/apps/barnlab.png"
    assert Path(entry["Icon"]).read_bytes() == (ROOT / "assets" / "barnlab.png").read_bytes()
    assert (home / ".local/bin/barnlab").resolve() == Path(program)

    subprocess.run(["bash", str(script), "--uninstall"], env=env, check=True, capture_output=True)
    assert not (home / ".local/opt/barnlab").exists()
    assert not (home / ".local/share/applications/barnlab.desktop").exists()


def test_user_data_lives_in_the_platform_places(tmp_path):
    env = {**os.environ, "XDG_DATA_HOME": str(tmp_path / "data"), "XDG_CONFIG_HOME": str(tmp_path / "config"),
           "QT_QPA_PLATFORM": "offscreen"}
    code = ("from app.paths import default_models_dir, default_demo_dir; "
            "print(default_models_dir()); print(default_demo_dir())")
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, check=True, capture_output=True,
                         text=True).stdout.split("\n")
    models, demo = Path(out[0]), Path(out[1])
    assert models.is_relative_to(tmp_path / "data") and models.name == "models"
    assert demo.is_relative_to(tmp_path / "data")
