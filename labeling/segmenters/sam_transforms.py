"""Between a frame and SAM's 1024-pixel frame: the encoder's input image, prompt points, full-size masks.

Each follows Meta's predictors (segment-anything 1.0 ``SamPredictor``, sam2 1.1 ``SAM2ImagePredictor``):

- SAM 1 resizes the longest side to 1024 with PIL's bilinear filter on uint8 (``ResizeLongestSide``)
  and pads bottom/right; its masks are the 256² logits upsampled to 1024², cropped to the resized
  image and resized to the frame (``Sam.postprocess_masks``).
- SAM 2 stretches the float image to 1024² (torchvision's antialiased bilinear ``Resize``); its masks
  are the 256² logits resized straight to the frame.

Every mask resize is bilinear with half-pixel centres and no antialiasing, as torch's
``F.interpolate(..., mode="bilinear", align_corners=False)``; OpenCV's ``INTER_LINEAR`` on float32
computes the same.
"""

from __future__ import annotations

import numpy as np

from labeling.segmenters.base import Prompts
from labeling.segmenters.sam_contract import IMAGENET_MEAN, IMAGENET_STD, LOW_RES, SAM1_MEAN, SAM1_STD, SIDE

PAD_POINT = ((0.0, 0.0), -1.0)  # SAM's "not a point": where there is no box, it stands in for one


def resized_size(h: int, w: int) -> tuple[int, int]:
    """(height, width) of a frame with its longest side scaled to 1024, rounded as ``ResizeLongestSide``."""
    scale = SIDE / max(h, w)
    return int(h * scale + 0.5), int(w * scale + 0.5)


def encoder_input(color: np.ndarray, contract: str) -> np.ndarray:
    """The encoder's input tensor for an H×W×3 uint8 RGB image under ``contract``."""
    from PIL import Image

    if contract == "sam2":
        image = color.astype(np.float32) / 255.0
        channels = [np.asarray(Image.fromarray(np.ascontiguousarray(image[..., c])).resize(
            (SIDE, SIDE), Image.Resampling.BILINEAR)) for c in range(3)]
        normalised = (np.stack(channels) - IMAGENET_MEAN[:, None, None]) / IMAGENET_STD[:, None, None]
        return np.ascontiguousarray(normalised[None], np.float32)
    nh, nw = resized_size(*color.shape[:2])
    image = np.asarray(Image.fromarray(color).resize((nw, nh), Image.Resampling.BILINEAR), np.float32)
    if contract == "sam1-preprocess":
        return image
    padded = np.zeros((SIDE, SIDE, 3), np.float32)
    padded[:nh, :nw] = (image - SAM1_MEAN) / SAM1_STD
    return np.ascontiguousarray(padded.transpose(2, 0, 1)[None])


def prompt_arrays(prompts: Prompts, image_size: tuple[int, int], contract: str,
                  pad: bool) -> tuple[np.ndarray, np.ndarray]:
    """SAM's points [N, 2] in its 1024 frame and labels [N]: clicks 1/0, box corners 2/3, a (0, 0, -1) pad last.

    ``pad`` says whether to append the pad point (SAM 1 only where there is no box; the caller
    decides from the graph).
    """
    h, w = image_size
    coords = [*prompts.positive, *prompts.negative]
    labels = [1.0] * len(prompts.positive) + [0.0] * len(prompts.negative)
    if prompts.box is not None:
        x0, y0, x1, y1 = prompts.box
        coords += [(min(x0, x1), min(y0, y1)), (max(x0, x1), max(y0, y1))]
        labels += [2.0, 3.0]
    points = np.array(coords, np.float32).reshape(-1, 2)
    if contract == "sam2":
        points = points * np.array([SIDE / w, SIDE / h], np.float32)
    else:
        nh, nw = resized_size(h, w)
        points = points * np.array([nw / w, nh / h], np.float32)
    if pad:
        points = np.concatenate([points, np.array([PAD_POINT[0]], np.float32)])
        labels.append(PAD_POINT[1])
    return points, np.array(labels, np.float32)


def full_size_logits(low_res: np.ndarray, image_size: tuple[int, int], contract: str) -> np.ndarray:
    """A 256×256 low-res logit map as H×W logits over the frame, as Meta's predictor post-processes it."""
    h, w = image_size
    low_res = np.asarray(low_res, np.float32)
    if contract == "sam2":
        return _bilinear(low_res, h, w)
    nh, nw = resized_size(h, w)
    return _bilinear(_bilinear(low_res, SIDE, SIDE)[:nh, :nw], h, w)


def low_res_mask(mask: np.ndarray, contract: str) -> np.ndarray:
    """An H×W bool mask in the decoder's 256×256 ``mask_input`` frame, as a share covered per cell: the longest
    side scaled to 256 and zero-padded bottom/right (SAM 1), or the whole image stretched (SAM 2)."""
    import cv2

    h, w = mask.shape
    scale = LOW_RES / max(h, w)
    size = (LOW_RES, LOW_RES) if contract == "sam2" else (round(w * scale), round(h * scale))
    canvas = np.zeros((LOW_RES, LOW_RES), np.float32)
    canvas[:size[1], :size[0]] = cv2.resize(mask.astype(np.float32), size, interpolation=cv2.INTER_AREA)
    return canvas


def _bilinear(values: np.ndarray, h: int, w: int) -> np.ndarray:
    import cv2

    if values.shape == (h, w):
        return values
    return cv2.resize(values, (w, h), interpolation=cv2.INTER_LINEAR)
