"""COCO import: round trip through export, CVAT uncompressed RLE, polygons, matching and reporting."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.support.labeled_project import make_project
from labeling.errors import InputError
from labeling.export import export
from labeling.import_coco import import_coco
from labeling.project import Project
from labeling.run import FrameRef, Intrinsics, Run


def _mask_table(project) -> list[tuple]:
    return sorted((a.run, a.frame_index, a.class_name, a.mask().tobytes()) for a in project.annotations())


def test_export_then_import_into_a_fresh_project_is_pixel_identical(tmp_path):
    with make_project(tmp_path / "p", {"a": 15, "b": 10}, size=(48, 64), seed=2, labeled=0.7) as source:
        export(source, tmp_path / "coco", "coco")
        with Project.create(tmp_path / "fresh") as fresh:
            for info in source.runs():
                fresh.add_run(source.run(info.name))
            report = import_coco(fresh, tmp_path / "coco" / "annotations.json")
            assert report.imported == len(source.annotations()) > 20
            assert report.unmatched_images == [] and report.skipped == {} and report.unknown_categories == {}
            assert _mask_table(fresh) == _mask_table(source)
            assert {a.source for a in fresh.annotations()} == {"imported"}
            again = import_coco(fresh, tmp_path / "coco" / "annotations.json")
            assert again.imported == 0 and again.skipped == {"already in the project": report.imported}


def _uncompressed_counts(mask: np.ndarray) -> list[int]:
    """CVAT-style RLE: run lengths over the column-major pixels, starting with a (maybe empty) run of zeros."""
    flat = mask.flatten(order="F").astype(np.int8)
    edges = np.flatnonzero(np.diff(flat)) + 1
    bounds = np.concatenate([[0], edges, [flat.size]])
    counts = np.diff(bounds).tolist()
    return [0] + counts if flat[0] else counts


@pytest.fixture
def two_runs(tmp_path):
    """Runs ``a`` and ``b`` whose frames share file names (000000.png ...), so matching needs the run."""
    project = Project.create(tmp_path / "p")
    for name in ("a", "b"):
        refs = [FrameRef(i, 100.0 + i, tmp_path / "frames" / name / f"{i:06d}.png") for i in range(4)]
        project.add_run(Run(name, Intrinsics(40, 30, 30.0, 30.0, 20.0, 15.0), 1000.0, refs))
    yield project
    project.close()


def _coco(tmp_path: Path, images: list[dict], annotations: list[dict], categories=None) -> Path:
    path = tmp_path / "in.json"
    path.write_text(json.dumps({"images": images, "annotations": annotations,
                                "categories": categories or [{"id": 7, "name": "Cow"}, {"id": 9, "name": "horse"}]}))
    return path


def test_cvat_uncompressed_rle_and_polygons_are_imported(two_runs, tmp_path):
    mask = np.zeros((30, 40), bool)
    mask[3:12, 5:30] = True
    mask[20:28, 0:8] = True  # touches the first column, so the counts start with zeros
    square = [10.0, 10.0, 30.0, 10.0, 30.0, 25.0, 10.0, 25.0]
    path = _coco(tmp_path, [{"id": 1, "file_name": "task/b/000002.png", "width": 40, "height": 30}], [
        {"id": 1, "image_id": 1, "category_id": 7, "iscrowd": 1,
         "segmentation": {"counts": _uncompressed_counts(mask), "size": [30, 40]}},
        {"id": 2, "image_id": 1, "category_id": 7, "iscrowd": 0, "segmentation": [square]},
    ])
    report = import_coco(two_runs, path)
    assert report.imported == 2 and report.per_class == {"cow": 2}
    first, second = two_runs.annotations(run="b", frame_index=2)
    assert np.array_equal(first.mask(), mask)
    polygon = second.mask()
    assert abs(int(polygon.sum()) - 20 * 15) <= 20 + 15 + 1  # the square, up to its boundary pixels
    assert polygon[12:24, 12:29].all() and not polygon[:9].any() and not polygon[:, :9].any()
    assert two_runs.annotations(run="a") == []


def test_unmatched_images_unknown_categories_and_ambiguous_names_are_reported(two_runs, tmp_path):
    blob = {"counts": _uncompressed_counts(np.pad(np.ones((5, 5), bool), ((2, 23), (2, 33)))), "size": [30, 40]}
    images = [{"id": 1, "file_name": "elsewhere/999999.png", "width": 40, "height": 30},
              {"id": 2, "file_name": "000001.png", "width": 40, "height": 30},  # in both runs
              {"id": 3, "file_name": "a_000003.png", "width": 40, "height": 30},  # run prefix
              {"id": 4, "file_name": "a/000000.png", "width": 80, "height": 60}]  # wrong size
    annotations = [{"id": i, "image_id": image, "category_id": category, "segmentation": blob}
                   for i, (image, category) in enumerate([(1, 7), (2, 7), (3, 7), (3, 9), (3, 9), (4, 7)])]
    report = import_coco(two_runs, _coco(tmp_path, images, annotations))
    assert report.imported == 1 and len(two_runs.annotations(run="a", frame_index=3)) == 1
    assert report.unmatched_images == ["elsewhere/999999.png"]
    assert report.ambiguous_images == ["000001.png"]
    assert report.unknown_categories == {"horse": 2}
    assert report.skipped == {"image not matched": 2, "image size differs from the frame": 1}
    restricted = import_coco(two_runs, _coco(tmp_path, images[1:2], annotations[1:2]), run="b")
    assert restricted.imported == 1 and len(two_runs.annotations(run="b", frame_index=1)) == 1


def test_bad_files_name_the_problem(two_runs, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match="not a JSON file"):
        import_coco(two_runs, bad)
    bad.write_text(json.dumps({"images": []}))
    with pytest.raises(InputError, match="not a COCO instances file"):
        import_coco(two_runs, bad)
    with pytest.raises(InputError, match="missing"):
        import_coco(two_runs, tmp_path / "absent.json")


def test_round_trip_when_file_names_repeat_within_a_run(tmp_path):
    """Frames of one run in two folders with equal file names: the export prefixes the index, import still matches."""
    import cv2

    from labeling import masks

    project = Project.create(tmp_path / "p")
    refs = []
    for i in range(4):
        path = tmp_path / "frames" / f"cam{i % 2}" / f"{i // 2:06d}.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(path), np.full((30, 40, 3), 40 * i, np.uint8))
        refs.append(FrameRef(i, 10.0 + i, path))
    project.add_run(Run("a", Intrinsics(40, 30, 30.0, 30.0, 20.0, 15.0), 1000.0, refs))
    for i in range(4):
        mask = np.zeros((30, 40), bool)
        mask[i:i + 10, 3 * i:3 * i + 12] = True
        project.add_annotation("a", i, "cow", masks.encode(mask), "manual")
    export(project, tmp_path / "coco", "coco")
    names = [img["file_name"] for img in json.loads((tmp_path / "coco" / "annotations.json").read_text())["images"]]
    assert names == ["images/a/000000_000000.png", "images/a/000001_000000.png",
                     "images/a/000002_000001.png", "images/a/000003_000001.png"]
    with Project.create(tmp_path / "fresh") as fresh:
        fresh.add_run(project.run("a"))
        assert import_coco(fresh, tmp_path / "coco" / "annotations.json").imported == 4
        assert _mask_table(fresh) == _mask_table(project)
    project.close()


def test_invalid_segmentations_refuse_the_file_or_are_skipped_and_listed(two_runs, tmp_path):
    good = {"counts": _uncompressed_counts(np.pad(np.ones((4, 6), bool), ((3, 23), (5, 29)))), "size": [30, 40]}
    images = [{"id": 1, "file_name": "a/000001.png", "width": 40, "height": 30}]
    annotations = [{"id": 10, "image_id": 1, "category_id": 7, "segmentation": good},
                   {"id": 11, "image_id": 1, "category_id": 7, "segmentation": {"counts": [5, 20], "size": [30, 40]}},
                   {"id": 12, "image_id": 1, "category_id": 7, "segmentation": [[1, 1, 1e308, 1, 5, 5]]}]
    path = _coco(tmp_path, images, annotations)
    with pytest.raises(InputError, match="annotation 11 \\(image 1\\): RLE counts sum to 25, not the 40x30 frame's "
                                         "1200 pixels; nothing was imported"):
        import_coco(two_runs, path)
    assert two_runs.annotations() == []
    report = import_coco(two_runs, path, skip_invalid=True)
    assert report.imported == 1 and report.skipped == {"invalid segmentation": 2}
    assert report.invalid == ["annotation 11 (image 1): RLE counts sum to 25, not the 40x30 frame's 1200 pixels",
                              "annotation 12 (image 1): polygon point (1e+308, 1) lies far outside the 40x30 frame"]
    assert two_runs.annotations(run="a", frame_index=1)[0].area == 24


def test_repeated_ids_and_missing_fields_refuse_the_file(two_runs, tmp_path):
    image = {"id": 1, "file_name": "a/000001.png", "width": 40, "height": 30}
    ann = {"id": 1, "image_id": 1, "category_id": 7, "segmentation": [[1, 1, 20, 1, 20, 20]]}
    for images, annotations, categories, problem in [
            ([image, {**image, "file_name": "a/000002.png"}], [ann], None, "image id 1 is given to more than one image"),
            ([image], [ann], [{"id": 7, "name": "cow"}, {"id": 7, "name": "silage"}],
             "category id 7 is given to more than one category"),
            ([{"file_name": "a/000001.png"}], [ann], None, r"images\[0\] has no 'id'"),
            ([image], [{**ann, "image_id": [1]}], None, r"annotations\[0\] has 'image_id' \[1\], not a number"),
            ([image], [{"id": 1, "category_id": 7}], None, r"annotations\[0\] has no 'image_id'"),
            ([image, 5], [ann], None, r"images\[1\] is not an object")]:
        with pytest.raises(InputError, match=problem):
            import_coco(two_runs, _coco(tmp_path, images, annotations, categories))
    assert two_runs.annotations() == []
    # repeated annotation ids place nothing wrongly (annotations name their image): both are imported
    second = {**ann, "segmentation": [[21, 1, 39, 1, 39, 20]]}
    assert import_coco(two_runs, _coco(tmp_path, [image], [ann, second])).imported == 2
