"""Tiny ONNX test doubles with exactly the input/output names and shapes of the SAM export contracts.

Encoders fill every output with the mean of their input tensor, so a test can
check the host's preprocessing. Decoders draw a disk of radius ``RADIUS`` (in
SAM's 1024-pixel frame) into their low-res logits around the mean of the points
labelled 1, 2 or 3 (a click, or a box's centre), so a test can check the
coordinate transforms and the host's post-processing. Like the real exports, the
SAM 1 decoder bakes segment-anything 1.0's example crop into its ``masks`` output
and the SAM 2 decoder appends the padding point itself.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

RADIUS = 40.0
SAM2_IOU = [0.1, 0.8, 0.2]  # the double's second mask is the disk; the others are empty
SAM1_IOU = [0.95, 0.1, 0.8, 0.2]  # mask 0 (single-mask answer) covers everything, mask 2 is the disk
FLOAT = TensorProto.FLOAT


def _const(name: str, value) -> onnx.NodeProto:
    return helper.make_node("Constant", [], [name], value=numpy_helper.from_array(np.asarray(value), name))


def _save(nodes, inputs, outputs, path: Path) -> Path:
    graph = helper.make_graph(nodes, path.stem.replace(".", "_"), inputs, outputs)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def _mean_filled(input_name: str, outputs: dict[str, list[int]]) -> list[onnx.NodeProto]:
    nodes = [helper.make_node("Cast", [input_name], ["as_double"], to=TensorProto.DOUBLE),
             helper.make_node("ReduceMean", ["as_double"], ["mean_double"], keepdims=0),
             helper.make_node("Cast", ["mean_double"], ["mean"], to=FLOAT)]
    for name, shape in outputs.items():
        nodes += [_const(f"{name}_shape", np.array(shape, np.int64)),
                  helper.make_node("Expand", ["mean", f"{name}_shape"], [name])]
    return nodes


def sam1_encoder(path: Path, preprocess: bool) -> Path:
    """SAM 1 encoder double: ``input_image`` [H, W, 3] (preprocess inside) or [1, 3, 1024, 1024]."""
    shape = ["height", "width", 3] if preprocess else [1, 3, 1024, 1024]
    outputs = {"image_embeddings": [1, 256, 64, 64]}
    return _save(_mean_filled("input_image", outputs), [helper.make_tensor_value_info("input_image", FLOAT, shape)],
                 [helper.make_tensor_value_info(n, FLOAT, s) for n, s in outputs.items()], path)


def sam2_encoder(path: Path) -> Path:
    outputs = {"high_res_feats_0": [1, 32, 256, 256], "high_res_feats_1": [1, 64, 128, 128],
               "image_embed": [1, 256, 64, 64]}
    return _save(_mean_filled("image", outputs), [helper.make_tensor_value_info("image", FLOAT, [1, 3, 1024, 1024])],
                 [helper.make_tensor_value_info(n, FLOAT, s) for n, s in outputs.items()], path)


def _centre_nodes(coords: str = "point_coords", labels: str = "point_labels") -> list[onnx.NodeProto]:
    """cx, cy: mean of the points' coordinates over points whose label is >= 1."""
    return [
        _const("ax0", np.array([0], np.int64)), _const("ax1", np.array([1], np.int64)),
        _const("half", np.array(0.5, np.float32)), _const("i0", np.array(0, np.int64)),
        _const("i1", np.array(1, np.int64)),
        helper.make_node("Squeeze", [coords, "ax0"], ["coords"]),
        helper.make_node("Squeeze", [labels, "ax0"], ["labels"]),
        helper.make_node("Greater", ["labels", "half"], ["is_fg"]),
        helper.make_node("Cast", ["is_fg"], ["weight"], to=FLOAT),
        helper.make_node("Unsqueeze", ["weight", "ax1"], ["weight_col"]),
        helper.make_node("Mul", ["coords", "weight_col"], ["weighted"]),
        helper.make_node("ReduceSum", ["weighted", "ax0"], ["total"], keepdims=0),
        helper.make_node("ReduceSum", ["weight", "ax0"], ["count"], keepdims=0),
        helper.make_node("Div", ["total", "count"], ["centre"]),
        helper.make_node("Gather", ["centre", "i0"], ["cx"]),
        helper.make_node("Gather", ["centre", "i1"], ["cy"]),
    ]


def _disk_nodes(xs: str, ys: str, out: str) -> list[onnx.NodeProto]:
    """out[y, x] = RADIUS² - (xs[x] - cx)² - (ys[y] - cy)²."""
    return [
        _const("r2", np.array(RADIUS ** 2, np.float32)),
        helper.make_node("Sub", [xs, "cx"], ["dx"]), helper.make_node("Mul", ["dx", "dx"], ["dx2"]),
        helper.make_node("Sub", [ys, "cy"], ["dy"]), helper.make_node("Mul", ["dy", "dy"], ["dy2"]),
        helper.make_node("Unsqueeze", ["dx2", "ax0"], ["dx2_row"]),
        helper.make_node("Unsqueeze", ["dy2", "ax1"], ["dy2_col"]),
        helper.make_node("Add", ["dx2_row", "dy2_col"], ["d2"]),
        helper.make_node("Sub", ["r2", "d2"], [out]),
    ]


def _prompt_inputs() -> list[onnx.ValueInfoProto]:
    return [helper.make_tensor_value_info("point_coords", FLOAT, [1, "points", 2]),
            helper.make_tensor_value_info("point_labels", FLOAT, [1, "points"]),
            helper.make_tensor_value_info("mask_input", FLOAT, [1, 1, 256, 256]),
            helper.make_tensor_value_info("has_mask_input", FLOAT, [1])]


