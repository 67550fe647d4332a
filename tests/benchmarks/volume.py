"""Silage volume benchmark on the demo run, whose windrow volume is known exactly; prints one table.

Labels on the demo's labeling frames come either from the exact masks, or from
the built-in segmenter prompted as a user would: one box per object, the tight
box of its exact mask (each cow, each connected silage region; objects under
0.2 % of the frame are left unlabeled). Each row reconstructs the run
(frame-to-model P2P, 1 cm voxels, CPU) with the cows masked by those labels
(frames between labeled ones: no mask, ``skip``, or the nearest labeled frame's
mask grown, ``nearest``) or unmasked, and measures the silage volume from the
same labels, and its profile along the alley (0.25 m bins) against the
windrow's exact volume per metre: the largest and RMS error over the interior
bins (0.5 m or more from the windrow's ends), and the largest over all bins.
Target: error <= 5 % with exact masks.

Run: ``.venv/bin/python tests/benchmarks/volume.py [--size small] [--work DIR]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from labeling import masks  # noqa: E402
from labeling.demo import RUN_NAME, create_demo_project, exact_masks  # noqa: E402
from labeling.project import Project  # noqa: E402
from labeling.segmenters.builtin import BuiltinSegmenter  # noqa: E402
from labeling.segmenters.evaluation import annotated, box_of, iou  # noqa: E402
from labeling.demo.scene import DemoScene  # noqa: E402
from labeling.trajectory import read_tum  # noqa: E402
from reconstruction.evaluation import associate  # noqa: E402
from reconstruction.pipeline import reconstruct  # noqa: E402
from reconstruction.silage import camera_positions, measure_silage  # noqa: E402
from reconstruction.choices import ALLEY_TRACK_WEIGHT  # noqa: E402
from reconstruction.tracker import TrackerConfig  # noqa: E402
from reconstruction.volume_profile import volume_profile  # noqa: E402
from tests.support.profile_truth import exact_per_metre  # noqa: E402

TARGET_ERROR = 0.05
TARGET_ROW = ("exact", "annotations", "nearest")
MIN_FRACTION = 0.002
CORRECTIONS, CORRECTED_IOU = 3, 0.9  # the ``clicked`` labels: clicks per object at most, and when to stop
ROWS = (("exact", "annotations", "skip"), ("exact", "annotations", "nearest"), ("exact", "none", "skip"),
        ("builtin", "annotations", "skip"), ("builtin", "annotations", "nearest"))


def objects(run, index: int):
    """(class, exact mask) of each object on a frame large enough to be labeled; silage split into regions."""
    import cv2

    found = exact_masks(run, index)
    minimum = MIN_FRACTION * run.intrinsics.width * run.intrinsics.height
    for mask in found["cow"]:
        if mask.sum() >= minimum:
            yield "cow", mask
    for mask in found["silage"]:
        count, regions = cv2.connectedComponents(mask.astype(np.uint8))
        for value in range(1, count):
            region = regions == value
            if region.sum() >= minimum:
                yield "silage", region


def label(project: Project, source: str) -> dict[str, list[float]]:
    """Annotate the labeling frames with exact or built-in-segmenter masks; IoU with the exact mask per class.

    ``builtin``: one box per object; ``clicked``: the box, then up to CORRECTIONS clicks of the simulated
    annotator (:mod:`labeling.segmenters.evaluation`) while the mask's IoU is under CORRECTED_IOU."""
    run = project.run(RUN_NAME)
    segmenter = BuiltinSegmenter()
    ious: dict[str, list[float]] = {"cow": [], "silage": []}
    clicks = CORRECTIONS if source == "clicked" else 0
    for ref in run.labeling_frames():
        frame = run.load(ref.index)
        embedding = segmenter.embed(frame) if source != "exact" else None
        for name, exact in objects(run, ref.index):
            mask = exact
            if embedding is not None:
                mask = annotated(segmenter, embedding, exact, box_of(exact), clicks, CORRECTED_IOU)[-1].mask
            ious[name].append(iou(mask, exact))
            project.add_annotation(RUN_NAME, ref.index, name, masks.encode(mask),
                                   "prompt" if embedding is not None else "groundtruth")
    return ious


