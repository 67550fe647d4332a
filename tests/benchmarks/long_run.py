"""Long-run benchmark: the long demo alley (`barnlab demo --frames N`) at 500, 1,500 and 3,000 frames, each
reconstructed masked and unmasked on the CPU; prints one table and checks the scale targets.

Each run is tracked as ``barnlab reconstruct`` tracks a robot's pass (``--track-weight 30``: the model's young
edge left out of tracking). Per run: ms per frame for each tracker stage (median total too), peak memory of the
process that tracked it (each run tracks in a fresh process), voxel blocks used and the hash-map estimate made
before tracking (issue: at least the used blocks, at most twice), mesh triangles, ATE, silage volume error
against the windrow's exact volume, and the ghost fraction: the share of model surface points within 5 cm of
where any cow was at any time (the demo's exact ellipsoids, each grown by 5 cm, at every frame's time; model
points mapped into the demo's world through the camera nearest to them along the path, so that drift is not
counted; also, as before, through the first pose only) that are not static scene (more than 2 cm from the demo's
exact floor, curb, platform, wall, windrow, rail and posts: the feed under a muzzle or the platform under a hoof
is no ghost).

Masks: ``exact`` (every frame's exact cow masks), ``builtin`` (the built-in segmenter prompted with one box per
object on the labeling frames, every 6th; the frames between take the nearest labeled frame's mask grown by the
gap, as the app does), ``clicked`` (as ``builtin``, then up to 3 corrective clicks per object by the simulated
annotator while the mask's IoU is under 0.9: a user fixing a wrong proposal), ``labels`` (the exact masks on the
labeling frames only, the frames between as for ``builtin``: what propagation alone costs), ``none``
(unmasked); ``+carve`` after any of them (``exact+carve``) also clears model surface that every CARVE_EVERY-th
frame sees through (:mod:`reconstruction.free_space`), ``+residual`` adds the residual masks (``--mask-source
...,residual``). Silage labels for the volume: exact, or the built-in segmenter's.

Targets: the longest run's median ms/frame within 1.2x of the shortest's; memory in MB per metre of alley
(reported; linear growth means a flat MB/m); ATE per metre at most 1.5x the shortest run's; ghosts <= 1 %
masked.

Run: ``.venv/bin/python tests/benchmarks/long_run.py [--frames 500,1500,3000] [--masks exact,builtin,none]
[--quick] [--work DIR] [--results FILE]``. ``--quick`` is 500 frames with exact masks and unmasked. Rendered
projects are kept in ``--work`` and reused. ``--results`` keeps each row in a JSON file (a row measured again
replaces its old one), so lengths run one at a time are tabled and checked together.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import multiprocessing
import resource
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))
sys.path.append(str(Path(__file__).resolve().parent))  # volume.py; after the repo, whose packages it must not shadow

from labeling.demo import RUN_NAME, create_demo_project, exact_masks  # noqa: E402
from labeling.project import Project  # noqa: E402
from tests.support.demo_ghosts import ghost_fractions, to_demo_world  # noqa: E402

TIME_GROWTH, ATE_GROWTH, GHOST_TARGET = 1.2, 1.5, 0.01
LABELED_BY_SEGMENTER = {"builtin", "clicked"}  # mask kinds whose labels the built-in segmenter makes
CARVE_EVERY = 3


class ExactCowMasks:
    """Mask source: the exact cow masks of every demo frame, read when the tracker asks for them."""

    needs_raycast = False
    name = "exact"

    def __init__(self, run):
        self.run = run

    def mask(self, context):
        cows = exact_masks(self.run, context.frame.index)["cow"]
        return np.logical_or.reduce(cows) if cows else None


def projects(work: Path, frames: int, kinds: set[str]) -> dict[str, Path]:
    """The rendered alley of ``frames`` frames, labeled with exact and/or built-in masks (made once, reused)."""
    from volume import label  # tests/benchmarks/volume.py: one box per object on the labeling frames

    rendered = work / f"alley_{frames}" / "exact"
    if not rendered.exists():
        print(f"rendering {frames} frames into {rendered}", file=sys.stderr)
        with finished(rendered) as partial, create_demo_project(partial, frames=frames) as project:
            label(project, "exact")
    found = {"exact": rendered}
    for kind in kinds & LABELED_BY_SEGMENTER:
        folder = work / f"alley_{frames}" / kind
        if not folder.exists():
            print(f"labeling {frames} frames with the built-in segmenter ({kind})", file=sys.stderr)
            with finished(folder) as partial:
                shutil.copytree(rendered, partial, ignore=shutil.ignore_patterns("barnlab.sqlite*", "cache"))
                with create_labeled_copy(rendered, partial) as project:
                    label(project, kind)
        found[kind] = folder
    return found


@contextlib.contextmanager
def finished(folder: Path):
    """A sibling folder to build ``folder`` in, renamed to it only when the work is done (a cut-off labeling is
    never reused; its leftover is replaced the next time)."""
    partial = folder.with_name(folder.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    yield partial
    partial.rename(folder)


def create_labeled_copy(source: Path, folder: Path) -> Project:
    """An unlabeled project in ``folder`` holding ``source``'s run (frames referenced in ``folder/runs``)."""
    import dataclasses

    with Project.open(source) as original:
        run = original.run(RUN_NAME)
    frames = [dataclasses.replace(f, color_path=folder / f.color_path.relative_to(source),
                                  depth_path=folder / f.depth_path.relative_to(source)) for f in run.frames]
    project = Project.create(folder)
    project.add_run(dataclasses.replace(run, frames=frames, source=str(folder / "runs" / RUN_NAME),
                                        groundtruth=folder / run.groundtruth.relative_to(source)))
    return project


