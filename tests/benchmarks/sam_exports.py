"""barnlab's SAM ONNX segmenter against Meta's torch predictors, on models the real exporter writes.

    .venv/bin/python tests/benchmarks/sam_exports.py                 # every model (first run: 1-1.5 h on 2 cores)
    .venv/bin/python tests/benchmarks/sam_exports.py --models-only mobile_sam sam2_hiera_tiny

Builds (once, into ``--cache``, default ``~/.cache/barnlab/sam-bench``) a venv of its own with torch,
samexporter 0.5.0, segment-anything 1.0 and sam2 1.1.0 (MobileSAM comes with samexporter; torch is never
installed into barnlab's environment), random-weight checkpoints and their exports
(``sam_reference.py build``). Then, on a real TUM frame at 320x240, 640x480, 1280x720 and 480x640
(portrait), with a box, a click, box+click and one refinement step from each (a second click with the
best mask's logits as mask input), it compares every mask barnlab offers with the reference predictor's
(``SamPredictor`` / ``SAM2ImagePredictor`` on the same weights, ``sam_reference.py predict``): target
mask IoU >= 0.99 and scores within 1e-3. It also measures the encoder time per frame, how far float16
embeddings move the low-res logits, and how far OpenCV's resize (barnlab's old preprocessing) moves
the embedding. Random weights make the masks meaningless but the contract and post-processing real.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from labeling.run import Frame  # noqa: E402
from labeling.segmenters.base import Embedding, Prompts  # noqa: E402
from labeling.segmenters.catalog import load_segmenter  # noqa: E402
from labeling.segmenters.evaluation import iou  # noqa: E402
from labeling.segmenters.sam_contract import (IMAGENET_MEAN, IMAGENET_STD, SAM1_MEAN, SAM1_STD,  # noqa: E402
                                               SAM2_FEATURES)
from labeling.segmenters.sam_transforms import encoder_input, resized_size  # noqa: E402

PINS = ["samexporter[runtime-cpu]==0.5.0", "segment-anything==1.0", "sam2==1.1.0", "torch==2.10.0",
        "torchvision==0.25.0"]
MODELS = ["sam_vit_b", "sam_vit_b_preprocess", "mobile_sam", "sam2_hiera_tiny", "sam2.1_hiera_tiny"]
SHAPES = {"320x240": (240, 320), "640x480": (480, 640), "1280x720": (720, 1280), "480x640 portrait": (640, 480)}
IOU_TARGET, SCORE_TARGET = 0.99, 1e-3
SOURCE = REPO.parent / "shared" / "data" / "tum_fr3_walking_xyz_1" / "rgb"


def prompts_for(h: int, w: int) -> tuple[list[dict], dict[str, dict]]:
    """The prompts (box, click, box+click) in a frame's pixels, and the refinement step of each."""
    box = [0.3 * w, 0.2 * h, 0.72 * w, 0.85 * h]
    click, second = [0.5 * w, 0.55 * h, 1], [0.42 * w, 0.4 * h, 1]
    prompts = [{"name": "box", "box": box}, {"name": "click", "points": [click]},
               {"name": "box+click", "box": box, "points": [click]}]
    refine = {p["name"]: {**p, "points": [*p.get("points", []), second]} for p in prompts}
    return prompts, refine


def to_prompts(prompt: dict) -> Prompts:
    points = prompt.get("points", [])
    return Prompts(tuple((x, y) for x, y, label in points if label == 1),
                   tuple((x, y) for x, y, label in points if label == 0),
                   tuple(prompt["box"]) if prompt.get("box") else None)


def bench_venv(cache: Path) -> Path:
    python = cache / "venv" / "bin" / "python"
    check = [str(python), "-c", "import samexporter, segment_anything, sam2, torch"]
    if python.is_file() and subprocess.run(check, capture_output=True).returncode == 0:
        return python
    print(f"installing the benchmark venv in {cache / 'venv'} (torch: several GB) ...", flush=True)
    subprocess.run([sys.executable, "-m", "venv", str(cache / "venv")], check=True)
    subprocess.run([str(python), "-m", "pip", "install", "-q", *PINS], check=True)
    return python


def frames(folder: Path) -> list[dict]:
    """The first TUM fr3 walking frame (people, desk, floor) at each benchmark shape, as PNG files."""
    source = cv2.imread(str(sorted(SOURCE.glob("*.png"))[0]))
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for name, (h, w) in SHAPES.items():
        image = np.ascontiguousarray(np.rot90(source)) if h > w else source
        sh, sw = image.shape[:2]
        crop_h = min(sh, round(sw * h / w))  # crop to the aspect ratio, then resize
        image = image[(sh - crop_h) // 2:(sh - crop_h) // 2 + crop_h]
        image = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA)
        path = folder / f"{name.split()[0]}{'-portrait' if h > w else ''}.png"
        cv2.imwrite(str(path), image)
        out.append({"name": name, "path": str(path), "size": [h, w]})
    return out


