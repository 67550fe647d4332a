"""`barnlab evaluate`: ATE and RPE of an estimated trajectory against ground truth."""

from __future__ import annotations

import json


def register(sub) -> None:
    p = sub.add_parser("evaluate", help="ATE and RPE of a TUM trajectory against ground truth")
    p.add_argument("groundtruth", help="ground-truth trajectory (TUM format: timestamp tx ty tz qx qy qz qw)")
    p.add_argument("estimate", help="estimated trajectory (TUM format), e.g. OUT/trajectory.tum of reconstruct")
    p.add_argument("--max-diff", type=float, default=0.02, metavar="S",
                   help="largest timestamp difference (seconds) for pairing poses (default 0.02)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(run=_evaluate)


def _evaluate(args) -> int:
    from reconstruction.evaluation import evaluate
    from labeling.trajectory import read_tum

    result = evaluate(read_tum(args.groundtruth), read_tum(args.estimate), args.max_diff)
    if args.json:
        print(json.dumps(result.as_dict(), indent=2))
        return 0
    print(f"matched {result.matched} of {result.estimate_poses} estimated poses "
          f"(ground truth has {result.groundtruth_poses}, max difference {args.max_diff} s)")
    print(f"{'metric':28} {'rmse':>9} {'mean':>9} {'median':>9} {'max':>9} {'pairs':>6}")
    rows = (("ATE (m)", result.ate),
            ("RPE 1 frame, translation (m)", result.rpe_frame_translation),
            ("RPE 1 frame, rotation (deg)", result.rpe_frame_rotation),
            ("RPE 1 s, translation (m)", result.rpe_second_translation),
            ("RPE 1 s, rotation (deg)", result.rpe_second_rotation))
    for name, stats in rows:
        print(f"{name:28} {stats.rmse:9.4f} {stats.mean:9.4f} {stats.median:9.4f} {stats.max:9.4f} {stats.count:6d}")
    return 0
