"""Reconstruction benchmark: trajectory accuracy and speed of the masked tracker, in one table.

Parts (``--parts``, comma list, default all):

- ``demo``: the synthetic demo run (exact cow masks as annotations, exact poses):
  frame-to-model P2P with the cows masked vs unmasked.
- ``fr1``: TUM fr1_rpy (real, static, fast rotation): a plain Open3D baseline (the
  ``dense_slam`` example loop: slam.Model, track_frame_to_model, integrate,
  synthesize_model_frame; P2P, 1 cm voxels), frame-to-frame P2P and Hybrid,
  frame-to-model P2P. Target: frame-to-model ATE <= 0.03 m and no slower than the baseline.
- ``objects``: fr1_rpy with synthetic walking cows composited in
  (:mod:`labeling.demo.composite`): frame-to-model P2P clean, masked with
  the exact masks, unmasked. Targets: masked ATE <= 1.25 x clean; unmasked worse.
- ``cost``: ms per frame masked vs unmasked on the composited frames (target
  ratio <= 1.10) with the per-stage times (raycast, track, integrate).
- ``ablation``: the plain loop rendering only observed voxels (weight >= 1), and
  frame-to-model P2P on fr1_rpy with one of the tracker's corrections switched
  off each (undistortion, motion prior, raycast half-voxel correction).
- ``gap``: fr1_rpy with every other block of ``--gap`` frames (default 10) removed,
  frame-to-model P2P with and without relocalisation, against the intact run.
  Targets: with relocalisation >= 90 % of the kept frames tracked and ATE <= 2 x intact.

Run: ``.venv/bin/python tests/benchmarks/reconstruction.py [--parts fr1,objects] [--frames 120] [--quick]``.
The composited frames are cached in ``--cache`` (default ``test-artifacts/benchmark-objects``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from labeling.run import Run  # noqa: E402
from reconstruction.evaluation import EvaluationResult, evaluate  # noqa: E402
from labeling.trajectory import Trajectory, read_tum  # noqa: E402

FR1 = REPO.parent / "shared" / "data" / "tum_fr1_rpy_0_119"
PARTS = ("demo", "fr1", "objects", "cost", "ablation", "gap")
DEFAULT_PARTS = ("demo", "fr1", "objects", "cost", "gap")
TARGET_ATE = 0.03
TARGET_MASKED_RATIO = 1.25
TARGET_COST_RATIO = 1.10
TARGET_GAP_TRACKED = 0.9
TARGET_GAP_RATIO = 2.0


@dataclass
class Row:
    part: str
    case: str
    frames: int
    result: EvaluationResult | None = None
    ms: float = float("nan")
    cpu_ms: float = float("nan")
    stages: dict[str, float] | None = None
    status: str = ""
    check: str = ""


def plain_open3d(run: Run, frames: int, device: str, voxel_size: float = 0.01,
                 weight_threshold: float = -1.0) -> tuple[Trajectory, tuple[float, float]]:
    """Open3D's ``dense_slam`` example loop as it ships (pinhole intrinsics, no undistortion, no motion prior,
    ``synthesize_model_frame``'s default weight threshold -1), poses stamped with the depth timestamps;
    returns the trajectory and (wall, CPU) ms per frame."""
    import open3d as o3d
    import open3d.core as o3c
    from open3d.t.pipelines import slam

    dev = o3c.Device(device)
    k = run.intrinsics
    intrinsic = o3c.Tensor(k.matrix(), o3c.float64)
    depth_scale, depth_min, depth_max, depth_diff, trunc = run.depth_scale, 0.1, 3.0, 0.07, 8.0
    pose = o3c.Tensor(np.eye(4))
    model = slam.Model(voxel_size, 16, 2000, pose, dev)
    input_frame = slam.Frame(k.height, k.width, intrinsic, dev)
    raycast_frame = slam.Frame(k.height, k.width, intrinsic, dev)
    poses, stamps = [], []
    start, cpu = time.perf_counter(), time.process_time()
    for i, ref in enumerate(run.frames[:frames]):
        input_frame.set_data_from_image("depth", o3d.t.io.read_image(str(ref.depth_path)).to(dev))
        input_frame.set_data_from_image("color", o3d.t.io.read_image(str(ref.color_path)).to(dev))
        if i > 0:
            result = model.track_frame_to_model(input_frame, raycast_frame, depth_scale, depth_max, depth_diff)
            pose = pose @ result.transformation
        poses.append(pose.cpu().numpy())
        stamps.append(ref.depth_timestamp if ref.depth_timestamp is not None else ref.timestamp)
        model.update_frame_pose(i, pose)
        model.integrate(input_frame, depth_scale, depth_max, trunc)
        model.synthesize_model_frame(raycast_frame, depth_scale, depth_min, depth_max, trunc, False,
                                     weight_threshold)
    return Trajectory(np.array(stamps), np.array(poses)), _per_frame(start, cpu, len(poses))


def _per_frame(start: float, cpu: float, frames: int) -> tuple[float, float]:
    """Wall and CPU (all threads) milliseconds per frame since ``start`` / ``cpu``."""
    return (1000.0 * (time.perf_counter() - start) / frames, 1000.0 * (time.process_time() - cpu) / frames)


OVERRIDES: dict = {}  # TrackerConfig fields set with --set, applied to every tracker run


def track(run: Run, frames, masks=(), **config) -> tuple[object, tuple[float, float]]:
    """The tracker on the first ``frames`` frames (or on the frame indices ``frames``); returns the
    TrackingResult and (wall, CPU) ms per frame."""
    from reconstruction.tracker import Tracker, TrackerConfig

    tracker = Tracker(TrackerConfig(**{**config, **OVERRIDES}))
    indices = range(min(frames, len(run.frames))) if isinstance(frames, int) else frames
    start, cpu = time.perf_counter(), time.process_time()
    result = tracker.run(run, masks, frames=indices)
    return result, _per_frame(start, cpu, len(result.frames))


def status_text(result) -> str:
    counts = result.status_counts()
    return f"{counts['tracked']}/{counts['recovered']}/{counts['relocalised']}/{counts['lost']}"


def tracked_row(part: str, case: str, groundtruth: Trajectory, result, times: tuple[float, float],
                check: str = "") -> Row:
    return Row(part, case, len(result.frames), evaluate(groundtruth, result.trajectory), *times,
               result.stage_ms(), status_text(result), check)


def verdict(value: float, limit: float) -> str:
    return f"{'ok' if value <= limit else 'MISS'} ({value:.3g} <= {limit:g})"


def fr1_run() -> Run:
    from labeling.sources import tum
    from labeling.sources.common import ImportOptions

    if not FR1.is_dir():
        raise SystemExit(f"{FR1} is absent; the fr1 parts need the shared TUM data")
    return tum.read(FR1, ImportOptions())


def part_demo(args, rows: list[Row]) -> None:
    from labeling.demo import RUN_NAME, create_demo_project
    from reconstruction.mask_sources import AnnotationMasks

    with tempfile.TemporaryDirectory() as folder:
        project = create_demo_project(Path(folder) / "demo", size="small", with_labels=True)
        try:
            run = project.run(RUN_NAME)
            groundtruth = read_tum(run.groundtruth)
            frames = min(args.demo_frames, len(run.frames))
            masks = [AnnotationMasks(project, RUN_NAME, ("cow",), missing="nearest")]
            masked = tracked_row("demo", "F2M P2P, cows masked (annotations)", groundtruth,
                                 *track(run, frames, masks, device=args.device))
            unmasked = tracked_row("demo", "F2M P2P, unmasked", groundtruth,
                                   *track(run, frames, (), device=args.device))
        finally:
            project.close()
    unmasked.check = f"unmasked/masked ATE {unmasked.result.ate.rmse / masked.result.ate.rmse:.2f}x"
    rows += [masked, unmasked]


def part_fr1(args, rows: list[Row], cache: dict) -> None:
    run = fr1_run()
    groundtruth = read_tum(run.groundtruth)
    trajectory, plain_times = plain_open3d(run, args.frames, args.device.upper() + ":0")
    plain = Row("fr1", "plain Open3D dense_slam loop, P2P", len(trajectory), evaluate(groundtruth, trajectory),
                *plain_times, check="baseline")
    colour_stamps = Trajectory(np.array([f.timestamp for f in run.frames[:len(trajectory)]]), trajectory.poses)
    plain_colour = Row("fr1", "  same poses, colour timestamps", len(trajectory),
                       evaluate(groundtruth, colour_stamps), *plain_times)
    rows += [plain, plain_colour]
    for case, config in (("F2F P2P", dict(mode="frame-to-frame", method="p2p")),
                         ("F2F Hybrid", dict(mode="frame-to-frame", method="hybrid"))):
        rows.append(tracked_row("fr1", case, groundtruth, *track(run, args.frames, (), device=args.device, **config)))
    cache["clean"] = track(run, args.frames, (), device=args.device)
    row = tracked_row("fr1", "F2M P2P (our tracker)", groundtruth, *cache["clean"])
    row.check = (f"ATE {verdict(row.result.ate.rmse, TARGET_ATE)}; "
                 f"CPU time/baseline {verdict(row.cpu_ms / plain.cpu_ms, 1.0)}")
    rows.append(row)


def composited_run(args) -> Run:
    from labeling.demo.composite import CompositeConfig, composite_run, open_composite

    config = CompositeConfig(seed=args.seed)
    folder = Path(args.cache) / f"fr1_rpy_objects_seed{args.seed}_{args.frames}"
    if folder.is_dir():
        run = open_composite(folder)
        if run.meta["composited_objects"]["config"] == json.loads(json.dumps(dataclasses.asdict(config))):
            return run
        raise SystemExit(f"{folder} holds frames composited with other settings; delete it")
    folder.parent.mkdir(parents=True, exist_ok=True)
    return composite_run(fr1_run(), folder, config, frames=args.frames)


def part_objects(args, rows: list[Row], cache: dict) -> None:
    from reconstruction.composited_masks import CompositedMasks

    run = composited_run(args)
    groundtruth = read_tum(run.groundtruth)
    coverage = np.array(run.meta["composited_objects"]["coverage"])
    if "clean" not in cache:
        cache["clean"] = track(fr1_run(), args.frames, (), device=args.device)
    clean = tracked_row("objects", "F2M P2P, clean frames", read_tum(FR1 / "groundtruth.txt"), *cache["clean"])
    clean.check = (f"objects cover {100 * coverage.mean():.0f}% of the image on average, "
                   f">=15% in {int((coverage >= 0.15).sum())} frames")
    masked_result = track(run, args.frames, [CompositedMasks(run)], device=args.device)
    unmasked_result = track(run, args.frames, (), device=args.device)
    cache["masked"], cache["unmasked"] = masked_result, unmasked_result
    masked = tracked_row("objects", "F2M P2P, objects masked (exact)", groundtruth, *masked_result)
    unmasked = tracked_row("objects", "F2M P2P, objects unmasked", groundtruth, *unmasked_result)
    masked.check = f"masked/clean ATE {verdict(masked.result.ate.rmse / clean.result.ate.rmse, TARGET_MASKED_RATIO)}"
    unmasked.check = f"unmasked/clean ATE {unmasked.result.ate.rmse / clean.result.ate.rmse:.2f}x"
    rows += [clean, masked, unmasked]


def part_cost(args, rows: list[Row], cache: dict) -> None:
    if "masked" not in cache:
        part_objects(args, [], cache)
    for name in ("masked", "unmasked"):
        result, times = cache[name]
        rows.append(Row("cost", f"objects {name}: stage times", len(result.frames), None, *times, result.stage_ms(),
                        status_text(result)))
    rows[-2].check = f"masked/unmasked CPU time {verdict(rows[-2].cpu_ms / rows[-1].cpu_ms, TARGET_COST_RATIO)}"


def part_ablation(args, rows: list[Row], cache: dict) -> None:
    run = fr1_run()
    groundtruth = read_tum(run.groundtruth)
    trajectory, times = plain_open3d(run, args.frames, args.device.upper() + ":0", weight_threshold=1.0)
    rows.append(Row("ablation", "plain Open3D, raycast weight >= 1", len(trajectory),
                    evaluate(groundtruth, trajectory), *times))
    for case, config in (("F2M P2P without undistortion", dict(undistort=False)),
                         ("F2M P2P without motion prior", dict(motion_prior=False)),
                         ("F2M P2P, half-voxel shifted raycast", dict(raycast="shifted", bend_angle=0.0)),
                         ("F2M P2P, Open3D's raycast as it is", dict(raycast="plain", bend_angle=0.0)),
                         ("F2M P2P, refined raycast, bends kept", dict(bend_angle=0.0))):
        rows.append(tracked_row("ablation", case, groundtruth, *track(run, args.frames, (), device=args.device,
                                                                     **config)))


def part_gap(args, rows: list[Row], cache: dict) -> None:
    run = fr1_run()
    groundtruth = read_tum(run.groundtruth)
    if "clean" not in cache:
        cache["clean"] = track(run, args.frames, (), device=args.device)
    intact = tracked_row("gap", "F2M P2P, intact frames", groundtruth, *cache["clean"], check="reference")
    kept = [i for i in range(min(args.frames, len(run.frames))) if (i // args.gap) % 2 == 0]
    plain = tracked_row("gap", f"F2M P2P, gaps of {args.gap}, no relocalisation", groundtruth,
                        *track(run, kept, (), device=args.device, relocalise=False))
    result, times = track(run, kept, (), device=args.device)
    gapped = tracked_row("gap", f"F2M P2P, gaps of {args.gap}, relocalised", groundtruth, result, times)
    share = result.share()
    lost_in_model = sum(f.integrated for f in result.frames if f.status == "lost")
    tracked_ok = "ok" if share.share >= TARGET_GAP_TRACKED else "MISS"
    gapped.check = (f"tracked {tracked_ok} ({share.share:.3g} >= {TARGET_GAP_TRACKED:g}); ATE/intact "
                    f"{verdict(gapped.result.ate.rmse / intact.result.ate.rmse, TARGET_GAP_RATIO)}; "
                    f"{share.integrated} integrated, {lost_in_model} of them lost")
    plain.check = (f"{plain.status.split('/')[-1]} lost; "
                   f"ATE/intact {plain.result.ate.rmse / intact.result.ate.rmse:.1f}x")
    rows += [intact, plain, gapped]


def parse_overrides(items: list[str], parser: argparse.ArgumentParser) -> dict:
    """``FIELD=VALUE`` strings -> TrackerConfig keyword arguments, VALUE converted to the field's default type."""
    from reconstruction.tracker import TrackerConfig

    defaults = TrackerConfig()
    overrides = {}
    for item in items:
        name, _, value = item.partition("=")
        if not hasattr(defaults, name) or not value:
            parser.error(f"--set {item!r}: expected FIELD=VALUE with a TrackerConfig field")
        default = getattr(defaults, name)
        if isinstance(default, bool):
            overrides[name] = value.lower() in ("1", "true", "yes")
        elif isinstance(default, tuple):
            overrides[name] = tuple(int(v) for v in value.split(","))
        elif default is None:
            overrides[name] = value
        else:
            overrides[name] = type(default)(value)
    return overrides


