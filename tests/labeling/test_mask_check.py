"""Masks are checked against their frame before pycocotools sees them, and the store refuses any that do not fit."""

from __future__ import annotations

import json
import sqlite3

import numpy as np
import pytest
from pycocotools import mask as coco_mask

from labeling import masks
from labeling.errors import BarnlabError
from labeling.mask_check import MaskError, checked_mask, compressed_counts, polygon_mask
from labeling.project import Project
from labeling.run import FrameRef, Intrinsics, Run

H, W = 24, 32


def random_masks(count: int = 60) -> list[np.ndarray]:
    rng = np.random.default_rng(3)
    found = [np.zeros((H, W), bool), np.ones((H, W), bool)]
    for i in range(count):
        if i % 2:
            found.append(rng.random((H, W)) < rng.random())
        else:
            mask = np.zeros((H, W), bool)
            mask[rng.integers(0, H):rng.integers(0, H + 1), rng.integers(0, W):] = True
            found.append(mask)
    return found


def test_compressed_counts_read_back_what_pycocotools_wrote():
    for mask in random_masks():
        rle = masks.encode(mask)
        runs = compressed_counts(rle["counts"], H * W)
        assert sum(runs) == H * W and sum(runs[1::2]) == mask.sum()
        runs = runs.tolist()
        again = coco_mask.frPyObjects({"size": [H, W], "counts": runs}, H, W)
        assert again["counts"].decode() == rle["counts"]
        assert checked_mask(rle, H, W) == (rle, int(mask.sum()))
        assert checked_mask({"size": [H, W], "counts": runs}, H, W) == (rle, int(mask.sum()))
    big = np.zeros((1080, 1920), bool)  # runs of up to 2 M pixels: counts of five chunks, large negative deltas
    big[500:, 1700:] = True
    big[3, 3] = True
    rle = masks.encode(big)
    runs = compressed_counts(rle["counts"], big.size).tolist()
    assert runs == [3 * 1080 + 3, 1, 1700 * 1080 + 500 - (3 * 1080 + 4)] + [580, 500] * 219 + [580]


@pytest.mark.parametrize("counts, problem", [
    ("!!!!garbage~~~~", "not a COCO RLE character"),
    ("PP", "ends in the middle of a count"),
    ("0", "sum to 0, not the 32x24 frame's 768 pixels"),
    ("Y" * 40 + "0", "a count too long to be one"),
    ("0" * 6000, "6000 characters is too long for 768 pixels"),
    ([10, 20, 30], "sum to 60"),
    ([10, -20, 778], "-20, outside 0..4294967295"),
    ([10, 10 ** 12], "1000000000000, outside"),
    ([1.5, 766.5], "1.5, not a whole number"),
    ([True, 767], "True, not a whole number"),
    ("not a list", "not a COCO RLE character"),
    (7, "must be a string or a list"),
])
def test_malformed_rle_is_refused(counts, problem):
    with pytest.raises(MaskError, match=problem.replace(".", r"\.")):
        checked_mask({"size": [H, W], "counts": counts}, H, W)


def test_compressed_counts_that_overflow_a_run_are_refused():
    # a valid string for counts [5, 2**32 + 3]: the second count does not fit pycocotools' uint32
    too_big = coco_mask.frPyObjects({"size": [H, W], "counts": [5, 2 ** 31, 2 ** 31]}, H, W)["counts"].decode()
    with pytest.raises(MaskError, match="sum to 4294967301"):
        checked_mask({"size": [H, W], "counts": too_big}, H, W)


def test_size_and_shape_must_be_the_frames():
    rle = masks.encode(np.ones((H, W), bool))
    with pytest.raises(MaskError, match=r"RLE size \[32, 24\] is not the frame's \[24, 32\]"):
        checked_mask({**rle, "size": [W, H]}, H, W)
    with pytest.raises(MaskError, match="needs 'size' and 'counts'"):
        checked_mask({"counts": rle["counts"]}, H, W)
    with pytest.raises(MaskError, match="mask of shape 24x32 on a 32x24 frame"):
        checked_mask(np.ones((W, H), bool), H, W)


