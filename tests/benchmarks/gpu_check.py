"""The Python part of ``gpu_check.sh``: reconstruction checks on one device, one PASS/FAIL/SKIP/INFO line each.

- ``fr1_rpy`` and ``demo``: the run reconstructed on the device and on the CPU; the device's ATE must match the
  CPU's within noise (3 mm or 20 %, whichever is larger).
- ``fps``: fr1_rpy (640x480, 1 cm voxels) with the demo's cows composited in, on the device, masked by the exact
  masks, by residuals, by both, and unmasked; each masked variant must exceed 30 frames/s on CUDA (thesis).
- ``long demo``: a long demo alley reconstructed (as the CLI tracks a robot's pass, ``--track-weight 30``) with the
  hash map sized by the estimate made before tracking;
  the estimate must hold the blocks used (at most twice them) and the model must not run out; then again from an
  eighth of the estimate (``hash map growth``): the model must grow during tracking (reconstruction.model_capacity)
  and end with the same blocks (2 %) and ATE (3 mm).
- ``onnxruntime``: with ``onnxruntime-gpu`` installed, its CUDA provider must be available.

On ``--device cpu`` (the test suite, with tiny inputs) every step runs the same code; the frame-rate target is
then only reported (INFO). Run: ``python tests/benchmarks/gpu_check.py --device cuda --work DIR``.
"""

from __future__ import annotations

import argparse
import sys
import time
from importlib import metadata
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
# This folder's reconstruction.py must not shadow the package; the checkout only after an installed barnlab,
# which gpu_check.sh wants to test.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != HERE] + [str(REPO)]

ATE_NOISE_M, ATE_NOISE_SHARE = 0.003, 0.2
FPS_TARGET = 30.0
WARMUP = 3  # frames left out of the frame rate (CUDA kernels load on the first ones)
GROWTH_SHORTFALL = 8  # the growth check starts from an eighth of the estimated blocks
failures: list[str] = []


def report(verdict: str, name: str, detail: str) -> None:
    print(f"{verdict:4} {name}: {detail}", flush=True)
    if verdict == "FAIL":
        failures.append(name)


def track(run, device: str, sources=(), frames: int | None = None, fixed_hashmap: bool | None = None, **config):
    from reconstruction.tracker import Tracker, TrackerConfig

    indices = list(range(min(frames or len(run.frames), len(run.frames))))
    return Tracker(TrackerConfig(device=device, **config), fixed_hashmap).run(run, list(sources), indices)


def ate(run, result) -> float:
    from reconstruction.evaluation import evaluate
    from labeling.trajectory import read_tum

    return evaluate(read_tum(run.groundtruth), result.trajectory).ate.rmse


def check_ate(name: str, run, device: str, sources, frames: int | None) -> None:
    ours, cpu = ate(run, track(run, device, sources, frames)), ate(run, track(run, "cpu", sources, frames))
    noise = max(ATE_NOISE_M, ATE_NOISE_SHARE * cpu)
    report("PASS" if abs(ours - cpu) <= noise else "FAIL", f"{name} ATE on {device} vs cpu",
           f"{1000 * ours:.1f} mm vs {1000 * cpu:.1f} mm (noise {1000 * noise:.1f} mm)")


class MaskFolder:
    """Mask source: ``masks/<colour file name>`` of a composited run (255 = object)."""

    needs_raycast = False
    name = "exact"

    def __init__(self, run):
        self.run = run

    def mask(self, context):
        import cv2

        path = Path(self.run.frames[context.frame.index].color_path)
        return cv2.imread(str(path.parent.parent / "masks" / path.name), cv2.IMREAD_GRAYSCALE) > 127


def check_fps(fr1, device: str, work: Path, frames: int | None) -> None:
    from labeling.demo.composite import composite_run
    from reconstruction.mask_sources import ResidualMasks

    run = composite_run(fr1, work / "fr1_cows", frames=frames)
    k = run.intrinsics
    for label, sources in (("exact masks", [MaskFolder(run)]), ("residual", [ResidualMasks()]),
                           ("exact + residual", [MaskFolder(run), ResidualMasks()]), ("unmasked", [])):
        result = track(run, device, sources, voxel_size=0.01)
        seconds = [sum(f.timings.values()) for f in result.frames[WARMUP:]] or [sum(result.frames[-1].timings.values())]
        fps = 1.0 / float(np.mean(seconds))
        name, detail = f"fps {label}", f"{fps:.1f} frames/s at {k.width}x{k.height}, 1 cm voxels on {device}"
        if device == "cpu" or label == "unmasked":
            report("INFO", name, detail)
        else:
            report("PASS" if fps > FPS_TARGET else "FAIL", name, f"{detail} (target > {FPS_TARGET:.0f})")