def profile_errors(project: Project, stored, volume) -> tuple[float, float, float]:
    """(largest, RMS) |error| in m³/m over the profile's interior bins, and the largest over all observed bins."""
    run = project.run(RUN_NAME)
    truth = read_tum(run.groundtruth)
    gt_index, est_index = associate(truth.timestamps, stored.trajectory.timestamps)
    world_from_model = truth.poses[gt_index[0]] @ np.linalg.inv(stored.trajectory.poses[est_index[0]])
    profile = volume_profile(volume, camera_positions(stored), RUN_NAME, 0.25)
    windrow = DemoScene.build(run.meta["seed"], len(run.frames)).windrow
    exact, interior = exact_per_metre(profile, world_from_model, windrow)
    error = np.abs(profile.per_metre - exact)
    return float(error[interior].max()), float(np.sqrt(np.mean(error[interior] ** 2))), float(np.nanmax(error))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="small", choices=("small", "large"))
    parser.add_argument("--work", help="folder for the projects (default: a temporary folder)")
    parser.add_argument("--track-weight", type=float, default=ALLEY_TRACK_WEIGHT,
                        help="TrackerConfig.track_min_weight (default: the app's and the CLI's, 30)")
    args = parser.parse_args()
    work = Path(args.work or tempfile.mkdtemp(prefix="barnlab-volume-"))
    config = TrackerConfig(device="cpu", track_min_weight=args.track_weight)
    projects, ious = {}, {}
    for source in ("exact", "builtin"):
        folder = work / source
        if (folder / "barnlab.sqlite").exists():
            projects[source] = Project.open(folder)
            continue
        print(f"rendering the demo run and labeling it with {source} masks into {folder}", file=sys.stderr)
        projects[source] = create_demo_project(folder, args.size)
        ious[source] = label(projects[source], source)
    truth = projects["exact"].run(RUN_NAME).meta["windrow_volume_m3"]
    print(f"demo run ({args.size}), true windrow volume {truth:.4f} m^3; frame-to-model P2P, 1 cm voxels, CPU, "
          f"track weight {args.track_weight:g}")
    for source, by_class in ious.items():
        print(f"  {source} labels: " + ", ".join(f"{name} IoU {np.mean(v):.3f} over {len(v)} objects"
                                                 for name, v in by_class.items() if v))
    print(f"{'labels':8} {'cow masks':22} {'volume m^3':>10} {'error':>8} {'m^3/m':>7} {'length m':>8} "
          f"{'ms/frame':>8} {'lost':>4} {'profile err m^3/m: interior max':>31} {'rms':>6} {'all max':>7}")
    failed = False
    for source, mask_source, missing in ROWS:
        project = projects[source]
        start = time.perf_counter()
        done = reconstruct(project, RUN_NAME, config, mask_source, ("cow",), missing)
        volume = measure_silage(project, RUN_NAME, done)
        interior_max, interior_rms, all_max = profile_errors(project, done, volume)
        error = volume.volume_m3 / truth - 1.0
        masking = f"{mask_source} ({missing})" if mask_source != "none" else "none (unmasked)"
        ms = 1000 * (time.perf_counter() - start) / len(done.frames)
        print(f"{source:8} {masking:22} {volume.volume_m3:10.4f} {100 * error:+7.2f}% {volume.volume_per_m:7.4f} "
              f"{volume.length_m:8.2f} {ms:8.0f} {done.status_counts()['lost']:4d} {interior_max:31.4f} "
              f"{interior_rms:6.4f} {all_max:7.4f}")
        failed |= (source, mask_source, missing) == TARGET_ROW and abs(error) > TARGET_ERROR
    print(f"target: |error| <= {100 * TARGET_ERROR:.0f} % with exact masks, every frame masked (nearest; what the "
          f"app and `barnlab volume` use): {'missed' if failed else 'met'}")
    for project in projects.values():
        project.close()
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
