"""The README's "Training on an export" round trip, in miniature: export, train, ONNX, ``barnlab prelabel``.

The "network" is a per-pixel linear classifier (a 1×1 convolution with bias)
fitted by least squares on the exported training list, fed the way the README
says training and ``prelabel`` feed a model: RGB scaled to 0-1 and normalised
with the ImageNet mean and std. Its class file is written from ``classes.json``
as the README shows. Pre-labeling a project without annotations must then give
back the exported masks.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper
from PIL import Image

from app.cli import main
from tests.support.labeled_project import make_project
from labeling.compositing import label_map
from labeling.project import Project

IMAGENET_MEAN, IMAGENET_STD = np.array([0.485, 0.456, 0.406]), np.array([0.229, 0.224, 0.225])


def _features(rgb: np.ndarray) -> np.ndarray:
    """N×4: normalised R, G, B and 1 (the bias) per pixel."""
    normalised = (rgb.reshape(-1, 3) / 255.0 - IMAGENET_MEAN) / IMAGENET_STD
    return np.hstack([normalised, np.ones((len(normalised), 1))])


def _train(list_file: Path, classes: int) -> np.ndarray:
    """classes×4 least-squares weights from one-hot mask targets of every listed image."""
    features, targets = [], []
    for line in list_file.read_text(encoding="utf-8").splitlines():
        image = Path(line)
        with Image.open(image) as rgb, Image.open(image.parent.parent / "masks" / image.name) as mask:
            features.append(_features(np.asarray(rgb.convert("RGB"), np.float64)))
            targets.append(np.eye(classes)[np.asarray(mask).ravel()])
    weights, *_ = np.linalg.lstsq(np.vstack(features), np.vstack(targets), rcond=None)
    return weights.T


def _save_onnx(path: Path, weights: np.ndarray) -> None:
    """The classifier as a model taking [1, 3, H, W] normalised RGB and returning logits [1, C, H, W]."""
    count = len(weights)
    conv = helper.make_tensor("w", TensorProto.FLOAT, [count, 3, 1, 1], weights[:, :3].astype(np.float32).ravel())
    bias = helper.make_tensor("b", TensorProto.FLOAT, [count], weights[:, 3].astype(np.float32))
    graph = helper.make_graph([helper.make_node("Conv", ["image", "w", "b"], ["logits"])], "pixel_classifier",
                              [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, "H", "W"])],
                              [helper.make_tensor_value_info("logits", TensorProto.FLOAT, [1, count, "H", "W"])],
                              [conv, bias])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.save(model, path)


def test_a_model_trained_on_a_fold_prelabels_the_frames_back(tmp_path, capsys):
    with make_project(tmp_path / "p", {"alley": 16}, size=(40, 56), seed=7, labeled=1.0) as project:
        expected = {i: label_map(project.annotations("alley", i), project.classes(), (40, 56)) for i in range(16)}
        run = project.run("alley")
    assert main(["split", str(tmp_path / "p"), "--name", "cv", "--folds", "2"]) == 0
    assert main(["export", str(tmp_path / "p"), str(tmp_path / "out"), "--format", "semantic", "--split", "cv"]) == 0
    table = json.loads((tmp_path / "out" / "classes.json").read_text())
    _save_onnx(tmp_path / "model.onnx", _train(tmp_path / "out" / "folds" / "0" / "train.txt", len(table)))
    (tmp_path / "model.json").write_text(json.dumps({"classes": [c["name"] for c in table]}))  # as the README does

    with Project.create(tmp_path / "fresh") as fresh:  # the default classes, as in the exported project
        fresh.add_run(run)
    capsys.readouterr()
    assert main(["prelabel", str(tmp_path / "fresh"), "--run", "alley", "--model-file", str(tmp_path / "model.onnx"),
                 "--frames", "all"]) == 0
    with Project.open(tmp_path / "fresh") as fresh:
        agree = [np.mean(label_map(fresh.annotations("alley", i), fresh.classes(), (40, 56)) == expected[i])
                 for i in range(16)]
    assert min(agree) > 0.9 and np.mean(agree) > 0.95, agree
