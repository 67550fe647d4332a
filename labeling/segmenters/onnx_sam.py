"""SAM-family ONNX backends (onnxruntime): one encoder/decoder pair following a contract of ``sam_contract``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from labeling.run import Frame
from labeling.segmenters.base import MASK_LOGIT, Embedding, Prompts, Proposal
from labeling.segmenters.model_hash import file_sha256
from labeling.segmenters.sam_contract import (LOW_RES, ONNX_TYPES, SAM2_FEATURES, detect_contract, offered_masks,
                                               open_session, pads_points_inside, providers)
from labeling.segmenters.sam_transforms import encoder_input, full_size_logits, low_res_mask, prompt_arrays

PREPROCESSING = "meta-resize-1"  # bump when ``sam_transforms.encoder_input`` changes what the encoder sees
# Embeddings are kept (in memory and in the cache) as float16, half the disk: for each array of each
# contract, tests/benchmarks/sam_exports.py measured the masks' low-res logits to move by less than 1e-3.
STORED_DTYPE = np.float16


class OnnxSamSegmenter:
    """A SAM-family encoder/decoder pair (a :class:`~labeling.segmenters.base.Segmenter`). ``provider`` says where
    it runs ("CUDA" or "CPU").

    ``cache_key`` names the embeddings this pair computes: the encoder's content hash, the contract
    and the preprocessing, so no other model's (or another preprocessing's) embeddings are served.
    """

    def __init__(self, name: str, encoder_path: Path, decoder_path: Path):
        self.name = name
        self.encoder_path, self.decoder_path = Path(encoder_path), Path(decoder_path)
        wanted = providers()
        self._encoder = open_session(self.encoder_path, wanted)
        self._decoder = open_session(self.decoder_path, wanted)
        self.contract = detect_contract(self._encoder, self._decoder, self.encoder_path, self.decoder_path)
        self.pads_inside = pads_points_inside(self.decoder_path)
        self.cache_key = f"{name}-{self.contract}-{PREPROCESSING}-{file_sha256(self.encoder_path)[:16]}"
        used = self._encoder.get_providers()
        self.provider = "CUDA" if used and used[0] == "CUDAExecutionProvider" else "CPU"

    def describe(self) -> str:
        return f"SAM model {self.name} ({self.contract}): {self.encoder_path}, {self.decoder_path.name}"

    def as_previous(self, mask: np.ndarray) -> Proposal:
        """``mask`` as SAM's ``mask_input`` logits (256×256, in the decoder's low-res frame)."""
        logits = np.where(low_res_mask(mask, self.contract) > 0.5, MASK_LOGIT, -MASK_LOGIT).astype(np.float32)
        return Proposal(mask, 1.0, logits)

    # ----- embed ---------------------------------------------------------

    def embed(self, frame: Frame) -> Embedding:
        h, w = frame.color.shape[:2]
        tensor = encoder_input(frame.color, self.contract)
        feed = {self._encoder.get_inputs()[0].name: tensor}
        names = [o.name for o in self._encoder.get_outputs()]
        outputs = dict(zip(names, self._encoder.run(None, feed)))
        keep = ("image_embeddings",) if self.contract.startswith("sam1") else SAM2_FEATURES
        return Embedding(self.name, (h, w), {k: np.asarray(outputs[k], STORED_DTYPE) for k in keep})

    # ----- propose -------------------------------------------------------

    def propose(self, embedding: Embedding, prompts: Prompts, previous: Proposal | None = None) -> Proposal:
        low_res, scores = self.predictions(embedding, prompts, previous)
        ranked = sorted(range(len(scores)), key=lambda k: -scores[k])  # best predicted IoU first (stable)
        choice = prompts.choice % len(ranked)
        best = ranked[choice]
        logits = full_size_logits(low_res[best], embedding.image_size, self.contract)
        return Proposal(logits > 0.0, float(np.clip(scores[best], 0.0, 1.0)), low_res[best], len(ranked), choice)

    def predictions(self, embedding: Embedding, prompts: Prompts,
                    previous: Proposal | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The masks offered for ``prompts``, in the decoder's order: low-res logits [K, 256, 256] and the
        decoder's predicted IoUs [K] as they are (``propose`` ranks them and clips the score to [0, 1])."""
        h, w = embedding.image_size
        pad = not self.pads_inside and (self.contract == "sam2" or prompts.box is None)
        coords, labels = prompt_arrays(prompts, (h, w), self.contract, pad)
        mask_input = np.zeros((1, 1, LOW_RES, LOW_RES), np.float32)
        has_mask = np.zeros(1, np.float32)
        if previous is not None and previous.low_res_logits is not None:
            mask_input[0, 0] = previous.low_res_logits.reshape(LOW_RES, LOW_RES)
            has_mask[0] = 1.0
        values = {"point_coords": coords[None], "point_labels": labels[None], "mask_input": mask_input,
                  "has_mask_input": has_mask, "orig_im_size": np.array([h, w], np.float32), **embedding.arrays}
        feed = {i.name: np.asarray(values[i.name], ONNX_TYPES.get(i.type, np.float32))
                for i in self._decoder.get_inputs()}
        names = [o.name for o in self._decoder.get_outputs()]
        out = dict(zip(names, self._decoder.run(None, feed)))
        low_res = np.asarray(out["low_res_masks" if "low_res_masks" in out else "masks"], np.float32)[0]
        scores = np.asarray(out["iou_predictions"], np.float32).reshape(-1)
        offered = offered_masks(self.contract, len(scores))
        return low_res[offered], scores[offered]
