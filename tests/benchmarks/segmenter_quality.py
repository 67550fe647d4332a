"""Segmenter quality: IoU from one box, proposal time, and clicks needed (NoC), on the demo run and real TUM data.

    .venv/bin/python tests/benchmarks/segmenter_quality.py                      # the built-in segmenter
    .venv/bin/python tests/benchmarks/segmenter_quality.py --model NAME --models DIR   # a SAM ONNX model
    .venv/bin/python tests/benchmarks/segmenter_quality.py --seed 1                    # another demo scene
    .venv/bin/python tests/benchmarks/segmenter_quality.py --set grow=2.5 --set iterations=5  # sweep BuiltinParams

Demo: the labeling frames of the large (640x480) demo run, rendered in memory
(or read from ``--demo PROJECT``), each cow and the silage prompted by the tight
box of its exact mask (objects under 0.5 % of the frame are left out). Real:
the TUM fr3 walking frame, each person prompted by the box of its Mask R-CNN
mask. That reference is dilated by some 12 px around the person, so the table
also gives the IoU of our mask dilated by 12 px. A segmenter that offers
several masks for one box (``Proposal.choices``, the Tab key in the app) also
gets its second choice and the best of its choices scored. NoC follows the standard
protocol (labeling.segmenters.evaluation): clicks at the centre of the largest
error region, each refining the last proposal, 20 at most; "after a box" counts the
clicks that correct the box's proposal (0 where the box alone reaches the IoU).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from labeling.errors import BarnlabError  # noqa: E402
from labeling.run import Frame, read_color, read_depth  # noqa: E402
from labeling.segmenters.base import Prompts  # noqa: E402
from labeling.segmenters.builtin import BuiltinParams, BuiltinSegmenter  # noqa: E402
from labeling.segmenters.catalog import load_segmenter  # noqa: E402
from labeling.segmenters.evaluation import annotated, box_of, click_ious, clicks_needed, iou  # noqa: E402

MIN_FRACTION = 0.005  # objects smaller than this share of the frame are not scored
REFERENCE_DILATION = 12  # px the fr3 Mask R-CNN reference extends beyond the person
MAX_CLICKS = 20


def demo_objects(project: str | None, noc_stride: int, seed: int = 0):
    """Yield (frame, {class: [masks]}, with_noc) for the demo run's labeling frames (scene ``seed`` when rendered)."""
    from labeling.demo import FRAME_COUNT, LABEL_STRIDE, DemoScene, exact_masks, render_frame
    from labeling.demo.scene import FIRST_COW, SILAGE

    indices = range(0, FRAME_COUNT, LABEL_STRIDE)
    if project:
        from labeling.project import Project

        with Project.open(project) as opened:
            run = opened.run("demo")
            for n, index in enumerate(indices):
                yield run.load(index), exact_masks(run, index), n % noc_stride == 0
        return
    scene = DemoScene.build(seed)
    for n, index in enumerate(indices):
        rendered = render_frame(scene, index, "large")
        labels = rendered.labels
        masks = {"cow": [labels == v for v in np.unique(labels) if v >= FIRST_COW],
                 "silage": [labels == SILAGE] if (labels == SILAGE).any() else []}
        yield Frame(index, 0.0, rendered.color, rendered.depth), masks, n % noc_stride == 0


def fr3_objects(folder: Path):
    color = read_color(next((folder / "rgb").glob("*.png")))
    depth = read_depth(next((folder / "depth").glob("*.png")))
    people = cv2.imread(str(next((folder / "mask").glob("*.png"))), cv2.IMREAD_UNCHANGED) == 0
    count, labels = cv2.connectedComponents(people.astype(np.uint8))
    return Frame(0, 0.0, color, depth), [labels == i for i in range(1, count)]