def test_polygons_are_checked_before_pycocotools_rasterises_them():
    square = [4.0, 4.0, 20.0, 4.0, 20.0, 16.0, 4.0, 16.0]
    rle, area = polygon_mask([square], H, W)
    direct = coco_mask.merge(coco_mask.frPyObjects([square], H, W))
    assert rle["counts"] == direct["counts"].decode() and area == int(coco_mask.area(direct)) > 150
    assert polygon_mask([[-30.0, -20.0, 60.0, -20.0, 60.0, 45.0]], H, W)[1] > 0  # beyond the edges, but near
    for polygon, problem in [([4, 4, 1e308, 4, 20, 16], r"\(1e\+308, 4\) lies far outside the 32x24 frame"),
                             ([4, 4, -1e308, 4, 20, 16], "far outside"),
                             ([4, 4, float("nan"), 4, 20, 16], r"\(nan, 4\) is not finite"),
                             ([4, 4, 20, float("inf"), 20, 16], "is not finite"),
                             ([4, 4, 20, 4], "at least 6 numbers"),
                             ([4, 4, 20, 4, 20, 16, 3], "even count"),
                             ([4, 4, "x", 4, 20, 16], "other than numbers"),
                             ([0, 0, 60, 0, 0, 45] * 20, "outlines of .* pixels are longer")]:
        with pytest.raises(MaskError, match=problem):
            polygon_mask([polygon], H, W)
    with pytest.raises(MaskError, match="neither an RLE nor a list of polygons"):
        polygon_mask("abc", H, W)


@pytest.fixture
def project(tmp_path):
    with Project.create(tmp_path / "p") as project:
        refs = [FrameRef(i, float(i), tmp_path / f"{i}.png") for i in range(3)]
        project.add_run(Run("r", Intrinsics(W, H, 30.0, 30.0, W / 2, H / 2), 1000.0, refs))
        yield project


def rows(project) -> list[tuple]:
    return sqlite3.connect(project.folder / "barnlab.sqlite").execute("SELECT * FROM annotations").fetchall()


def test_the_store_refuses_a_mask_that_does_not_fit_its_frame_from_any_caller(project):
    good = project.add_annotation("r", 1, "cow", np.eye(H, W, dtype=bool), "manual")
    before = rows(project)
    garbage = {"size": [H, W], "counts": "!!!!garbage~~~~"}
    with pytest.raises(MaskError, match="run 'r' frame 0: compressed RLE holds '!'"):
        project.add_annotation("r", 0, "cow", garbage, "imported")
    with pytest.raises(MaskError, match="run 'r' frame 2: RLE counts sum to 60"):
        project.add_annotations([("r", 0, "cow", masks.encode(np.ones((H, W), bool)), "imported", {}),
                                 ("r", 2, "cow", {"size": [H, W], "counts": [10, 20, 30]}, "imported", {})])
    with pytest.raises(MaskError, match="mask of shape 64x48 on a 32x24 frame"):
        project.replace_annotations("r", 1, ["cow"], ["manual"], [("cow", np.ones((48, 64), bool), "model", {})])
    with pytest.raises(MaskError, match="run 'r' frame 1: RLE counts hold -1"):
        project.update_annotation(good.id, {"size": [H, W], "counts": [-1, H * W + 1]})
    with pytest.raises(MaskError, match="RLE size"):
        project.restore_annotation(type(good)(**{**good.__dict__, "id": 99, "rle": {"size": [1, 1], "counts": [1]}}))
    assert rows(project) == before and project.integrity_check() == "ok"
    uncompressed = {"size": [H, W], "counts": [5, 10, H * W - 15]}
    stored = project.add_annotation("r", 0, "cow", uncompressed, "imported")
    assert stored.area == 10 and isinstance(stored.rle["counts"], str) and stored.mask().sum() == 10


def test_a_legacy_undecodable_mask_names_the_way_out(project):
    db = sqlite3.connect(project.folder / "barnlab.sqlite")
    db.execute("INSERT INTO annotations (frame_id, class_id, rle, area, source, prompts, created, updated)"
               " VALUES (1, 1, ?, 30800000, 'imported', '{}', 0, 0)",
               (json.dumps({"size": [H, W], "counts": "!!!!garbage~~~~"}),))
    db.commit()
    (annotation,) = project.annotations("r", 0)
    with pytest.raises(BarnlabError, match="mask cannot be decoded .*`barnlab annotations PROJECT --run R"):
        annotation.mask()