def check_long_demo(device: str, work: Path, frames: int) -> None:
    from labeling.demo import RUN_NAME, create_demo_project
    from reconstruction.block_budget import estimate_blocks
    from reconstruction.choices import ALLEY_TRACK_WEIGHT
    from reconstruction.tracker import TrackerConfig

    start = time.perf_counter()
    with create_demo_project(work / "long_demo", frames=frames) as project:
        run = project.run(RUN_NAME)
    rendered = time.perf_counter() - start
    c = TrackerConfig(device=device)
    estimate = estimate_blocks(run, c.voxel_size, c.block_resolution, c.depth_max, c.trunc)
    result = track(run, device, block_count=estimate.blocks, track_min_weight=ALLEY_TRACK_WEIGHT)
    used = result.model.voxel_grid.hashmap().size()
    grew = "; ".join(g.describe() for g in result.growths)  # the estimate left too little room
    ok = used <= estimate.blocks <= 2 * used and not grew
    report("PASS" if ok else "FAIL", "long demo hash map",
           f"{frames} frames ({run.meta['alley_length_m']:.0f} m, rendered in {rendered:.0f} s): {used} blocks used, "
           f"{estimate.blocks} estimated ({estimate.method}, {estimate.megabytes(c.block_resolution):.0f} MB)"
           + (f"; {grew}" if grew else ""))
    check_growth(run, device, result, estimate.blocks // GROWTH_SHORTFALL)


def check_growth(run, device: str, sized, blocks: int) -> None:
    """The run again with a hash map far too small (the guard on, as on CUDA): it must grow during tracking and
    end with the blocks and ATE of the run that was sized by the estimate."""
    from labeling.errors import BarnlabError
    from reconstruction.choices import ALLEY_TRACK_WEIGHT

    try:
        small = track(run, device, fixed_hashmap=True, block_count=blocks, track_min_weight=ALLEY_TRACK_WEIGHT)
    except BarnlabError as exc:
        report("FAIL", "hash map growth", str(exc))
        return
    used, expected = small.model.voxel_grid.hashmap().size(), sized.model.voxel_grid.hashmap().size()
    ours, theirs = ate(run, small), ate(run, sized)
    ok = bool(small.growths) and abs(used - expected) <= 0.02 * expected and abs(ours - theirs) <= ATE_NOISE_M
    report("PASS" if ok else "FAIL", "hash map growth",
           f"from {blocks} blocks on {device}: {len(small.growths)} growths to "
           f"{small.model.voxel_grid.hashmap().capacity()}, {used} blocks used (sized run {expected}), "
           f"ATE {1000 * ours:.1f} mm (sized run {1000 * theirs:.1f} mm)")


def check_onnxruntime() -> None:
    try:
        version = metadata.version("onnxruntime-gpu")
    except metadata.PackageNotFoundError:
        report("SKIP", "onnxruntime CUDA provider", "onnxruntime-gpu is not installed")
        return
    from labeling.segmenters.sam_contract import providers

    found = providers()
    report("PASS" if "CUDAExecutionProvider" in found else "FAIL", "onnxruntime CUDA provider",
           f"onnxruntime-gpu {version}: {', '.join(found)}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", choices=("cuda", "cpu"), default="cuda")
    parser.add_argument("--work", type=Path, required=True, help="an empty folder for the projects")
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "tum_fr1_rpy_0_119",
                        help="the TUM fr1_rpy folder (default ../shared/data/tum_fr1_rpy_0_119)")
    parser.add_argument("--frames", type=int, help="frames of fr1_rpy and the demo (default all)")
    parser.add_argument("--long-frames", type=int, default=600, help="frames of the long demo (default 600)")
    args = parser.parse_args(argv)
    failures.clear()
    from labeling.demo import RUN_NAME, create_demo_project
    from labeling.project import Project
    from labeling.sources import import_run
    from reconstruction.mask_sources import AnnotationMasks

    args.work.mkdir(parents=True, exist_ok=True)
    with Project.create(args.work / "fr1") as project:
        fr1 = project.run(import_run(project, args.data).name)
    check_ate("fr1_rpy", fr1, args.device, [], args.frames)
    with create_demo_project(args.work / "demo", with_labels=True, frames=args.frames or 120) as project:
        demo = project.run(RUN_NAME)
        check_ate("demo", demo, args.device, [AnnotationMasks(project, RUN_NAME, ("cow",), "nearest")], None)
    check_fps(fr1, args.device, args.work, args.frames)
    check_long_demo(args.device, args.work, args.long_frames)
    check_onnxruntime()
    print("FAIL: " + ", ".join(failures) if failures else "PASS: every check", flush=True)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
