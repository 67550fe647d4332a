"""COCO and semantic export: validity in pycocotools, priority compositing, manifest, atomicity."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from pycocotools.coco import COCO

from tests.support.labeled_project import make_project
from labeling import masks
from labeling.compositing import label_map, palette
from labeling.errors import Cancelled, InputError
from labeling.export import export
from labeling.splits import SplitPlan, plan_split, save_split


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    folder = tmp_path_factory.mktemp("export") / "project"
    with make_project(folder, {"a": 24, "b": 18, "held": 8}, size=(48, 64), seed=5, labeled=0.8) as project:
        save_split(project, "cv", plan_split(project, SplitPlan(folds=3, buffer_frames=1, test_runs=("held",))))
        yield project


def test_coco_export_loads_in_pycocotools_and_every_mask_decodes_to_the_stored_one(project, tmp_path):
    manifest = export(project, tmp_path / "out", "coco", split="cv")
    out = tmp_path / "out"
    stored = {a.id: a for a in project.annotations()}
    roles = {(f, run, i): role for f, run, i, role in project.split_roles("cv")}
    files = sorted(p.name for p in out.glob("*.json") if p.name != "manifest.json")
    assert files == ["fold0_train.json", "fold0_val.json", "fold1_train.json", "fold1_val.json",
                     "fold2_train.json", "fold2_val.json", "test.json"]
    for name in files:
        coco = COCO(str(out / name))
        role = "test" if name == "test.json" else name.split("_")[1][:-5]
        fold = 0 if name == "test.json" else int(name[4])
        frames = {(img["run"], img["frame_index"]) for img in coco.dataset["images"]}
        assert frames == {(run, i) for (f, run, i), r in roles.items() if f == fold and r == role}
        categories = {c["id"]: c["name"] for c in coco.dataset["categories"]}
        assert categories == {1: "cow", 2: "silage"}
        for ann in coco.dataset["annotations"]:
            image = coco.imgs[ann["image_id"]]
            original = stored[ann["id"]]
            assert (image["run"], image["frame_index"]) == (original.run, original.frame_index)
            assert categories[ann["category_id"]] == original.class_name
            assert np.array_equal(coco.annToMask(ann).astype(bool), original.mask())
            assert ann["area"] == original.mask().sum()
            assert ann["bbox"] == masks.bbox(original.rle)
            assert (out / image["file_name"]).is_file()
            assert (image["width"], image["height"]) == (64, 48)
    assert manifest["counts"]["frames"] == len({(a.run, a.frame_index) for a in stored.values()})
    assert manifest["split_params"]["test_runs"] == ["held"] and manifest["seed"] == 0


def test_coco_export_without_split_holds_every_annotation(project, tmp_path):
    export(project, tmp_path / "out", "coco")
    coco = COCO(str(tmp_path / "out" / "annotations.json"))
    assert sorted(coco.anns) == sorted(a.id for a in project.annotations())
    image = next(iter(coco.imgs.values()))
    frame = project.run(image["run"]).frames[image["frame_index"]]
    assert image["timestamp"] == frame.timestamp
    assert (tmp_path / "out" / image["file_name"]).read_bytes() == frame.color_path.read_bytes()


def _expected_labels(project, run: str, index: int) -> np.ndarray:
    """Cow (index 1, priority 2) over silage (index 2, priority 1), written out as plain array logic."""
    cow = np.zeros((48, 64), bool)
    silage = np.zeros((48, 64), bool)
    for a in project.annotations(run=run, frame_index=index):
        (cow if a.class_name == "cow" else silage)[a.mask()] = True
    return np.where(cow, 1, np.where(silage, 2, 0)).astype(np.uint8)


def test_semantic_export_composites_masks_by_priority(project, tmp_path):
    export(project, tmp_path / "out", "semantic", split="cv")
    out = tmp_path / "out"
    overlapping = 0  # pixels where a cow covers silage: the priority decides them
    for run, index in {(a.run, a.frame_index) for a in project.annotations()}:
        with Image.open(out / "runs" / run / "masks" / f"{index:06d}.png") as image:
            assert image.mode == "P"
            labels = np.asarray(image)
            colours = np.array(image.getpalette()[:9]).reshape(3, 3)
        expected = _expected_labels(project, run, index)
        assert np.array_equal(labels, expected)
        frame = project.annotations(run=run, frame_index=index)
        cows = [a.mask() for a in frame if a.class_name == "cow"]
        silage = [a.mask() for a in frame if a.class_name == "silage"]
        overlapping += int(sum((c & s).sum() for c in cows for s in silage))
        assert colours.tolist() == [[0, 0, 0], [0xe6, 0x19, 0x4b], [0x3c, 0xb4, 0x4b]]
        assert (out / "runs" / run / "images" / f"{index:06d}.png").is_file()
    roles = project.split_roles("cv")
    for fold in range(3):
        for role, name in (("train", "train.txt"), ("val", "eval.txt")):
            listed = (out / "folds" / str(fold) / name).read_text().splitlines()
            assert listed == [(out.resolve() / f"runs/{r}/images/{i:06d}.png").as_posix()
                              for f, r, i, x in roles if f == fold and x == role]
            assert all(Path(p).is_file() for p in listed)
    assert overlapping > 100
    assert len((out / "test.txt").read_text().split()) == len({i for f, r, i, x in roles if x == "test"})
    table = json.loads((out / "classes.json").read_text())
    assert [(c["index"], c["name"]) for c in table] == [(0, "background"), (1, "cow"), (2, "silage")]


def test_label_map_follows_changed_priorities():
    from labeling.project import ClassInfo

    square = np.zeros((10, 10), bool)
    square[2:8, 2:8] = True
    band = np.zeros((10, 10), bool)
    band[5:, :] = True
    classes = [ClassInfo(1, "cow", "#ff0000", 2), ClassInfo(2, "silage", "#00ff00", 1)]
    labels = label_map([("silage", masks.encode(band)), ("cow", square)], classes, (10, 10))
    assert labels[6, 4] == 1 and labels[6, 9] == 2 and labels[3, 3] == 1 and labels[0, 0] == 0
    classes = [ClassInfo(1, "cow", "#ff0000", 1), ClassInfo(2, "silage", "#00ff00", 5)]
    labels = label_map([("cow", square), ("silage", band)], classes, (10, 10))
    assert labels[6, 4] == 2 and labels[3, 3] == 1
    assert palette(classes)[1].tolist() == [255, 0, 0] and palette(classes)[3].tolist() == [0, 0, 0]


def test_manifest_hash_covers_every_written_file(project, tmp_path):
    """Image lists are hashed with the export's root taken off their lines: the hash is the export's, not its place's."""
    manifest = export(project, tmp_path / "out", "semantic")
    out = tmp_path / "out"
    digest = hashlib.sha256()
    for name in sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()):
        data = (out / name).read_bytes()
        if name.endswith(".txt"):
            assert data.startswith(out.resolve().as_posix().encode() + b"/runs/")
            data = data.replace(out.resolve().as_posix().encode() + b"/", b"")
        if name != "manifest.json":
            digest.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    assert json.loads((out / "manifest.json").read_text())["content_hash"] == digest.hexdigest()
    assert manifest["content_hash"] == digest.hexdigest()
    again = export(project, tmp_path / "again", "semantic", paths="relative")
    assert again["content_hash"] == manifest["content_hash"]  # same project, same bytes
    assert (manifest["paths"], manifest["root"]) == ("absolute", out.resolve().as_posix())
    assert (again["paths"], again["root"]) == ("relative", None) and manifest["tool"] == "barnlab-export"


