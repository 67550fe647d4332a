"""The torch side of ``sam_exports.py``: runs only in the benchmark's own venv (torch, samexporter 0.5.0,
segment-anything 1.0, sam2 1.1.0), never in barnlab's.

``build DIR [NAME ...]``: random-weight checkpoints (seeded) and their samexporter exports, ``DIR/NAME.encoder.onnx``
+ ``DIR/NAME.decoder.onnx`` + ``DIR/NAME.pt``; models already there are kept.
``predict DIR CASES.json OUT.npz``: Meta's predictors (``SamPredictor``, ``SAM2ImagePredictor``) on the
same weights, for every model, frame and prompt in CASES.json, with one refinement step each.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

# name: (family, samexporter model type, extra encoder flags)
MODELS = {
    "sam_vit_b": ("sam1", "vit_b", []),
    "sam_vit_b_preprocess": ("sam1", "vit_b", ["--use-preprocess"]),
    "mobile_sam": ("sam1", "mobile", ["--use-preprocess"]),
    "sam2_hiera_tiny": ("sam2", "sam2_hiera_tiny", []),
    "sam2.1_hiera_tiny": ("sam2", "sam2.1_hiera_tiny", []),
}


# samexporter 0.5.0 runs MobileSAM's encoder once in training mode before the export, which moves
# TinyViT's BatchNorm statistics towards its random dummy input: the file then differs from the
# checkpoint (embedding off by more than its own largest value on random weights). Its export with
# the model in eval mode, so that Meta's predictor on the checkpoint is the reference for barnlab:
EVAL_MOBILE_ENCODER = (
    "from samexporter import export_encoder as e; setup = e.setup_model; e.setup_model = lambda: setup().eval(); "
    "a = e.parser.parse_args(); e.run_export(a.model_type, a.checkpoint, a.output, a.use_preprocess, a.opset)")


def _sam1_model(model_type: str, checkpoint: Path | None):
    import torch
    from samexporter.mobile_encoder.setup_mobile_sam import setup_model
    from segment_anything import sam_model_registry

    if model_type == "mobile":
        sam = setup_model()
        if checkpoint is not None:
            sam.load_state_dict(torch.load(checkpoint, map_location="cpu", weights_only=True), strict=True)
        return sam.eval()
    return sam_model_registry[model_type](checkpoint=str(checkpoint) if checkpoint else None).eval()


def _sam2_model(model_type: str, checkpoint: Path | None):
    import os

    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from samexporter import export_sam2
    from sam2.build_sam import build_sam2

    GlobalHydra.instance().clear()
    config_dir = os.path.join(os.path.dirname(export_sam2.__file__), "sam2_configs")
    with initialize_config_dir(config_dir=config_dir, version_base="1.2"):
        return build_sam2(export_sam2.MODEL_CONFIGS[model_type], str(checkpoint) if checkpoint else None,
                          device="cpu")


def _checkpoint(name: str, folder: Path) -> Path:
    """A random-weight checkpoint in the layout samexporter's scripts load."""
    import torch

    family, model_type, _ = MODELS[name]
    path = folder / f"{name}.pt"
    if not path.is_file():
        torch.manual_seed(sorted(MODELS).index(name))
        if family == "sam1":
            torch.save(_sam1_model(model_type, None).state_dict(), path)
        else:
            torch.save({"model": _sam2_model(model_type, None).state_dict()}, path)
    return path


def build(folder: Path, names: list[str]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        family, model_type, flags = MODELS[name]
        encoder, decoder = folder / f"{name}.encoder.onnx", folder / f"{name}.decoder.onnx"
        if encoder.is_file() and decoder.is_file():
            continue
        checkpoint = str(_checkpoint(name, folder))
        print(f"exporting {name} ...", flush=True)
        if family == "sam1":
            encoder_run = (["-c", EVAL_MOBILE_ENCODER] if model_type == "mobile"
                           else ["-m", "samexporter.export_encoder"])
            commands = [[*encoder_run, "--model-type", model_type, *flags, "--output", str(encoder)],
                        ["-m", "samexporter.export_decoder", "--model-type", model_type, "--output", str(decoder)]]
        else:
            commands = [["-m", "samexporter.export_sam2", "--model_type", model_type, "--output_encoder", str(encoder),
                         "--output_decoder", str(decoder)]]
        for command in commands:
            subprocess.run([sys.executable, *command, "--checkpoint", checkpoint], check=True,
                           stdout=subprocess.DEVNULL)


def _predictor(name: str, folder: Path):
    family, model_type, _ = MODELS[name]
    if family == "sam1":
        from segment_anything import SamPredictor

        return SamPredictor(_sam1_model(model_type, folder / f"{name}.pt"))
    from sam2.sam2_image_predictor import SAM2ImagePredictor

    return SAM2ImagePredictor(_sam2_model(model_type, folder / f"{name}.pt"))


def _predict(predictor, prompt: dict, mask_input=None):
    points = prompt.get("points") or []
    masks, scores, low = predictor.predict(
        point_coords=np.array([p[:2] for p in points], np.float32) if points else None,
        point_labels=np.array([p[2] for p in points], np.float32) if points else None,
        box=np.array(prompt["box"], np.float32) if prompt.get("box") else None,
        mask_input=mask_input, multimask_output=True)
    return np.asarray(masks, bool), np.asarray(scores, np.float32), np.asarray(low, np.float32)


def predict(folder: Path, cases_path: Path, out: Path) -> None:
    """For each case: the predictor's 3 masks/scores, then a refinement from its best mask's logits."""
    import cv2
    import torch

    cases = json.loads(cases_path.read_text())
    results = {}
    with torch.inference_mode():
        for name in cases["models"]:
            predictor = _predictor(name, folder)
            for frame in cases["frames"]:
                predictor.set_image(cv2.cvtColor(cv2.imread(frame["path"]), cv2.COLOR_BGR2RGB))
                for prompt in (p for p in cases["prompts"] if p["name"].startswith(frame["name"] + ":")):
                    key = f"{name}|{frame['name']}|{prompt['name']}"
                    masks, scores, low = _predict(predictor, prompt)
                    best = int(np.argmax(scores))
                    refined = _predict(predictor, cases["refine"][prompt["name"]], low[best][None])
                    for suffix, (m, s, _) in (("", (masks, scores, low)), ("+refine", refined)):
                        results[key + suffix + "|masks"] = np.packbits(m, axis=-1)
                        results[key + suffix + "|scores"] = s
                        results[key + suffix + "|shape"] = np.array(m.shape)
            print(f"reference {name}: done", flush=True)
    np.savez_compressed(out, **results)


if __name__ == "__main__":
    if sys.argv[1] == "build":
        build(Path(sys.argv[2]), sys.argv[3:] or list(MODELS))
    else:
        predict(Path(sys.argv[2]), Path(sys.argv[3]), Path(sys.argv[4]))