def measure(folder: str, masks: str) -> dict:
    """Track the project's demo run with ``masks`` and measure everything (runs in its own process)."""
    from reconstruction.block_budget import estimate_blocks
    from reconstruction.choices import ALLEY_TRACK_WEIGHT
    from reconstruction.evaluation import associate, evaluate
    from reconstruction.mask_sources import AnnotationMasks, ResidualMasks
    from reconstruction.silage import measure_silage
    from reconstruction.tracker import Tracker, TrackerConfig
    from reconstruction.tracking_result import STAGES, extract_mesh, extract_points
    from labeling.trajectory import read_tum

    masks, *extras = masks.split("+")
    config = TrackerConfig(device="cpu", carve_every=CARVE_EVERY if "carve" in extras else 0,
                           track_min_weight=ALLEY_TRACK_WEIGHT)
    with Project.open(folder) as project:
        run = project.run(RUN_NAME)
        estimate = estimate_blocks(run, config.voxel_size, config.block_resolution, config.depth_max, config.trunc)
        labeled = [AnnotationMasks(project, RUN_NAME, ("cow",), "nearest")]  # the project's labels (builtin, exact)
        sources = {"exact": [ExactCowMasks(run)], "builtin": labeled, "clicked": labeled, "labels": labeled,
                   "none": []}[masks] \
            + ([ResidualMasks()] if "residual" in extras else [])
        result = Tracker(config).run(run, sources)
        truth = read_tum(run.groundtruth)
        accuracy = evaluate(truth, result.trajectory)
        volume = measure_silage(project, RUN_NAME, result)
        points = extract_points(result).point.positions.numpy().astype(np.float64)
        # the model's world is the first camera's: each stretch goes into the demo's world through the camera
        # nearest to it, so that drift does not count as ghosts; the first pose alone, as before, for comparison
        # (the ATE alignment of a nearly straight path is no use here: it leaves the roll about the path free)
        true_index, estimated_index = associate(truth.timestamps, result.trajectory.timestamps)
        estimated, true_poses = result.trajectory.poses[estimated_index], truth.poses[true_index]
        first = true_poses[0] @ np.linalg.inv(estimated[0])
        worlds = [to_demo_world(points, estimated, true_poses), points @ first[:3, :3].T + first[:3, 3]]
        ghosts = ghost_fractions(worlds, run.meta["seed"], len(run.frames))
        totals = [sum(f.timings.values()) * 1000 for f in result.frames]
        return {
            "frames": len(result.frames),
            "stage_ms": {s: 1000 * float(np.mean([f.timings.get(s, 0) for f in result.frames])) for s in STAGES},
            "median_ms": float(np.median(totals)), "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "blocks": int(result.model.voxel_grid.hashmap().size()), "estimate": estimate.blocks,
            "triangles": len(extract_mesh(result).triangle.indices), "ate_m": accuracy.ate.rmse,
            "volume_error": volume.volume_m3 / run.meta["windrow_volume_m3"] - 1.0,
            "alley_m": run.meta["alley_length_m"], "ghosts": ghosts[0], "ghosts_first_pose": ghosts[1],
            "lost": result.status_counts()["lost"],
            "missed": missed_by_labels(project, run) if masks in LABELED_BY_SEGMENTER | {"labels"} else None,
        }


