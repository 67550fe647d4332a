"""Semantic exports load as the thesis's training code loads them, from any working directory (issue 19).

``thesis_load`` is written from the description of the thesis's ``Mydataset``:
every line of a list is an image path opened with PIL as it stands, and the
mask is ``<parent of the images folder>/masks/<file name>``.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from app.cli import main
from tests.support.labeled_project import make_project
from labeling.compositing import label_map
from labeling.errors import BarnlabError, InputError
from labeling.export import export
from labeling.export.folder import content_hash
from labeling.export.paths import rebase_export
from labeling.splits import SplitPlan, plan_split, save_split

RUNS = {"barn 1 morning": 14, "noon": 10, "held out": 5}


def thesis_load(list_file: Path, root: Path | None = None) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(line, RGB image, mask indices) per line of ``list_file``; ``root`` prefixes each line like a data root."""
    loaded = []
    for line in list_file.read_text(encoding="utf-8").splitlines():
        image_path = Path(line) if root is None else root / line
        mask_path = image_path.parent.parent / "masks" / image_path.name
        with Image.open(image_path) as image, Image.open(mask_path) as mask:
            assert mask.mode == "P" and image.size == mask.size
            loaded.append((line, np.asarray(image.convert("RGB")), np.asarray(mask)))
    return loaded


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    folder = tmp_path_factory.mktemp("export_paths") / "project"
    with make_project(folder, RUNS, size=(40, 56), seed=3, labeled=0.9) as project:
        save_split(project, "cv", plan_split(project, SplitPlan(folds=2, buffer_frames=1, test_runs=("held out",))))
        yield project


@pytest.fixture
def elsewhere(tmp_path, monkeypatch) -> Path:
    """Work from a folder that is neither the export nor its parent."""
    folder = tmp_path / "elsewhere"
    folder.mkdir()
    monkeypatch.chdir(folder)
    return folder


LISTS = ["folds/0/train.txt", "folds/0/eval.txt", "folds/1/train.txt", "folds/1/eval.txt", "test.txt"]


def _check_loaded(project, out: Path, root: Path | None = None) -> int:
    """Every list loads; each image is its frame and each mask the frame's class indices; returns the pairs."""
    table = json.loads((out / "classes.json").read_text())
    assert [(c["index"], c["name"]) for c in table] == [(0, "background"), (1, "cow"), (2, "silage")]
    runs = {name: project.run(name) for name in RUNS}
    seen = set()
    for name in LISTS:
        loaded = thesis_load(out / name, root)
        assert loaded, name
        for line, image, mask in loaded:
            run, index = Path(line).parts[-3], int(Path(line).stem)
            assert np.array_equal(image, runs[run].load(index).color)
            assert np.array_equal(mask, label_map(project.annotations(run, index), project.classes(), mask.shape))
            assert set(np.unique(mask)) <= {c["index"] for c in table}
            seen.add((run, index))
    assert seen == {(a.run, a.frame_index) for a in project.annotations()} - _buffered(project)
    return len(seen)


def _buffered(project) -> set[tuple[str, int]]:
    """Frames that are buffer in every fold, so in no list."""
    roles: dict[tuple[str, int], set[str]] = {}
    for _, run, index, role in project.split_roles("cv"):
        roles.setdefault((run, index), set()).add(role)
    return {key for key, found in roles.items() if found == {"buffer"}}


def test_absolute_lists_load_from_any_working_directory(project, tmp_path, elsewhere):
    out = tmp_path / "exports" / "abs"
    manifest = export(project, out, "semantic", split="cv")
    assert (manifest["paths"], manifest["root"]) == ("absolute", out.resolve().as_posix())
    assert any(" " in line for line in (out / "folds/0/train.txt").read_text().splitlines())  # 'barn 1 morning'
    assert _check_loaded(project, out) > 20


