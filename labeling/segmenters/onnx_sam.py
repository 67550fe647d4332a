"""SAM-family ONNX backends (onnxruntime), one per export contract found in the model zoos.

Contracts, detected from the models' input names and shapes:

- ``sam1-preprocess``: SAM 1 / MobileSAM encoder with preprocessing inside (samexporter
  ``--use-preprocess``): ``input_image`` [H, W, 3] float32 RGB 0-255, longest side 1024
  -> ``image_embeddings`` [1, 256, 64, 64].
- ``sam1``: SAM 1 plain encoder [1, 3, 1024, 1024]: the longest side resized to 1024,
  normalised with Meta's mean/std, then zero-padded bottom/right (pad value 0 after
  normalising).
- Both SAM 1 variants share Meta's decoder: ``image_embeddings``, ``point_coords``
  [1, N, 2] scaled by 1024 / max(H, W), ``point_labels`` [1, N] (1 fg, 0 bg, 2/3 box
  corners, a -1 padding point when there is no box), ``mask_input`` [1, 1, 256, 256],
  ``has_mask_input`` [1], ``orig_im_size`` [2] -> ``masks``, ``iou_predictions``,
  ``low_res_masks``.
- ``sam2``: SAM 2 / 2.1 (samexporter): encoder ``image`` [1, 3, 1024, 1024] stretch-resized,
  RGB / 255 with ImageNet mean/std -> ``high_res_feats_0``, ``high_res_feats_1``,
  ``image_embed``; decoder takes those plus ``point_coords`` (x·1024/W, y·1024/H),
  ``point_labels``, ``mask_input``, ``has_mask_input`` -> ``masks`` [B, 3, 256, 256]
  low-res logits and ``iou_predictions``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from labeling.errors import InputError
from labeling.run import Frame
from labeling.segmenters.base import Embedding, Prompts, Proposal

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
_ONNX_TYPES = {"tensor(float)": np.float32, "tensor(double)": np.float64, "tensor(int64)": np.int64,
               "tensor(int32)": np.int32, "tensor(float16)": np.float16}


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


class OnnxSamSegmenter:
    """A SAM-family encoder/decoder pair. ``provider`` says where it runs ("CUDA" or "CPU")."""

    def __init__(self, name: str, encoder_path: Path, decoder_path: Path):
        self.name = name
        self.encoder_path, self.decoder_path = Path(encoder_path), Path(decoder_path)
        self.cache_key = f"{name}-{self.encoder_path.stat().st_size}" if self.encoder_path.is_file() else name
        wanted = providers()
        self._encoder = open_session(self.encoder_path, wanted)
        self._decoder = open_session(self.decoder_path, wanted)
        self.contract = detect_contract(self._encoder, self._decoder, self.encoder_path, self.decoder_path)
        used = self._encoder.get_providers()
        self.provider = "CUDA" if used and used[0] == "CUDAExecutionProvider" else "CPU"

    # ----- embed ---------------------------------------------------------

    def embed(self, frame: Frame) -> Embedding:
        h, w = frame.color.shape[:2]
        tensor = encoder_input(frame.color, self.contract)
        feed = {self._encoder.get_inputs()[0].name: tensor}
        names = [o.name for o in self._encoder.get_outputs()]
        outputs = dict(zip(names, self._encoder.run(None, feed)))
        keep = ("image_embeddings",) if self.contract.startswith("sam1") else SAM2_FEATURES
        return Embedding(self.name, (h, w), {k: np.asarray(outputs[k], np.float32) for k in keep})

    # ----- propose -------------------------------------------------------

    def propose(self, embedding: Embedding, prompts: Prompts, previous: Proposal | None = None) -> Proposal:
        h, w = embedding.image_size
        coords, labels = prompt_arrays(prompts)
        if self.contract == "sam2":
            coords = coords * np.array([SIDE / w, SIDE / h], np.float32)
        else:
            coords = coords * np.float32(SIDE / max(h, w))
        mask_input = np.zeros((1, 1, LOW_RES, LOW_RES), np.float32)
        has_mask = np.zeros(1, np.float32)
        if previous is not None and previous.low_res_logits is not None:
            mask_input[0, 0] = previous.low_res_logits.reshape(LOW_RES, LOW_RES)
            has_mask[0] = 1.0
        values = {"point_coords": coords[None], "point_labels": labels[None], "mask_input": mask_input,
                  "has_mask_input": has_mask, "orig_im_size": np.array([h, w], np.float32), **embedding.arrays}
        feed = {i.name: np.asarray(values[i.name], _ONNX_TYPES.get(i.type, np.float32))
                for i in self._decoder.get_inputs()}
        names = [o.name for o in self._decoder.get_outputs()]
        out = dict(zip(names, self._decoder.run(None, feed)))
        scores = np.asarray(out["iou_predictions"]).reshape(-1)
        ranked = np.argsort(-scores, kind="stable")  # the decoder's masks, best predicted IoU first
        choice = prompts.choice % len(ranked)
        best = int(ranked[choice])
        if self.contract == "sam2":
            low = np.asarray(out["masks"])[0, best]
            logits = _resize(low, w, h)
        else:
            low = np.asarray(out["low_res_masks"])[0, best]
            logits = np.asarray(out["masks"])[0, best]
            if logits.shape != (h, w):
                logits = _resize(logits, w, h)
        return Proposal(logits > 0.0, float(np.clip(scores[best], 0.0, 1.0)), low.astype(np.float32),
                        len(ranked), choice)


def encoder_input(color: np.ndarray, contract: str) -> np.ndarray:
    """The encoder's input tensor for an H×W×3 uint8 RGB image under ``contract``."""
    import cv2

    h, w = color.shape[:2]
    if contract == "sam2":
        image = cv2.resize(color, (SIDE, SIDE), interpolation=cv2.INTER_LINEAR).astype(np.float32) / 255.0
        image = (image - IMAGENET_MEAN) / IMAGENET_STD
        return np.ascontiguousarray(image.transpose(2, 0, 1)[None], np.float32)
    scale = SIDE / max(h, w)
    size = (int(w * scale + 0.5), int(h * scale + 0.5))
    image = cv2.resize(color, size, interpolation=cv2.INTER_LINEAR).astype(np.float32)
    if contract == "sam1-preprocess":
        return image
    padded = np.zeros((SIDE, SIDE, 3), np.float32)
    padded[:size[1], :size[0]] = (image - SAM1_MEAN) / SAM1_STD
    return np.ascontiguousarray(padded.transpose(2, 0, 1)[None])


def prompt_arrays(prompts: Prompts) -> tuple[np.ndarray, np.ndarray]:
    """SAM's points [N, 2] (original pixels) and labels [N]: clicks 1/0, box corners 2/3, else a -1 pad point."""
    coords = [*prompts.positive, *prompts.negative]
    labels = [1.0] * len(prompts.positive) + [0.0] * len(prompts.negative)
    if prompts.box is not None:
        x0, y0, x1, y1 = prompts.box
        coords += [(min(x0, x1), min(y0, y1)), (max(x0, x1), max(y0, y1))]
        labels += [2.0, 3.0]
    else:
        coords.append((0.0, 0.0))
        labels.append(-1.0)
    return np.array(coords, np.float32).reshape(-1, 2), np.array(labels, np.float32)


def _resize(logits: np.ndarray, w: int, h: int) -> np.ndarray:
    import cv2

    return cv2.resize(logits.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
