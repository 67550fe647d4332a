"""The semantic pre-labeler through real onnxruntime sessions on tiny ONNX test doubles.

The test double (:func:`doubles.semantic.semantic_test_double`) is a 1×1 convolution
with identity weights: its logits are the ImageNet-normalised R, G, B channels, so the
label of a pixel is the arg-max of its normalised colour (red -> channel 0, green -> 1, blue -> 2).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.support.doubles.semantic import BLUE, CLASSES, GREEN, RED, semantic_test_double
from labeling.demo import DemoScene, render_frame
from labeling.demo.scene import FIRST_COW
from labeling.errors import Cancelled, InputError
from labeling.prelabel import IMAGENET_MEAN, IMAGENET_STD, PrelabelCancelled, SemanticModel, instances, prelabel
from labeling.project import Project
from labeling.run import FrameRef, Intrinsics, Run


def blocks_image(height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """An RGB image of red, green and blue blocks and the label map the double must give for it."""
    image = np.zeros((height, width, 3), np.uint8)
    image[:] = RED
    image[height // 4: 3 * height // 4, width // 8: width // 2] = GREEN
    image[height // 3:, 5 * width // 8:] = BLUE
    normalised = (image / 255.0 - IMAGENET_MEAN) / IMAGENET_STD
    return image, np.argmax(normalised, axis=2).astype(np.uint8)


def agreement(a: np.ndarray, b: np.ndarray) -> float:
    return float((a == b).mean())


def test_predict_dynamic_size_is_exact(tmp_path):
    model = SemanticModel(semantic_test_double(tmp_path / "m.onnx"))
    image, expected = blocks_image(61, 83)
    labels = model.predict(image)
    assert labels.dtype == np.uint8 and labels.shape == (61, 83)
    assert np.array_equal(labels, expected)
    assert set(np.unique(labels)) == {0, 1, 2}


@pytest.mark.parametrize("height,width", [(48, 64), (97, 131), (30, 200)])
def test_predict_resizes_to_fixed_input_and_back(tmp_path, height, width):
    model = SemanticModel(semantic_test_double(tmp_path / "m.onnx", input_shape=(1, 3, 40, 56), pool=True))
    assert model.input_size == (40, 56)
    image, expected = blocks_image(height, width)
    labels = model.predict(image)
    assert labels.shape == (height, width)
    # only block borders may differ after the down- and up-sampling
    assert agreement(labels, expected) > 0.93
    for index in (0, 1, 2):
        inter = np.logical_and(labels == index, expected == index).sum()
        assert inter / np.logical_or(labels == index, expected == index).sum() > 0.85


def test_input_size_from_json_overrides_dynamic_model(tmp_path):
    model = SemanticModel(semantic_test_double(tmp_path / "m.onnx", input_size=[32, 32]))
    assert model.input_size == (32, 32)
    image, expected = blocks_image(64, 96)
    assert agreement(model.predict(image), expected) > 0.95


def test_wrong_input_rank_names_the_model(tmp_path):
    path = semantic_test_double(tmp_path / "rank3.onnx", input_shape=(3, "H", "W"))
    with pytest.raises(InputError) as err:
        SemanticModel(path)
    assert err.value.path == path and "[1, 3, H, W]" in err.value.problem


def test_missing_json_names_the_json(tmp_path):
    path = semantic_test_double(tmp_path / "m.onnx")
    path.with_suffix(".json").unlink()
    with pytest.raises(InputError) as err:
        SemanticModel(path)
    assert err.value.path == tmp_path / "m.json" and "missing" in err.value.problem


def test_class_count_mismatch_is_reported(tmp_path):
    path = semantic_test_double(tmp_path / "m.onnx", classes=["background", "cow"])
    with pytest.raises(InputError) as err:
        SemanticModel(path).predict(blocks_image(20, 20)[0])
    assert err.value.path == path


def test_not_an_onnx_file(tmp_path):
    path = tmp_path / "junk.onnx"
    path.write_bytes(b"not a model")
    path.with_suffix(".json").write_text(json.dumps({"classes": CLASSES}))
    with pytest.raises(InputError) as err:
        SemanticModel(path)
    assert err.value.path == path


def test_instances_splits_components_and_drops_specks():
    mask = np.zeros((40, 60), bool)
    mask[5:20, 5:20] = True
    mask[25:35, 30:55] = True
    mask[2, 50] = True
    parts = instances(mask)
    assert [int(p.sum()) for p in parts] == [250, 225]
    assert not np.logical_and(parts[0], parts[1]).any()


def test_instances_with_depth_cut_along_steps_and_keep_holes_and_flat_masks():
    mask = np.zeros((40, 60), bool)
    mask[5:35, 5:55] = True
    depth = np.full(mask.shape, 2000, np.uint16)
    depth[:, 30:] = 2200  # a 10 % step between two halves that touch
    depth[10:14, 10:14] = 0  # unmeasured pixels go to the instance around them
    parts = instances(mask, depth=depth)
    left = mask.copy()
    left[:, 30:] = False
    assert sorted(_iou(p, left) for p in parts) == [0.0, 1.0] and not (parts[0] & parts[1]).any()
    assert parts[0].sum() + parts[1].sum() == mask.sum()
    assert [int(p.sum()) for p in instances(mask, depth=np.full(mask.shape, 2000, np.uint16))] == [1500]
    assert [int(p.sum()) for p in instances(mask, depth=np.zeros(mask.shape, np.uint16))] == [1500]


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.logical_and(a, b).sum() / np.logical_or(a, b).sum())


def _touching_cows(labels: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """The one connected part of the cow map holding more than one cow (500+ pixels each), and those cows."""
    count, blob = cv2.connectedComponents((labels >= FIRST_COW).astype(np.uint8), connectivity=8)
    found = []
    for b in range(1, count):
        ids, sizes = np.unique(labels[blob == b], return_counts=True)
        cows = [int(v) for v, n in zip(ids, sizes) if v >= FIRST_COW and n >= 500]
        if len(cows) > 1:
            found.append((blob == b, cows))
    assert len(found) == 1
    return found[0]


def test_instances_with_depth_separate_touching_demo_cows():
    """Frames 0-42 of the demo: two cows touch at the left; the class map is the exact cow labels.

    Measured (large frames 0-42): connected components count the two as 1 (count error 43 over the 43
    frames), depth-split instances as 2 in 29 frames (error 14). Up to frame 15 each cow is one instance
    with IoU 0.62-0.77 (connected components: 0.43-0.57); from frame 19 on the cow behind is mostly seen
    in fragments between the front cow's legs and is not recovered (IoU 0.13-0.48).
    """
    scene = DemoScene.build(0)
    errors = {"components": 0, "depth": 0}
    for index in range(0, 43, 3):
        frame = render_frame(scene, index, "large")
        cows = frame.labels >= FIRST_COW
        blob, touching = _touching_cows(frame.labels)
        for method, parts in (("components", instances(cows)), ("depth", instances(cows, depth=frame.depth))):
            inside = [p for p in parts if np.count_nonzero(p & blob) > 0.5 * p.sum()]
            errors[method] += abs(len(inside) - len(touching))
            if method == "depth" and index <= 15:
                assert len(inside) == 2, index
                assert all(max(_iou(p, frame.labels == cow) for p in inside) > 0.6 for cow in touching), index
    assert errors["depth"] < errors["components"]


@pytest.fixture
def colour_project(tmp_path):
    """A project with one run of three frames: two green 'cows' and a blue 'silage' strip on red."""
    folder = tmp_path / "frames"
    folder.mkdir()
    refs = []
    for index in range(3):
        image = np.zeros((60, 80, 3), np.uint8)
        image[:] = RED
        image[10:30, 5 + index * 2: 25 + index * 2] = GREEN
        image[10:30, 40:60] = GREEN
        image[45:, :] = BLUE
        path = folder / f"{index}.png"
        cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        refs.append(FrameRef(index, float(index), path, labeling=index != 1))
    project = Project.create(tmp_path / "project")
    project.add_run(Run("r", Intrinsics(80, 60, 50.0, 50.0, 40.0, 30.0), 1000.0, refs))
    yield project
    project.close()


def test_prelabel_stores_instances_and_static_classes(colour_project, tmp_path):
    path = semantic_test_double(tmp_path / "m.onnx")
    calls = []
    done = prelabel(colour_project, "r", path, progress=lambda d, t, s: calls.append((d, t)))
    assert done.stored == 2 * 3  # frames 0 and 2 (labeling frames): two cows and one silage each
    assert done.replaced == 0 and done.skipped == []
    assert calls[-1] == (2, 2)
    stored = colour_project.annotations("r")
    assert {a.frame_index for a in stored} == {0, 2}
    assert all(a.source == "model" and a.prompts["model"] == "m.onnx" for a in stored)
    cows = [a for a in stored if a.class_name == "cow" and a.frame_index == 2]
    assert sorted(a.area for a in cows) == [400, 400]
    silage = [a for a in stored if a.class_name == "silage"]
    assert [a.area for a in silage] == [15 * 80, 15 * 80]


def test_prelabel_splits_touching_instances_along_depth_in_a_project_with_depth(tmp_path):
    """Two green 'cows' overlap in colour (one blob) but stand 1 m apart in depth: stored as two instances."""
    folder = tmp_path / "frames"
    folder.mkdir()
    image = np.zeros((60, 80, 3), np.uint8)
    image[:] = RED
    image[10:40, 10:70] = GREEN
    depth = np.full((60, 80), 8000, np.uint16)  # 8 m at 1000 units per metre
    depth[10:40, 10:35] = 2000
    depth[10:40, 35:70] = 3000
    depth[20, 50] = 0  # an unmeasured speck inside the far cow
    cv2.imwrite(str(folder / "0.png"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    cv2.imwrite(str(folder / "0_depth.png"), depth)
    project = Project.create(tmp_path / "project")
    try:
        project.add_run(Run("r", Intrinsics(80, 60, 50.0, 50.0, 40.0, 30.0), 1000.0,
                            [FrameRef(0, 0.0, folder / "0.png", folder / "0_depth.png", 0.0)]))
        assert prelabel(project, "r", semantic_test_double(tmp_path / "m.onnx")).stored == 2
        cows = sorted((a for a in project.annotations("r") if a.class_name == "cow"), key=lambda a: a.area)
        near, far = np.zeros((60, 80), bool), np.zeros((60, 80), bool)
        near[10:40, 10:35], far[10:40, 35:70] = True, True
        assert _iou(cows[0].mask(), near) > 0.9 and _iou(cows[1].mask(), far) > 0.9
        assert cows[1].mask()[20, 50]  # the speck goes to the instance around it
        assert np.count_nonzero(cows[0].mask() | cows[1].mask()) == 30 * 60  # the cut line is not lost
    finally:
        project.close()


def test_prelabel_twice_replaces_model_masks_and_keeps_a_persons(colour_project, tmp_path):
    path = semantic_test_double(tmp_path / "m.onnx")
    prelabel(colour_project, "r", path)
    first = {a.id for a in colour_project.annotations("r")}
    again = prelabel(colour_project, "r", path)
    assert (again.stored, again.replaced) == (6, 6)
    stored = colour_project.annotations("r")
    assert len(stored) == 6 and not first & {a.id for a in stored}
    person = np.zeros((60, 80), bool)
    person[10:30, 5:25] = True
    manual = colour_project.add_annotation("r", 0, "cow", person, "manual")
    drafted = colour_project.add_annotation("r", 2, "silage", person, "propagated")
    kept = prelabel(colour_project, "r", path)
    assert kept.skipped == [(0, "cow")] and kept.stored == 1 + 3  # frame 0 silage, frame 2 everything
    cows_0 = colour_project.annotations("r", 0, "cow")
    assert manual in cows_0 and len(cows_0) == 3  # the earlier model cows of frame 0 are left alone too
    assert drafted in colour_project.annotations("r", 2, "silage")  # not a model mask: kept by default
    forced = prelabel(colour_project, "r", path, overwrite=True)
    assert forced.skipped == [] and forced.replaced == 2 + 1 + 3 + 1  # frame 0 cows, silage; frame 2 all + draft
    assert [a.source for a in colour_project.annotations("r", 0, "cow")].count("model") == 2
    assert manual in colour_project.annotations("r", 0, "cow")
    assert drafted not in colour_project.annotations("r", 2)


def test_prelabel_replace_is_one_transaction_per_frame(colour_project, tmp_path):
    """A failure while the new masks of a frame are inserted leaves that frame's old masks in place."""
    import sqlite3

    from labeling.project import DB_NAME

    path = semantic_test_double(tmp_path / "m.onnx")
    prelabel(colour_project, "r", path)
    before = colour_project.annotations("r", 2)
    db = sqlite3.connect(colour_project.folder / DB_NAME)
    db.execute("CREATE TRIGGER crash_double BEFORE INSERT ON annotations"  # fails after frame 2's cows are in
               " WHEN NEW.class_id = (SELECT id FROM classes WHERE name = 'silage')"
               " AND NEW.frame_id = (SELECT id FROM frames WHERE idx = 2)"
               " BEGIN SELECT RAISE(ABORT, 'simulated crash'); END")
    db.commit()
    db.close()
    with pytest.raises(sqlite3.DatabaseError, match="simulated crash"):
        prelabel(colour_project, "r", path)
    assert colour_project.annotations("r", 2) == before
    assert len(colour_project.annotations("r", 0)) == 3  # frame 0 was replaced, in its own transaction