def print_table(rows: list[Row], device: str) -> None:
    header = (f"{'part':8} {'case':38} {'n':>4} {'ATE m':>7} {'RPE/f m':>8} {'RPE/f °':>8} {'RPE/s m':>8} "
              f"{'RPE/s °':>8} {'ms/fr':>6} {'cpu ms':>6} {'rayc':>5} {'track':>5} {'integ':>5} "
              f"{'trk/rec/rel/lost':>16}  check")
    print(f"reconstruction benchmark on {device.upper()}: wall and CPU (all threads) ms per frame, the tracker's "
          f"stage ms; tracker overrides: {OVERRIDES or 'none'}")
    print(header)
    print("-" * len(header))
    for r in rows:
        e = r.result
        metrics = (f"{e.ate.rmse:7.4f} {e.rpe_frame_translation.rmse:8.4f} {e.rpe_frame_rotation.rmse:8.3f} "
                   f"{e.rpe_second_translation.rmse:8.4f} {e.rpe_second_rotation.rmse:8.3f}") if e else " " * 44
        stages = " ".join(f"{r.stages.get(s, 0.0):5.1f}" for s in ("raycast", "track", "integrate")) \
            if r.stages else " " * 17
        print(f"{r.part:8} {r.case:38} {r.frames:4d} {metrics} {r.ms:6.1f} {r.cpu_ms:6.1f} {stages} {r.status:>16}  {r.check}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--parts", default=",".join(DEFAULT_PARTS),
                        help=f"comma list of {', '.join(PARTS)} (default {','.join(DEFAULT_PARTS)})")
    parser.add_argument("--frames", type=int, default=120, help="fr1_rpy frames to use (default all 120)")
    parser.add_argument("--demo-frames", type=int, default=150, help="demo frames to use (default all)")
    parser.add_argument("--quick", action="store_true", help="40 fr1 frames and 50 demo frames")
    parser.add_argument("--device", default="cpu", choices=("cpu", "cuda"))
    parser.add_argument("--seed", type=int, default=0, help="seed of the composited objects")
    parser.add_argument("--gap", type=int, default=10, help="block length of the gap part (default 10)")
    parser.add_argument("--cache", default=str(REPO / "test-artifacts" / "benchmark-objects"),
                        help="folder for the composited frames (reused between runs)")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="override a TrackerConfig field in every tracker run, e.g. raycast_min_weight=1.0")
    args = parser.parse_args(argv)
    OVERRIDES.update(parse_overrides(args.set, parser))
    if args.quick:
        args.frames, args.demo_frames = min(args.frames, 40), min(args.demo_frames, 50)
    parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    unknown = [p for p in parts if p not in PARTS]
    if unknown:
        parser.error(f"unknown part(s) {', '.join(unknown)}; use {', '.join(PARTS)}")
    rows: list[Row] = []
    cache: dict = {}
    functions = {"demo": lambda: part_demo(args, rows), "fr1": lambda: part_fr1(args, rows, cache),
                 "objects": lambda: part_objects(args, rows, cache), "cost": lambda: part_cost(args, rows, cache),
                 "ablation": lambda: part_ablation(args, rows, cache), "gap": lambda: part_gap(args, rows, cache)}
    for part in PARTS:
        if part in parts:
            started = time.perf_counter()
            functions[part]()
            print(f"[{part} done in {time.perf_counter() - started:.0f} s]", file=sys.stderr)
    print_table(rows, args.device)
    return 0


if __name__ == "__main__":
    sys.exit(main())