def test_relative_lists_load_from_the_export_or_under_a_data_root(project, tmp_path, elsewhere, monkeypatch):
    out = tmp_path / "exports" / "rel"
    absolute = export(project, tmp_path / "exports" / "abs", "semantic", split="cv")
    manifest = export(project, out, "semantic", split="cv", paths="relative")
    assert (manifest["paths"], manifest["root"]) == ("relative", None)
    assert manifest["content_hash"] == absolute["content_hash"] == content_hash(out)
    assert (out / "test.txt").read_text().startswith("runs/held out/images/")
    with pytest.raises(FileNotFoundError):  # why absolute is the default
        thesis_load(out / "test.txt")
    _check_loaded(project, out, root=out)
    monkeypatch.chdir(out)
    assert len(thesis_load(out / "folds/1/eval.txt")) == len((out / "folds/1/eval.txt").read_text().splitlines())


def test_a_moved_export_loads_again_after_export_paths(project, tmp_path, elsewhere, capsys):
    out = tmp_path / "exports" / "abs"
    manifest = export(project, out, "semantic", split="cv")
    moved = tmp_path / "moved here" / "barn set"
    moved.parent.mkdir()
    shutil.move(out, moved)
    with pytest.raises(FileNotFoundError):
        thesis_load(moved / "folds/0/train.txt")
    assert main(["export-paths", str(moved)]) == 0
    assert f"now list paths absolute under {moved.resolve().as_posix()}" in capsys.readouterr().out
    _check_loaded(project, moved)
    rebased = json.loads((moved / "manifest.json").read_text())
    assert rebased["root"] == moved.resolve().as_posix() and rebased["paths"] == "absolute"
    assert rebased["content_hash"] == manifest["content_hash"] == content_hash(moved)
    assert {k: v for k, v in rebased.items() if k != "root"} == {k: v for k, v in manifest.items() if k != "root"}

    assert main(["export-paths", str(moved), "--root", "/mnt/cluster/barn set"]) == 0
    assert (moved / "test.txt").read_text().startswith("/mnt/cluster/barn set/runs/held out/images/")
    assert main(["export-paths", str(moved), "--paths", "relative"]) == 0
    _check_loaded(project, moved, root=moved)
    assert json.loads((moved / "manifest.json").read_text())["paths"] == "relative"
    assert content_hash(moved) == manifest["content_hash"]
    assert not [p for p in moved.rglob(".*")]  # no temporary file left


def test_export_paths_refuses_what_it_cannot_rewrite_and_writes_nothing(project, tmp_path, capsys):
    coco = tmp_path / "coco"
    export(project, coco, "coco")
    with pytest.raises(InputError, match="is a coco export; only semantic exports list image paths"):
        rebase_export(coco)
    out = tmp_path / "semantic"
    export(project, out, "semantic", split="cv")
    lists = {name: (out / name).read_text() for name in LISTS}
    missing = Path((out / "folds/1/eval.txt").read_text().splitlines()[0])
    missing.unlink()
    with pytest.raises(InputError, match=f"eval.txt: lists 1 images that {out} lacks, the first "
                                         f"runs/{missing.parts[-3]}/images/{missing.name}"):
        rebase_export(out, "/mnt/elsewhere")
    assert {name: (out / name).read_text() for name in LISTS} == lists
    with pytest.raises(BarnlabError, match="^root folder applies to absolute paths only$"):
        rebase_export(out, "/mnt/elsewhere", "relative")
    assert main(["export-paths", str(out), "--paths", "relative", "--root", "/mnt/elsewhere"]) == 1
    assert "barnlab: error: --root applies to absolute paths only" in capsys.readouterr().err
    assert main(["export-paths", str(tmp_path)]) == 1
    assert f"{tmp_path}: is not a barnlab export (it has no manifest.json)" in capsys.readouterr().err
    assert main(["export", str(project.folder), str(tmp_path / "c2"), "--format", "coco", "--paths", "relative"]) == 1
    assert "barnlab: error: --paths applies to the semantic format only, not to coco" in capsys.readouterr().err
    with pytest.raises(BarnlabError, match="^path mode applies to the semantic format only, not to coco$"):
        export(project, tmp_path / "c2", "coco", paths="relative")
    assert not (tmp_path / "c2").exists()
