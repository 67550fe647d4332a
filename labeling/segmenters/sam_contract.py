"""SAM-family ONNX export contracts: sessions, detecting which contract a pair follows, and what its graph does.

Contracts, detected from the models' input names and shapes:

- ``sam1-preprocess``: SAM 1 / MobileSAM encoder with preprocessing inside (samexporter
  ``--use-preprocess``): ``input_image`` [H, W, 3] float32 RGB 0-255, longest side 1024
  -> ``image_embeddings`` [1, 256, 64, 64].
- ``sam1``: SAM 1 plain encoder [1, 3, 1024, 1024]: the longest side resized to 1024,
  normalised with Meta's mean/std, then zero-padded bottom/right (pad value 0 after
  normalising).
- Both SAM 1 variants share Meta's decoder (segment-anything's ``SamOnnxModel``):
  ``image_embeddings``, ``point_coords`` [1, N, 2] scaled by 1024 / max(H, W), ``point_labels``
  [1, N] (1 fg, 0 bg, 2/3 box corners, a -1 padding point when there is no box), ``mask_input``
  [1, 1, 256, 256], ``has_mask_input`` [1], ``orig_im_size`` [2] -> ``masks``,
  ``iou_predictions``, ``low_res_masks``. Its ``masks`` output is unusable: segment-anything 1.0
  freezes the export example's crop (683×1024) into the graph, so barnlab post-processes
  ``low_res_masks`` itself. Four masks: mask 0 is the single-mask answer, 1-3 the multimask
  ones (``--return-single-mask`` exports return one).
- ``sam2``: SAM 2 / 2.1 (samexporter): encoder ``image`` [1, 3, 1024, 1024] stretch-resized,
  RGB / 255 with ImageNet mean/std -> ``high_res_feats_0``, ``high_res_feats_1``,
  ``image_embed``; decoder takes those plus ``point_coords`` (x·1024/W, y·1024/H),
  ``point_labels``, ``mask_input``, ``has_mask_input`` -> ``masks`` [B, 3, 256, 256]
  low-res logits and ``iou_predictions``. samexporter's decoder appends the (0, 0, -1)
  padding point itself (``pads_points_inside``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from labeling.errors import InputError

SIDE = 1024  # SAM's input resolution
LOW_RES = 256  # side of SAM's mask_input / low-res logits
SAM1_MEAN = np.array([123.675, 116.28, 103.53], np.float32)
SAM1_STD = np.array([58.395, 57.12, 57.375], np.float32)
IMAGENET_MEAN = np.array([0.485, 0.456, 0.406], np.float32)
IMAGENET_STD = np.array([0.229, 0.224, 0.225], np.float32)
SAM1_DECODER_INPUTS = {"image_embeddings", "point_coords", "point_labels", "mask_input", "has_mask_input",
                       "orig_im_size"}
SAM2_DECODER_INPUTS = {"image_embed", "high_res_feats_0", "high_res_feats_1", "point_coords", "point_labels",
                       "mask_input", "has_mask_input"}
SAM2_FEATURES = ("high_res_feats_0", "high_res_feats_1", "image_embed")
CONTRACTS = {
    "sam1-preprocess": "SAM 1 / MobileSAM, preprocessing inside the encoder",
    "sam1": "SAM 1, plain encoder (host preprocessing)",
    "sam2": "SAM 2 / 2.1 (samexporter)",
}
ONNX_TYPES = {"tensor(float)": np.float32, "tensor(double)": np.float64, "tensor(int64)": np.int64,
              "tensor(int32)": np.int32, "tensor(float16)": np.float16}
_PASS_THROUGH = {"Cast", "Identity"}


def providers() -> list[str]:
    """CUDA first when onnxruntime-gpu offers it, then CPU."""
    import onnxruntime as ort

    available = ort.get_available_providers()
    return [p for p in ("CUDAExecutionProvider", "CPUExecutionProvider") if p in available]


def open_session(path: Path, provider_list: list[str] | None = None, optimize: bool = True):
    """An onnxruntime session for ``path``, or InputError naming the file."""
    import onnxruntime as ort

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "ONNX model file is missing")
    options = ort.SessionOptions()
    options.log_severity_level = 3
    if not optimize:
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    try:
        return ort.InferenceSession(str(path), options, providers=provider_list or ["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own exception types for unreadable models
        raise InputError(path, f"cannot be loaded by onnxruntime ({str(exc).splitlines()[0]})") from None


def detect_contract(encoder, decoder, encoder_path: Path, decoder_path: Path) -> str:
    """The contract a pair of sessions follows, or InputError listing the inputs found."""
    dec_inputs = {i.name for i in decoder.get_inputs()}
    enc = encoder.get_inputs()
    enc_outputs = {o.name for o in encoder.get_outputs()}
    if SAM1_DECODER_INPUTS <= dec_inputs and len(enc) == 1 and "image_embeddings" in enc_outputs:
        return "sam1-preprocess" if len(enc[0].shape) == 3 else "sam1"
    if SAM2_DECODER_INPUTS <= dec_inputs and len(enc) == 1 and set(SAM2_FEATURES) <= enc_outputs:
        return "sam2"
    found = (f"encoder inputs {_describe(enc)} -> outputs {sorted(enc_outputs)}; "
             f"decoder inputs {_describe(decoder.get_inputs())}")
    raise InputError(decoder_path, f"unknown SAM export contract (with {encoder_path.name}): {found}; "
                     f"expected a SAM 1 decoder ({', '.join(sorted(SAM1_DECODER_INPUTS))}) "
                     f"or a SAM 2 decoder ({', '.join(sorted(SAM2_DECODER_INPUTS))})")


def _describe(args) -> str:
    return "[" + ", ".join(f"{a.name} {list(a.shape)}" for a in args) + "]"


def pads_points_inside(decoder_path: Path) -> bool:
    """Whether the decoder graph appends SAM's padding point itself: ``point_labels`` feeds a Concat.

    samexporter's SAM 2 decoder does (``torch.cat([point_labels, padding_label])``); Meta's SAM 1
    ``SamOnnxModel`` does not, so its caller adds the (0, 0, -1) point.
    """
    import onnx

    try:
        graph = onnx.load(str(decoder_path), load_external_data=False).graph
    except Exception as exc:  # onnx raises protobuf's DecodeError or its own for unreadable files
        raise InputError(decoder_path, f"cannot be read as an ONNX graph ({str(exc).splitlines()[0]})") from None
    labels = {"point_labels"}
    for node in graph.node:  # nodes are stored in topological order
        if node.op_type == "Concat" and labels.intersection(node.input):
            return True
        if node.op_type in _PASS_THROUGH and node.input and node.input[0] in labels:
            labels.update(node.output)
    return False


def offered_masks(contract: str, count: int) -> list[int]:
    """The decoder's masks a user chooses among, as Meta's predictors offer them.

    A SAM 1 decoder returns 4 masks, of which 0 is the single-mask answer and 1-3 are what
    ``SamPredictor.predict(multimask_output=True)`` offers; a ``--return-single-mask`` export
    returns 1. SAM 2 decoders return the 3 multimask outputs.
    """
    if contract.startswith("sam1") and count == 4:
        return [1, 2, 3]
    return list(range(count))
