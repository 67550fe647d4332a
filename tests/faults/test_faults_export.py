"""Faults: no export, forced or not, may replace or write into a user's data (issue 14, item 1).

The project holds the demo run (extracted into ``P/runs/demo``), a real TUM
folder imported where it lies (a copy of ``tum_fr3_walking_xyz_1``) and a run
whose frames lie loose outside any source. Every refused case runs through the
core function the GUI's export dialog calls and through ``barnlab export``, and
checks that every file of the recordings and runs is as it was.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.cli import main
from conftest import shared_data
from tests.support.demo_subset import demo_subset_project
from labeling.errors import InputError
from labeling.export import export
from labeling.project import Project
from labeling.run import FrameRef, Intrinsics, Run
from labeling.sources import import_run


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> dict[str, Path]:
    """Folders of a project and its recordings; the project is closed between tests."""
    root = tmp_path_factory.mktemp("faults_export")
    source = Path(shutil.copytree(shared_data("tum_fr3_walking_xyz_1"), root / "recordings" / "fr3"))
    loose = root / "loose"
    loose.mkdir()
    cv2.imwrite(str(loose / "0.png"), np.full((48, 64, 3), 90, np.uint8))
    project, _ = demo_subset_project(root / "P", [0, 1], labeled=(0,))
    with project:
        import_run(project, source, name="tum")
        project.add_run(Run("loose", Intrinsics(64, 48, 50.0, 50.0, 32.0, 24.0), 1000.0,
                            [FrameRef(0, 0.0, loose / "0.png")]))
    return {"root": root, "project": root / "P", "source": source, "loose": loose}


def _files(*folders: Path) -> dict[str, str]:
    """sha256 of every file under ``folders``: what must survive a refused export."""
    return {str(p): hashlib.sha256(p.read_bytes()).hexdigest()
            for folder in folders for p in sorted(folder.rglob("*")) if p.is_file()}


def _export_via(via: str, project_dir: Path, out: Path, capsys, format: str = "coco") -> str | None:
    """Export with ``--force`` through the core function or the CLI; the error message, or None on success."""
    if via == "core":
        with Project.open(project_dir) as project:
            try:
                export(project, out, format, force=True)
            except InputError as exc:
                return str(exc)
        return None
    code = main(["export", str(project_dir), str(out), "--format", format, "--force"])
    err = capsys.readouterr().err
    assert (code == 0) == ("barnlab: error:" not in err)
    return None if code == 0 else err.splitlines()[-1]


def _case(name: str, world: dict[str, Path]) -> tuple[Path, str]:
    """The export folder of case ``name`` and the reason it must be refused for."""
    source, project = world["source"], world["project"]
    if name == "source":
        return source, "is the source of run 'tum'; export to a folder outside projects and recordings"
    if name == "inside source":
        return source / "mask", f"lies inside the source of run 'tum' ({source})"
    if name == "frames in source":
        return source / "rgb", "is a frames folder of run 'tum'"
    if name == "new folder inside source":
        return source / "export", f"lies inside the source of run 'tum' ({source})"
    if name == "above source":
        return source.parent, f"holds the source of run 'tum' ({source})"
    if name == "project":
        return project, "is the project;"
    if name == "above project":
        return world["root"], f"holds the project ({project})"
    if name == "runs/demo":
        return project / "runs" / "demo", "is the source of run 'demo'"
    if name == "runs/demo/color":
        return project / "runs" / "demo" / "color", "is a frames folder of run 'demo'"
    if name == "new folder inside project":
        return project / "exports", f"lies inside the project ({project})"
    if name == "loose frames":
        return world["loose"], "is a frames folder of run 'loose'"
    link = world["root"] / f"link-{name.replace(' ', '-')}"
    if not link.is_symlink():
        link.symlink_to(source if name == "symlink to source" else source.parent, target_is_directory=True)
    if name == "symlink to source":
        return link, "is the source of run 'tum'"
    return link, f"holds the source of run 'tum' ({source})"


CASES = ["source", "inside source", "frames in source", "new folder inside source", "above source", "project", "above project",
         "runs/demo", "runs/demo/color", "new folder inside project", "loose frames", "symlink to source", "symlink above source"]


@pytest.mark.parametrize("via", ["core", "cli"])
@pytest.mark.parametrize("name", CASES)
def test_force_never_replaces_or_writes_into_a_project_or_a_recording(world, name, via, capsys):
    out, reason = _case(name, world)
    data = [world["source"], world["loose"], world["project"] / "runs"]
    before = _files(*data)
    with Project.open(world["project"]) as project:
        annotations = len(project.annotations())
    message = _export_via(via, world["project"], out, capsys)
    assert message is not None and reason in message
    assert str(out.resolve()) in message  # names the folder (a symlink by what it points at)
    assert _files(*data) == before
    assert not (world["source"] / "export").exists() and not (world["project"] / "exports").exists()
    assert not [p for p in world["root"].rglob(".*tmp*")]  # no staging folder left behind
    with Project.open(world["project"]) as project:
        assert len(project.annotations()) == annotations and project.integrity_check() == "ok"


@pytest.mark.parametrize("via", ["core", "cli"])
def test_force_replaces_no_folder_that_is_not_an_unchanged_export(world, tmp_path, via, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("field notes")
    message = _export_via(via, world["project"], mine, capsys)
    assert message is not None and f"{mine}: is not a barnlab export (it has no manifest.json); only an unchanged " \
                                      f"earlier barnlab export or an empty folder is replaced" in message
    (mine / "manifest.json").write_text(json.dumps({"format": "coco", "note": "my own manifest"}))
    assert "manifest.json is not one barnlab wrote" in _export_via(via, world["project"], mine, capsys)
    (mine / "manifest.json").write_text("{not json")
    assert "manifest.json is not readable JSON" in _export_via(via, world["project"], mine, capsys)
    assert (mine / "notes.txt").read_text() == "field notes"

    earlier = tmp_path / "earlier"
    assert _export_via(via, world["project"], earlier, capsys, "semantic") is None
    (earlier / "checkpoints").mkdir()
    (earlier / "checkpoints" / "model.pth").write_bytes(b"three days of training")
    message = _export_via(via, world["project"], earlier, capsys)
    assert message is not None and f"{earlier}: has changed since barnlab exported it" in message
    assert (earlier / "checkpoints" / "model.pth").read_bytes() == b"three days of training"
    (earlier / "checkpoints" / "model.pth").unlink()
    mask = next((earlier / "runs").rglob("masks/*.png"))
    mask.write_bytes(mask.read_bytes() + b"edited")
    assert "has changed since barnlab exported it" in _export_via(via, world["project"], earlier, capsys)


@pytest.mark.parametrize("via", ["core", "cli"])
def test_force_replaces_an_earlier_export_old_or_new_and_an_empty_folder(world, tmp_path, via, capsys):
    out = tmp_path / "out"
    assert _export_via(via, world["project"], out, capsys, "semantic") is None
    assert json.loads((out / "manifest.json").read_text())["tool"] == "barnlab-export"
    assert _export_via(via, world["project"], out, capsys, "coco") is None
    assert (out / "annotations.json").is_file() and not (out / "runs").exists()
    manifest = json.loads((out / "manifest.json").read_text())
    del manifest["tool"]  # as exports wrote it before the mark
    (out / "manifest.json").write_text(json.dumps(manifest))
    assert _export_via(via, world["project"], out, capsys, "semantic") is None
    assert (out / "classes.json").is_file() and not (out / "annotations.json").exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    assert _export_via(via, world["project"], empty, capsys, "coco") is None
    assert (empty / "manifest.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty", "out"]  # no staging folder left


def test_without_force_a_non_empty_folder_stays_refused(world, tmp_path, capsys):
    out = tmp_path / "out"
    assert _export_via("core", world["project"], out, capsys) is None
    before = _files(out)
    assert main(["export", str(world["project"]), str(out), "--format", "coco"]) == 1
    assert f"{out}: exists and is not empty; choose another folder or replace it (--force)" in capsys.readouterr().err
    with Project.open(world["project"]) as project, pytest.raises(InputError) as err:
        export(project, out, "coco")
    assert str(err.value) == f"{out}: exists and is not empty; choose another folder or replace it"  # the dialog's
    assert _files(out) == before