def reference(python: Path, models_dir: Path, cases: dict, cache: Path) -> dict:
    """The reference predictions, per model, reused from the cache while its cases are the same."""
    results = {}
    for name in cases["models"]:
        text = json.dumps({**cases, "models": [name]}, sort_keys=True)
        out = cache / f"reference-{name}-{hashlib.sha256(text.encode()).hexdigest()[:12]}.npz"
        if not out.is_file():
            cases_path = cache / "cases.json"
            cases_path.write_text(text)
            subprocess.run([str(python), str(Path(__file__).with_name("sam_reference.py")), "predict",
                            str(models_dir), str(cases_path), str(out)], check=True)
        with np.load(out) as data:
            results.update({k: data[k] for k in data.files})
    return results


def reference_masks(ref: dict, key: str) -> tuple[np.ndarray, np.ndarray]:
    shape = ref[key + "|shape"]
    masks = np.unpackbits(ref[key + "|masks"], axis=-1, count=int(shape[-1])).astype(bool)
    return masks, ref[key + "|scores"]


def compare(segmenter, embedding, prompts: Prompts, ref_masks, ref_scores, previous=None):
    """Worst mask IoU and predicted-IoU difference over the offered masks, matched by rank; barnlab's best
    proposal. Scores are compared as the decoder predicts them (random weights put many below 0, which
    ``Proposal.score`` would clip)."""
    order = np.argsort(-ref_scores, kind="stable")
    ours = [segmenter.propose(embedding, Prompts(prompts.positive, prompts.negative, prompts.box, k), previous)
            for k in range(len(order))]
    assert ours[0].choices == len(order), f"{segmenter.name} offers {ours[0].choices} masks, Meta {len(order)}"
    scores = np.sort(segmenter.predictions(embedding, prompts, previous)[1])[::-1]
    ious = [iou(p.mask, ref_masks[k]) if (p.mask.any() or ref_masks[k].any()) else 1.0 for p, k in zip(ours, order)]
    return min(ious), float(np.abs(scores - ref_scores[order]).max()), ours[0]


def encode(segmenter, tensor: np.ndarray, image_size: tuple[int, int]) -> Embedding:
    """The float32 embedding the segmenter's encoder computes from ``tensor``."""
    encoder = segmenter._encoder
    names = [o.name for o in encoder.get_outputs()]
    outputs = dict(zip(names, encoder.run(None, {encoder.get_inputs()[0].name: tensor})))
    keep = ("image_embeddings",) if segmenter.contract.startswith("sam1") else SAM2_FEATURES
    return Embedding(segmenter.name, image_size, {k: np.asarray(outputs[k], np.float32) for k in keep})


def float16_shifts(segmenter, embedding: Embedding, prompts: Prompts) -> dict[str, float]:
    """Per array of a float32 embedding: the largest change in the best mask's low-res logits when it is
    stored as float16."""
    base = segmenter.propose(embedding, prompts).low_res_logits
    shifts = {}
    for name, array in embedding.arrays.items():
        half = Embedding(embedding.model, embedding.image_size,
                         {**embedding.arrays, name: array.astype(np.float16).astype(np.float32)})
        shifts[name] = float(np.abs(segmenter.propose(half, prompts).low_res_logits - base).max())
    return shifts


def opencv_input(color: np.ndarray, contract: str) -> np.ndarray:
    """The encoder input barnlab built before it matched Meta's resize: OpenCV bilinear on uint8."""
    h, w = color.shape[:2]
    if contract == "sam2":
        image = cv2.resize(color, (1024, 1024), interpolation=cv2.INTER_LINEAR).astype(np.float32) / 255.0
        return np.ascontiguousarray(((image - IMAGENET_MEAN) / IMAGENET_STD).transpose(2, 0, 1)[None], np.float32)
    nh, nw = resized_size(h, w)
    image = cv2.resize(color, (nw, nh), interpolation=cv2.INTER_LINEAR).astype(np.float32)
    if contract == "sam1-preprocess":
        return image
    padded = np.zeros((1024, 1024, 3), np.float32)
    padded[:nh, :nw] = (image - SAM1_MEAN) / SAM1_STD
    return np.ascontiguousarray(padded.transpose(2, 0, 1)[None])


