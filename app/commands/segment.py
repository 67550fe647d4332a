"""`barnlab models`, `barnlab embed` and `barnlab label`: segmenters from the command line."""

from __future__ import annotations

import argparse
import sys

from labeling.errors import BarnlabError


def register(sub) -> None:
    p = sub.add_parser("models", help="list the segmenters: the built-in one and SAM ONNX models found")
    p.add_argument("--models", metavar="DIR", help="models folder (default: $BARNLAB_MODELS or the user folder)")
    p.set_defaults(run=_models)

    p = sub.add_parser("embed", help="precompute segmenter embeddings of a run (resumable; Ctrl+C keeps what is done)")
    p.add_argument("dir", metavar="PROJECT", help="project folder or postgresql://HOST/DB")
    p.add_argument("--run", dest="run_name", metavar="R", help="run to embed (default: every run)")
    _model_args(p)
    p.set_defaults(run=_embed)

    p = sub.add_parser("label", help="segment one object from a box and/or clicks and save it as an annotation")
    p.add_argument("dir", metavar="PROJECT", help="project folder or postgresql://HOST/DB")
    p.add_argument("--run", dest="run_name", required=True, metavar="R")
    p.add_argument("--frame", type=int, required=True, metavar="I", help="frame index (0-based)")
    p.add_argument("--class", dest="class_name", required=True, metavar="C")
    p.add_argument("--box", type=_box, metavar="x0,y0,x1,y1", help="box around the object, in pixels")
    p.add_argument("--point", type=_point, action="append", default=[], metavar="x,y,1|0",
                   help="click: 1 inside the object, 0 outside it (repeatable)")
    p.add_argument("--choice", type=int, default=1, metavar="N",
                   help="which of the segmenter's masks for these prompts to keep (1 = its best guess, the default; "
                        "the app's Tab key steps through them)")
    _model_args(p)
    p.add_argument("--write-mask", metavar="FILE.png", help="also write the mask (uint8, 255 = object)")
    p.set_defaults(run=_label)


def _model_args(p) -> None:
    p.add_argument("--model", default="builtin", metavar="NAME", help="segmenter (default: builtin)")
    p.add_argument("--models", metavar="DIR", help="folder with NAME.encoder.onnx + NAME.decoder.onnx")


def _numbers(text: str, count: int, what: str) -> list[float]:
    parts = text.split(",")
    try:
        values = [float(v) for v in parts]
    except ValueError:
        values = []
    if len(values) != count:
        raise argparse.ArgumentTypeError(f"{what} must be {count} comma-separated numbers, got {text!r}")
    return values


def _box(text: str) -> tuple[float, float, float, float]:
    x0, y0, x1, y1 = _numbers(text, 4, "--box")
    return x0, y0, x1, y1


def _point(text: str) -> tuple[float, float, bool]:
    x, y, label = _numbers(text, 3, "--point")
    if label not in (0.0, 1.0):
        raise argparse.ArgumentTypeError(f"--point label must be 1 (object) or 0 (background), got {text!r}")
    return x, y, label == 1.0


def _models(args) -> int:
    from app.paths import models_dir_for
    from labeling.segmenters.catalog import existing_models_dir, find_models, load_segmenter
    from labeling.segmenters.sam_contract import CONTRACTS, providers

    folder = existing_models_dir(models_dir_for(args.models))
    print(f"models folder: {folder}")
    print(f"{'name':28} {'contract':18} runs on")
    print(f"{'builtin':28} {'colour+depth':18} {load_segmenter('builtin').provider}")
    onnx_provider = "CUDA" if "CUDAExecutionProvider" in providers() else "CPU"
    specs = find_models(folder)
    for spec in specs:
        if spec.contract:
            print(f"{spec.name:28} {spec.contract:18} {onnx_provider}  ({CONTRACTS[spec.contract]})")
        else:
            print(f"{spec.name:28} {'unusable':18} -     {spec.problem}")
    if not specs:
        print("no SAM ONNX models found (put NAME.encoder.onnx + NAME.decoder.onnx pairs in the folder)")
    if onnx_provider == "CPU":
        print("ONNX models run on the CPU; install onnxruntime-gpu (with CUDA) to run them on the GPU")
    return 0


def _embed(args) -> int:
    from app.paths import models_dir_for
    from app.progress_bar import ProgressBar
    from labeling.segmenting import embed_run
    from labeling.project import Project
    from labeling.segmenters.catalog import load_segmenter

    with Project.open(args.dir) as project:
        names = [args.run_name] if args.run_name else [r.name for r in project.runs()]
        if not names:
            raise BarnlabError(f"{project.label}: the project has no runs to embed")
        segmenter = load_segmenter(args.model, models_dir_for(args.models) if args.model != "builtin" else None)
        print(f"embedding with {segmenter.name} on {segmenter.provider}")
        for name in names:
            try:
                computed, skipped = embed_run(project, name, segmenter, ProgressBar(f"embed {name}"))
            except KeyboardInterrupt:
                print("\nstopped; the frames embedded so far are kept (run `barnlab embed` again to resume)")
                return 130
            print(f"{name}: {computed} embedded, {skipped} already cached")
    return 0


def _label(args) -> int:
    from app.paths import models_dir_for
    from labeling.segmenting import label_frame
    from labeling.project import Project
    from labeling.segmenters.base import Prompts

    if args.choice < 1:
        raise BarnlabError(f"--choice counts from 1 (the segmenter's best guess), got {args.choice}")
    prompts = Prompts(tuple((x, y) for x, y, positive in args.point if positive),
                      tuple((x, y) for x, y, positive in args.point if not positive), args.box, args.choice - 1)
    with Project.open(args.dir) as project:
        annotation = label_frame(project, args.run_name, args.frame, args.class_name, prompts,
                                 segmenter_name=args.model,
                                 models_dir=models_dir_for(args.models) if args.model != "builtin" else None,
                                 write_mask=args.write_mask,
                                 warn=lambda text: print(f"warning: {text}", file=sys.stderr))
    choices, choice = annotation.prompts.get("choices", 1), annotation.prompts.get("choice", 0)
    print(f"saved annotation {annotation.id}: {annotation.class_name} on {annotation.run} frame "
          f"{annotation.frame_index}, {annotation.area} pixels"
          + (f", mask {choice + 1} of {choices}" if choices > 1 else "")
          + (f", mask written to {args.write_mask}" if args.write_mask else ""))
    return 0
