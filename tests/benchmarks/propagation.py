"""Propagation quality on the demo run: IoU against the exact masks after 1 and after 5 labeled-frame steps.

From the exact masks of a labeled frame, ``labeling.propagation.propagate`` carries
the masks to the next labeled frame, then chains: each step propagates the
previous step's result (never the exact masks again). Several chains start at
different labeled frames; the table averages them per class:

- silage with the relative pose from masked RGB-D odometry (what the command does),
  and with the ground-truth pose for comparison;
- cows per instance (each propagated mask against the exact mask of the cow it
  started from, over the tracked cows still in view; a lost cow scores 0) and as a
  class (union of the instances; cows that come into view later are misses:
  propagation cannot know them).

Run: ``.venv/bin/python tests/benchmarks/propagation.py [--dir DEMO_PROJECT] [--model NAME --models DIR]``
(without ``--dir`` the demo project is rendered into a temporary folder, about a minute).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from labeling.demo.demo_run import create_demo_project, read_labels  # noqa: E402
from labeling.demo.scene import FIRST_COW, SILAGE  # noqa: E402
from labeling.project import Project  # noqa: E402
from labeling.propagation import propagate  # noqa: E402
from reconstruction.odometry import relative_pose  # noqa: E402
from labeling.trajectory import read_tum  # noqa: E402

STEPS = 5
CHAINS = 3  # chains start at evenly spaced labeled frames
MIN_VISIBLE = 100  # pixels: a tracked cow with less of it in view on the target frame is not scored


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else 1.0


def groundtruth_pose(run, trajectory, source: int, target: int) -> np.ndarray:
    """target_from_source from the run's TUM ground truth (world_from_camera, matched by nearest timestamp)."""
    def pose(index: int) -> np.ndarray:
        stamp = run.frames[index].depth_timestamp or run.frames[index].timestamp
        return trajectory.poses[int(np.argmin(np.abs(trajectory.timestamps - stamp)))]

    return np.linalg.inv(pose(target)) @ pose(source)


def run_chain(project: Project, labeled: list[int], classes: list[str], pose_source: str, args) -> dict:
    """One chain over ``labeled`` frames; per step the IoUs and the seconds per propagate call."""
    run = project.run("demo")
    trajectory = read_tum(run.groundtruth) if pose_source == "groundtruth" else None
    start = labeled[0]
    labels = read_labels(run, start)
    instance = {}
    for value in np.unique(labels):
        name = "silage" if value == SILAGE else "cow" if value >= FIRST_COW else None
        if name in classes:
            instance[project.add_annotation("demo", start, name, labels == value, "groundtruth").id] = int(value)
    tracked = {value for value in instance.values() if value >= FIRST_COW}
    steps = []
    for source, target in zip(labeled, labeled[1:]):
        pose = groundtruth_pose(run, trajectory, source, target) if trajectory is not None else None
        began = time.perf_counter()
        made = propagate(project, "demo", source, target, classes=classes, segmenter_name=args.model,
                         models_dir=args.models, target_from_source=pose,
                         estimate_pose=relative_pose).created
        seconds = time.perf_counter() - began
        for annotation in made:
            instance[annotation.id] = instance[annotation.prompts["from"]["annotation"]]
        truth = read_labels(run, target)
        result = {"seconds": seconds}
        if "silage" in classes:
            silage = [a.mask() for a in made if a.class_name == "silage"]
            result["silage"] = iou(silage[0] if silage else np.zeros(truth.shape, bool), truth == SILAGE)
        if "cow" in classes:
            found = {instance[a.id]: a.mask() for a in made if a.class_name == "cow"}
            visible = [v for v in tracked if np.count_nonzero(truth == v) >= MIN_VISIBLE]
            result["cow_instances"] = [iou(found[v], truth == v) if v in found else 0.0 for v in visible]
            union = np.zeros(truth.shape, bool)
            for mask in found.values():
                union |= mask
            result["cow_class"] = iou(union, truth >= FIRST_COW)
        steps.append(result)
    for annotation in project.annotations("demo"):
        if annotation.frame_index in labeled:
            project.delete_annotation(annotation.id)
    return {"steps": steps}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dir", type=Path, help="an existing demo project (barnlab demo DIR) to reuse")
    parser.add_argument("--model", default="builtin", help="segmenter (default builtin)")
    parser.add_argument("--models", help="models folder for --model")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as temp:
        if args.dir:
            project = Project.open(args.dir)
        else:
            print("rendering the demo project ...", file=sys.stderr)
            project = create_demo_project(Path(temp) / "demo")
        with project:
            run = project.run("demo")
            labeled = [f.index for f in run.labeling_frames()]
            trajectory = read_tum(run.groundtruth)
            moves = [np.linalg.norm(groundtruth_pose(run, trajectory, a, b)[:3, 3])
                     for a, b in zip(labeled, labeled[1:])]
            spacing = (labeled[1] - labeled[0], float(np.mean(moves)))
            if project.annotations("demo"):
                raise SystemExit(f"{project.folder} already holds annotations; use a fresh demo project")
            last_start = len(labeled) - 1 - STEPS
            starts = [labeled[int(i)] for i in np.linspace(0, last_start, CHAINS).round()]
            chains = {"odometry": [], "groundtruth": []}
            for start in starts:
                frames = labeled[labeled.index(start):labeled.index(start) + STEPS + 1]
                chains["odometry"].append(run_chain(project, frames, ["cow", "silage"], "odometry", args))
                chains["groundtruth"].append(run_chain(project, frames, ["silage"], "groundtruth", args))
    print_table(chains, starts, args.model, spacing)
    return 0


def print_table(chains: dict, starts: list[int], model: str, spacing: tuple[int, float]) -> None:
    def mean(pose: str, key: str, step: int) -> float:
        return float(np.mean(np.hstack([c["steps"][step][key] for c in chains[pose]])))

    print(f"\nPropagation on the demo run, segmenter {model!r}: {len(starts)} chains of {STEPS} labeled-frame steps "
          f"({spacing[0]} frames, {100 * spacing[1]:.0f} cm apart) starting at frames {', '.join(map(str, starts))}; "
          "mean IoU vs exact masks\n")
    print(f"{'class':22} {'pose':12} " + " ".join(f"{'step ' + str(s + 1):>7}" for s in range(STEPS)))
    rows = [("silage", "odometry", "odometry", "silage"), ("silage", "groundtruth", "groundtruth", "silage"),
            ("cow (per instance)", "-", "odometry", "cow_instances"),
            ("cow (class union)", "-", "odometry", "cow_class")]
    for label, shown, pose, key in rows:
        print(f"{label:22} {shown:12} " + " ".join(f"{mean(pose, key, s):7.3f}" for s in range(STEPS)))
    seconds = [step["seconds"] for c in chains["odometry"] for step in c["steps"]]
    print(f"\nmedian time per propagate call (cows + silage, odometry, embedding included): "
          f"{np.median(seconds):.2f} s")


if __name__ == "__main__":
    sys.exit(main())