def missed_by_labels(project: Project, run) -> float:
    """The share of the cows' exact pixels on the labeling frames that no cow label covers."""
    cows = missed = 0
    empty = np.zeros((run.intrinsics.height, run.intrinsics.width), bool)
    for ref in run.labeling_frames():
        exact = np.any([empty, *exact_masks(run, ref.index)["cow"]], axis=0)
        labeled = np.any([empty, *(a.mask() for a in project.annotations(RUN_NAME, ref.index)
                                   if a.class_name == "cow")], axis=0)
        cows, missed = cows + np.count_nonzero(exact), missed + np.count_nonzero(exact & ~labeled)
    return missed / max(cows, 1)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", default="500,1500,3000", help="comma list of run lengths (default 500,1500,3000)")
    parser.add_argument("--masks", default="exact,builtin,none",
                        help="comma list of exact, builtin, clicked, labels, none")
    parser.add_argument("--quick", action="store_true", help="500 frames, exact masks and unmasked")
    parser.add_argument("--work", type=Path, help="folder for the rendered projects (default: a temporary one)")
    parser.add_argument("--results", type=Path, help="JSON file of rows kept across runs (read, extended, written)")
    args = parser.parse_args()
    lengths = [500] if args.quick else [int(n) for n in args.frames.split(",")]
    kinds = ["exact", "none"] if args.quick else [k.strip() for k in args.masks.split(",")]
    work = args.work or Path(tempfile.mkdtemp(prefix="barnlab-long-"))
    context = multiprocessing.get_context("spawn")
    rows = [tuple(row) for row in json.loads(args.results.read_text())] if args.results and args.results.exists() \
        else []
    for frames in lengths:
        folders = projects(work, frames, {k.partition("+")[0] for k in kinds})
        for masks in kinds:
            with context.Pool(1) as pool:  # a fresh process per run: its peak memory is this run's
                row = pool.apply(measure, (str(folders.get(masks.partition("+")[0], folders["exact"])), masks))
            rows = sorted([r for r in rows if r[:2] != (frames, masks)] + [(frames, masks, row)],
                          key=lambda r: (r[0], r[1]))
            if args.results:
                args.results.write_text(json.dumps(rows, indent=1))
            print_table(rows)
    return 0 if check_targets(rows) else 1


def print_table(rows) -> None:
    print(f"\n{'frames':>6} {'masks':16} {'alley m':>7} {'load':>5} {'mask':>5} {'ray':>5} {'track':>5} "
          f"{'integ':>5} {'median':>6} {'peak MB':>7} {'MB/m':>5} {'blocks':>7} {'estim':>7} {'tris':>8} "
          f"{'ATE mm':>6} {'mm/m':>5} {'vol err':>7} {'ghosts':>6} {'1st':>6} {'lost':>4} {'missed':>6}")
    for frames, masks, r in rows:
        s = r["stage_ms"]
        print(f"{frames:6d} {masks:16} {r['alley_m']:7.1f} {s['load']:5.0f} {s['mask']:5.0f} {s['raycast']:5.0f} "
              f"{s['track']:5.0f} {s['integrate']:5.0f} {r['median_ms']:6.0f} {r['peak_mb']:7.0f} "
              f"{r['peak_mb'] / r['alley_m']:5.0f} {r['blocks']:7d} {r['estimate']:7d} {r['triangles']:8d} "
              f"{1000 * r['ate_m']:6.1f} {1000 * r['ate_m'] / r['alley_m']:5.2f} {100 * r['volume_error']:+6.1f}% "
              f"{_percent(r['ghosts'], 2)} {_percent(r.get('ghosts_first_pose'), 2)} {r['lost']:4d} "
              f"{_percent(r.get('missed'), 1)}")
    print("ms per frame per stage (means), median ms per frame in total; peak memory of the tracking process;"
          " ghosts: model points mapped into the demo's world stretch by stretch, 1st: through the first pose only;"
          " missed: the share of the cows' pixels on the labeling frames that no cow label covers")


def _percent(share: float | None, decimals: int) -> str:
    """``share`` as a 6-character percentage, "-" where a row has none (measured before it was added)."""
    return f"{'-':>6}" if share is None else f"{100 * share:5.{decimals}f}%"


def check_targets(rows) -> bool:
    ok = True
    for masks in dict.fromkeys(m for _, m, _ in rows):
        mine = sorted((f, r) for f, m, r in rows if m == masks)
        (short, first), (long, last) = mine[0], mine[-1]
        checks = [(f"estimate covers the blocks used, at most 2x ({masks})",
                   all(r["blocks"] <= r["estimate"] <= 2 * r["blocks"] for _, r in mine))]
        if long > short:
            checks += [
                (f"median ms/frame {long} <= {TIME_GROWTH} x {short} ({masks})",
                 last["median_ms"] <= TIME_GROWTH * first["median_ms"]),
                (f"ATE per metre {long} <= {ATE_GROWTH} x {short} ({masks})",
                 last["ate_m"] / last["alley_m"] <= ATE_GROWTH * first["ate_m"] / first["alley_m"]),
            ]
        if not masks.startswith("none"):
            checks.append((f"ghosts <= {100 * GHOST_TARGET:.0f} % ({masks})",
                           all(r["ghosts"] <= GHOST_TARGET for _, r in mine)))
        for text, passed in checks:
            print(f"{'met' if passed else 'MISSED':6} {text}")
            ok &= passed
    return ok


if __name__ == "__main__":
    sys.exit(main())