def _low_res_disk(out: str) -> list[onnx.NodeProto]:
    """out [1, 1, 256, 256]: the disk in SAM's low-res frame (cell i covers 1024-pixels 4i .. 4i + 4)."""
    grid = ((np.arange(256, dtype=np.float32) + 0.5) * 4.0)
    return [_const("grid", grid)] + _disk_nodes("grid", "grid", "disk") + [
        _const("ax01", np.array([0, 1], np.int64)),
        helper.make_node("Unsqueeze", ["disk", "ax01"], [out]),
        _const("empty", -np.ones((1, 1, 256, 256), np.float32)),
        _const("everything", np.ones((1, 1, 256, 256), np.float32)),
    ]


def sam1_decoder(path: Path, single_mask: bool = False) -> Path:
    """SAM 1 decoder double with segment-anything 1.0's baked crop.

    ``low_res_masks`` [1, 4, 256, 256]: mask 0 (the single-mask answer, predicted best) covers
    everything, mask 2 is the disk, 1 and 3 are empty (``SAM1_IOU``). ``masks`` is what the real
    export computes from them: upsampled to 1024², cropped to the example's 683×1024 whatever the
    frame, resized to ``orig_im_size``. ``single_mask`` (``--return-single-mask``): the disk alone.
    """
    names = ["disk4"] if single_mask else ["everything", "empty", "disk4", "empty"]
    count = len(names)
    nodes = _centre_nodes() + _low_res_disk("disk4") + [
        helper.make_node("Concat", names, ["low_res_masks"], axis=1),
        _const("up_sizes", np.array([1, count, 1024, 1024], np.int64)),
        helper.make_node("Resize", ["low_res_masks", "", "", "up_sizes"], ["upscaled"], mode="linear",
                         coordinate_transformation_mode="half_pixel"),
        _const("crop_start", np.array([0, 0], np.int64)), _const("crop_end", np.array([683, 1024], np.int64)),
        _const("crop_axes", np.array([2, 3], np.int64)),
        helper.make_node("Slice", ["upscaled", "crop_start", "crop_end", "crop_axes"], ["cropped"]),
        _const("batch_masks", np.array([1, count], np.int64)),
        helper.make_node("Cast", ["orig_im_size"], ["orig_int"], to=TensorProto.INT64),
        helper.make_node("Concat", ["batch_masks", "orig_int"], ["out_sizes"], axis=0),
        helper.make_node("Resize", ["cropped", "", "", "out_sizes"], ["masks"], mode="linear",
                         coordinate_transformation_mode="half_pixel"),
        _const("iou_predictions", np.array([[0.9] if single_mask else SAM1_IOU], np.float32)),
    ]
    inputs = [helper.make_tensor_value_info("image_embeddings", FLOAT, [1, 256, 64, 64]), *_prompt_inputs(),
              helper.make_tensor_value_info("orig_im_size", FLOAT, [2])]
    outputs = [helper.make_tensor_value_info("masks", FLOAT, [1, count, "height", "width"]),
               helper.make_tensor_value_info("iou_predictions", FLOAT, [1, count]),
               helper.make_tensor_value_info("low_res_masks", FLOAT, [1, count, 256, 256])]
    return _save(nodes, inputs, outputs, path)


def sam2_decoder(path: Path, pads_inside: bool = True) -> Path:
    """SAM 2 decoder double: ``masks`` [1, 3, 256, 256] low-res logits, the disk in the IoU-best one.

    ``pads_inside`` appends the (0, 0, -1) padding point to the prompts inside the graph, as
    samexporter's SAM 2 decoder does.
    """
    nodes = []
    if pads_inside:
        nodes = [_const("pad_coords", np.zeros((1, 1, 2), np.float32)),
                 _const("pad_labels", -np.ones((1, 1), np.float32)),
                 helper.make_node("Concat", ["point_coords", "pad_coords"], ["all_coords"], axis=1),
                 helper.make_node("Concat", ["point_labels", "pad_labels"], ["all_labels"], axis=1)]
    nodes += _centre_nodes(*(("all_coords", "all_labels") if pads_inside else ())) + _low_res_disk("disk4") + [
        helper.make_node("Concat", ["empty", "disk4", "empty"], ["masks"], axis=1),
        _const("iou_predictions", np.array([SAM2_IOU], np.float32)),
    ]
    inputs = [helper.make_tensor_value_info("image_embed", FLOAT, [1, 256, 64, 64]),
              helper.make_tensor_value_info("high_res_feats_0", FLOAT, [1, 32, 256, 256]),
              helper.make_tensor_value_info("high_res_feats_1", FLOAT, [1, 64, 128, 128]), *_prompt_inputs()]
    outputs = [helper.make_tensor_value_info("masks", FLOAT, [1, 3, 256, 256]),
               helper.make_tensor_value_info("iou_predictions", FLOAT, [1, 3])]
    return _save(nodes, inputs, outputs, path)


def write_pair(folder: Path, name: str, contract: str, **decoder_options) -> tuple[Path, Path]:
    """``folder/NAME.encoder.onnx`` and ``NAME.decoder.onnx`` doubles following ``contract``.

    ``decoder_options`` go to the decoder double (``single_mask`` for SAM 1, ``pads_inside`` for SAM 2).
    """
    folder.mkdir(parents=True, exist_ok=True)
    encoder, decoder = folder / f"{name}.encoder.onnx", folder / f"{name}.decoder.onnx"
    if contract == "sam2":
        sam2_encoder(encoder)
        sam2_decoder(decoder, **decoder_options)
    else:
        sam1_encoder(encoder, preprocess=contract == "sam1-preprocess")
        sam1_decoder(decoder, **decoder_options)
    return encoder, decoder