def opencv_resize_shift(segmenter, ours: Embedding, color: np.ndarray, prompts: Prompts) -> tuple[float, float]:
    """How far OpenCV's resize moves the embedding ``ours`` (largest change relative to its largest value)
    and the best mask's low-res logits (largest absolute change)."""
    theirs = encode(segmenter, opencv_input(color, segmenter.contract), color.shape[:2])
    relative = max(float(np.abs(ours.arrays[k] - theirs.arrays[k]).max() / np.abs(ours.arrays[k]).max())
                   for k in ours.arrays)
    a, b = segmenter.propose(ours, prompts), segmenter.propose(theirs, prompts)
    return relative, float(np.abs(a.low_res_logits - b.low_res_logits).max())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cache", type=Path, default=Path.home() / ".cache" / "barnlab" / "sam-bench")
    parser.add_argument("--models-only", nargs="+", choices=MODELS, default=MODELS, metavar="NAME")
    args = parser.parse_args()
    cache = args.cache.expanduser()
    cache.mkdir(parents=True, exist_ok=True)
    python = bench_venv(cache)
    models_dir = cache / "models"
    subprocess.run([str(python), str(Path(__file__).with_name("sam_reference.py")), "build", str(models_dir),
                    *args.models_only], check=True)
    cases = {"models": args.models_only, "frames": frames(cache / "frames"), "prompts": [], "refine": {}}
    per_frame = {f["name"]: prompts_for(*f["size"]) for f in cases["frames"]}
    # prompts scale with the frame, so each frame's go under its own name
    for f in cases["frames"]:
        prompts, refine = per_frame[f["name"]]
        cases["prompts"] += [{**p, "name": f"{f['name']}:{p['name']}"} for p in prompts]
        cases["refine"].update({f"{f['name']}:{k}": v for k, v in refine.items()})
    ref = reference(python, models_dir, cases, cache)

    rows, failures, costs = [], 0, {}
    for name in args.models_only:
        segmenter = load_segmenter(name, models_dir)
        for f in cases["frames"]:
            color = cv2.cvtColor(cv2.imread(f["path"]), cv2.COLOR_BGR2RGB)
            start = time.perf_counter()
            embedding = segmenter.embed(Frame(0, 0.0, color, None))
            costs.setdefault(name, []).append(time.perf_counter() - start)
            for prompt in per_frame[f["name"]][0]:
                tag = f"{f['name']}:{prompt['name']}"
                refine = per_frame[f["name"]][1][prompt["name"]]
                key = f"{name}|{f['name']}|{tag}"
                worst_iou, worst_score, best = compare(segmenter, embedding, to_prompts(prompt),
                                                       *reference_masks(ref, key))
                r_iou, r_score, _ = compare(segmenter, embedding, to_prompts(refine),
                                            *reference_masks(ref, key + "+refine"), previous=best)
                ok = min(worst_iou, r_iou) >= IOU_TARGET and max(worst_score, r_score) <= SCORE_TARGET
                failures += not ok
                rows.append((name, f["name"], prompt["name"], worst_iou, worst_score, r_iou, r_score, ok))
    print(f"\n{'model':22} {'frame':18} {'prompt':10} {'IoU':>7} {'|dscore|':>9} {'refined IoU':>12} "
          f"{'|dscore|':>9}  ok")
    for name, frame, prompt, a, b, c, d, ok in rows:
        print(f"{name:22} {frame:18} {prompt:10} {a:7.4f} {b:9.2e} {c:12.4f} {d:9.2e}  {'yes' if ok else 'NO'}")
    print(f"\n{'model':22} {'encoder s/frame':>16} {'OpenCV resize: embedding / |dlogit|, 640x480':>46} "
          f"{'1280x720':>20}   float16 max |dlogit| per array")
    for name in args.models_only:
        segmenter = load_segmenter(name, models_dir)
        resize, shifts = [], {}
        for f in cases["frames"][1:3]:  # 640x480, 1280x720
            color = cv2.cvtColor(cv2.imread(f["path"]), cv2.COLOR_BGR2RGB)
            ours = encode(segmenter, encoder_input(color, segmenter.contract), color.shape[:2])
            box, _, box_click = (to_prompts(p) for p in per_frame[f["name"]][0])
            resize.append(opencv_resize_shift(segmenter, ours, color, box))
            for prompts in (box, box_click):
                for array, shift in float16_shifts(segmenter, ours, prompts).items():
                    shifts[array] = max(shifts.get(array, 0.0), shift)
        half = ", ".join(f"{array} {shift:.1e}" for array, shift in shifts.items())
        print(f"{name:22} {np.median(costs[name]):16.2f} {resize[0][0]:37.2e} / {resize[0][1]:.2e} "
              f"{resize[1][0]:11.2e} / {resize[1][1]:.2e}   {half}")
    print(f"\n{len(rows) - failures}/{len(rows)} cases within IoU >= {IOU_TARGET} and |dscore| <= {SCORE_TARGET}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