def _cancel_at(stage: str, after: int = 0):
    """A progress callback that cancels once ``stage`` has reached ``after`` items."""
    def progress(done, total, text):
        if text == stage and done == after:
            raise Cancelled("export")
    return progress


def test_failure_or_cancel_mid_export_leaves_no_folder(project, tmp_path):
    with pytest.raises(Cancelled):
        export(project, tmp_path / "out", "semantic", progress=_cancel_at("images and masks", 10))
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "keep.txt").write_text("old")
    with pytest.raises(InputError, match="not empty"):
        export(project, tmp_path / "out", "coco")
    (tmp_path / "out" / "keep.txt").unlink()
    earlier = export(project, tmp_path / "out", "semantic")
    with pytest.raises(Cancelled):
        export(project, tmp_path / "out", "coco", force=True, progress=_cancel_at("hashing", 5))
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    assert json.loads((tmp_path / "out" / "manifest.json").read_text()) == earlier
    export(project, tmp_path / "out", "coco", force=True)
    assert not (tmp_path / "out" / "runs").exists() and (tmp_path / "out" / "annotations.json").is_file()
    with pytest.raises(InputError, match="holds the project"):
        export(project, project.folder.parent, "coco", force=True)


def test_missing_image_fails_cleanly(tmp_path):
    with make_project(tmp_path / "p", {"a": 6}, size=(16, 16), images=False) as project:
        with pytest.raises(InputError, match="image is missing"):
            export(project, tmp_path / "out", "coco")
    assert not (tmp_path / "out").exists() and [p.name for p in tmp_path.iterdir()] == ["p"]


def test_hard_links_fall_back_to_copies(project, tmp_path, monkeypatch):
    import os

    def no_links(*_):
        raise OSError("cross-device link")

    monkeypatch.setattr(os, "link", no_links)
    export(project, tmp_path / "out", "coco")
    image = next((tmp_path / "out" / "images").rglob("*.png"))
    assert image.stat().st_nlink == 1