def measure(segmenter, frame: Frame, masks: list[np.ndarray], with_noc: bool, rows: dict, key: str) -> None:
    embedding = segmenter.embed(frame)
    for truth in masks:
        if np.count_nonzero(truth) < MIN_FRACTION * truth.size:
            continue
        start = time.perf_counter()
        proposal = segmenter.propose(embedding, Prompts(box=box_of(truth)))
        rows.setdefault("time", []).append(time.perf_counter() - start)
        rows.setdefault(f"{key} iou", []).append(iou(proposal.mask, truth))
        others = []
        for k in range(1, proposal.choices):
            start = time.perf_counter()
            other = segmenter.propose(embedding, Prompts(box=box_of(truth), choice=k))
            rows.setdefault("choice time", []).append(time.perf_counter() - start)
            others.append(iou(other.mask, truth))
        if others:
            rows.setdefault(f"{key} iou choice 2", []).append(others[0])
            rows.setdefault(f"{key} iou best choice", []).append(max(rows[f"{key} iou"][-1], *others))
        if key == "fr3":
            kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * REFERENCE_DILATION + 1,) * 2)
            dilated = cv2.dilate(proposal.mask.astype(np.uint8), kernel) > 0
            rows.setdefault(f"{key} iou dilated", []).append(iou(dilated, truth))
        if with_noc:
            ious = click_ious(segmenter, embedding, truth, MAX_CLICKS, stop_at=0.9)
            rows.setdefault(f"{key} noc", []).append((clicks_needed(ious, 0.85), clicks_needed(ious, 0.9)))
            boxed = [iou(p.mask, truth) for p in annotated(segmenter, embedding, truth, box_of(truth), MAX_CLICKS, 0.9)]
            rows.setdefault(f"{key} box noc", []).append(  # the box's own IoU comes first: 0 clicks
                tuple(clicks_needed(boxed, t, MAX_CLICKS + 1) - 1 for t in (0.85, 0.9)))


def print_noc(label: str, nocs: list[tuple[int, int]]) -> None:
    nocs = np.array(nocs)
    print(f"{label + ', NoC@85 / NoC@90':46} {len(nocs):4d} {nocs[:, 0].mean():5.2f} / {nocs[:, 1].mean():4.2f}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="builtin", help="segmenter name (default: builtin)")
    parser.add_argument("--models", help="models folder for a SAM ONNX model")
    parser.add_argument("--demo", metavar="PROJECT", help="a large demo project to read instead of rendering")
    parser.add_argument("--fr3", type=Path, default=REPO.parent / "shared" / "data" / "tum_fr3_walking_xyz_1")
    parser.add_argument("--noc-stride", type=int, default=1, help="NoC on every Nth demo labeling frame (default: all)")
    parser.add_argument("--seed", type=int, default=0, help="render the demo scene of this seed (0 is the bundled "
                        "demo; others move the cows a little and change coats and phases: a check on tuning)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="a labeling.segmenters.builtin.BuiltinParams field for the built-in segmenter (repeatable)")
    args = parser.parse_args(argv)

    if args.set:
        if args.model != "builtin":
            parser.error("--set tunes the built-in segmenter only")
        try:
            params = BuiltinParams().with_settings(args.set)
        except BarnlabError as error:
            parser.error(str(error))
        segmenter = BuiltinSegmenter(params)
        print("parameters: " + ", ".join(f"{s.partition('=')[0]}={getattr(params, s.partition('=')[0])!r}"
                                          for s in args.set))
    else:
        segmenter = load_segmenter(args.model, args.models)
    rows: dict[str, list] = {}
    for frame, masks, with_noc in demo_objects(args.demo, args.noc_stride, args.seed):
        for name, found in masks.items():
            measure(segmenter, frame, found, with_noc, rows, f"demo {name}")
    if args.fr3.is_dir():
        frame, people = fr3_objects(args.fr3)
        measure(segmenter, frame, people, True, rows, "fr3")

    print(f"segmenter {segmenter.name} on {segmenter.provider}")
    print(f"{'measure':46} {'n':>4} {'value':>12}")
    for key, label in (("demo cow", "demo cows"), ("demo silage", "demo silage"), ("fr3", "fr3 persons (real)")):
        if f"{key} iou" in rows:
            values = rows[f"{key} iou"]
            print(f"{label + ', IoU from one box':46} {len(values):4d} {np.mean(values):12.3f}")
        for suffix, text in (("choice 2", "IoU, second choice"), ("best choice", "IoU, best of the choices")):
            if f"{key} iou {suffix}" in rows:
                values = rows[f"{key} iou {suffix}"]
                print(f"{label + ', ' + text:46} {len(values):4d} {np.mean(values):12.3f}")
        if f"{key} iou dilated" in rows:
            values = rows[f"{key} iou dilated"]
            print(f"{label + f', IoU dilated {REFERENCE_DILATION}px':46} {len(values):4d} {np.mean(values):12.3f}")
        if f"{key} noc" in rows:
            print_noc(label, rows[f"{key} noc"])
            print_noc(label + ", after a box", rows[f"{key} box noc"])
    demo_nocs = rows.get("demo cow noc", []) + rows.get("demo silage noc", [])
    if demo_nocs:
        print_noc("demo objects (cows and silage)", demo_nocs)
    for key, label in (("time", "box proposal time"), ("choice time", "other choices' time")):
        if key in rows:
            times = np.array(rows[key]) * 1000
            print(f"{label + ', median / p95':46} {len(times):4d} {np.median(times):4.0f} / "
                  f"{np.percentile(times, 95):3.0f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