def test_cancelled_prelabel_keeps_the_frames_done_and_says_how_many(colour_project, tmp_path):
    path = semantic_test_double(tmp_path / "m.onnx")

    def cancel_at_third(done, total, text):
        if done == 2:
            raise Cancelled("prelabel")

    with pytest.raises(PrelabelCancelled) as stopped:
        prelabel(colour_project, "r", path, frames=[0, 1, 2], progress=cancel_at_third)
    assert str(stopped.value) == "prelabel cancelled; the 2 of 3 frames done are kept (6 masks)"
    assert (stopped.value.frames_done, stopped.value.done.stored) == (2, 6)
    assert {a.frame_index for a in colour_project.annotations("r")} == {0, 1}
    assert len(colour_project.annotations("r", 1)) == 3

    def interrupt_at_second(done, total, text):
        if done == 1:
            raise KeyboardInterrupt

    with pytest.raises(PrelabelCancelled, match="the 1 of 3 frames done are kept"):
        prelabel(colour_project, "r", path, frames=[2, 0, 1], progress=interrupt_at_second)
    assert {a.frame_index for a in colour_project.annotations("r")} == {0, 1, 2}


def test_prelabel_rejects_unknown_class_names(colour_project, tmp_path):
    path = semantic_test_double(tmp_path / "m.onnx", classes=["background", "cow", "hay"])
    with pytest.raises(InputError) as err:
        prelabel(colour_project, "r", path, frames=[0])
    assert err.value.path == tmp_path / "m.json" and "hay" in err.value.problem
    assert colour_project.annotations("r") == []


