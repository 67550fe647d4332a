"""A semantic segmentation ONNX test double for the pre-labeler: logits are the normalised R, G, B channels."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper

CLASSES = ["background", "cow", "silage"]
RED, GREEN, BLUE = (220, 30, 30), (30, 200, 40), (20, 40, 210)  # RGB colours the double labels as CLASSES[0, 1, 2]


def semantic_test_double(path: Path, classes=CLASSES, input_shape=(1, 3, "H", "W"), pool: bool = False,
                         input_size: list[int] | None = None) -> Path:
    """Write ``path`` (.onnx) and its class JSON: identity 1×1 conv, optionally followed by 2×2 average pooling."""
    weight = helper.make_tensor("w", TensorProto.FLOAT, [3, 3, 1, 1], np.eye(3, dtype=np.float32).ravel())
    nodes, conv_input = [], "image"
    if len(input_shape) == 3:
        axes = helper.make_tensor("axes", TensorProto.INT64, [1], [0])
        nodes.append(helper.make_node("Unsqueeze", ["image", "axes"], ["batched"]))
        conv_input, initializers = "batched", [weight, axes]
    else:
        initializers = [weight]
    nodes.append(helper.make_node("Conv", [conv_input, "w"], ["conv" if pool else "logits"]))
    if pool:
        nodes.append(helper.make_node("AveragePool", ["conv"], ["logits"], kernel_shape=[2, 2], strides=[2, 2]))
    graph = helper.make_graph(
        nodes, "semantic_test_double",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, list(input_shape))],
        [helper.make_tensor_value_info("logits", TensorProto.FLOAT, [1, 3, None, None])], initializers)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.save(model, path)
    meta = {"classes": list(classes)}
    if input_size:
        meta["input_size"] = input_size
    path.with_suffix(".json").write_text(json.dumps(meta))
    return path