def test_cli_prelabel_frame_list(colour_project, tmp_path):
    path = semantic_test_double(tmp_path / "m.onnx")
    result = subprocess.run([sys.executable, "-m", "app.cli", "prelabel", str(colour_project.folder), "--run", "r",
                             "--model-file", str(path), "--frames", "1"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "3 masks" in result.stdout
    assert {a.frame_index for a in colour_project.annotations("r")} == {1}
    colour_project.add_annotation("r", 1, "cow", np.ones((60, 80), bool), "manual")
    result = subprocess.run([sys.executable, "-m", "app.cli", "prelabel", str(colour_project.folder), "--run", "r",
                             "--model-file", str(path), "--frames", "1"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "stored 1 masks, replacing 1 earlier" in result.stdout
    assert "skipped 1 class(es) on 1 frame(s)" in result.stdout
    assert len(colour_project.annotations("r", 1)) == 1 + 2 + 1  # the person's cow, the first run's cows, silage


def test_cli_prelabel_missing_json_is_one_line_error(colour_project, tmp_path):
    path = semantic_test_double(tmp_path / "m.onnx")
    path.with_suffix(".json").unlink()
    result = subprocess.run([sys.executable, "-m", "app.cli", "prelabel", str(colour_project.folder), "--run", "r",
                             "--model-file", str(path)], capture_output=True, text=True)
    assert result.returncode == 1
    assert result.stderr.strip().count("\n") == 0 and "m.json" in result.stderr


def test_missing_model_file_names_the_model(tmp_path):
    with pytest.raises(InputError) as err:
        SemanticModel(tmp_path / "absent.onnx")
    assert err.value.path == tmp_path / "absent.onnx" and "missing" in err.value.problem
