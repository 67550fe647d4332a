"""`barnlab reconstruct`: masked TSDF tracking of one run."""

from __future__ import annotations

from reconstruction.choices import (ALLEY_TRACK_WEIGHT, DEVICES, FRAME_SELECTIONS, MISSING_POLICIES,
                                   ODOMETRY_METHODS, RAYCAST_SURFACES, TRACKING_MODES)


def register(sub) -> None:
    p = sub.add_parser("reconstruct", help="track a run with dynamic objects masked out and build its TSDF model")
    p.add_argument("dir", metavar="PROJECT", help="project folder or postgresql://HOST/DB")
    p.add_argument("--run", dest="run_name", required=True, metavar="R", help="run to reconstruct")
    add_tracking_arguments(p)
    p.add_argument("--out", help="result folder (default: the project's cache, where the app finds it)")
    p.set_defaults(run=_reconstruct)


def add_tracking_arguments(p) -> None:
    """The masking and tracker options, shared with `barnlab batch reconstruct|volume`."""
    p.add_argument("--mask-source", default="annotations", metavar="SOURCES",
                   help="annotations, model, residual or none; a comma list combines them (default annotations)")
    p.add_argument("--classes", default="cow", help="comma list of classes to mask out (default cow)")
    p.add_argument("--missing-masks", choices=MISSING_POLICIES, default="skip",
                   help="frames without annotations: no mask, or the nearest labeled frame's mask grown by the gap")
    p.add_argument("--model-file", help="semantic ONNX model for --mask-source model")
    p.add_argument("--method", choices=ODOMETRY_METHODS, default="p2p",
                   help="odometry error (default p2p)")
    p.add_argument("--mode", choices=TRACKING_MODES, default="frame-to-model")
    p.add_argument("--voxel", type=float, default=0.01, help="voxel size in metres (default 0.01)")
    p.add_argument("--depth-max", type=float, default=3.0, help="ignore depth beyond this many metres (default 3)")
    p.add_argument("--device", choices=DEVICES, help="default: cuda when available, else cpu")
    p.add_argument("--raycast", choices=RAYCAST_SURFACES, default="refined",
                   help="model surface to track against: sub-voxel (default), half-voxel shifted, or Open3D's as is")
    p.add_argument("--bend-angle", type=float, default=30.0, metavar="DEG",
                   help="leave model pixels near bends sharper than this out of tracking (default 30; 0: keep them)")
    p.add_argument("--track-weight", type=float, default=ALLEY_TRACK_WEIGHT, metavar="FRAMES",
                   help="track against model surface fused from at least this many frames (default 30: holds a "
                        "robot's heading along an alley; 0 for a hand-held camera: all surface)")
    p.add_argument("--carve-every", type=int, default=0, metavar="N",
                   help="clear model surface that every Nth integrated frame sees through (default 0: off)")
    p.add_argument("--frames", choices=(*FRAME_SELECTIONS, "labeled"), default="all",
                   help="every frame, or only the frames with annotations (labeled: deprecated name of annotated)")


def tracking_options(args) -> dict:
    """The options of :func:`add_tracking_arguments` as keyword arguments of the reconstruction core."""
    import sys

    from reconstruction.tracker import TrackerConfig

    config = TrackerConfig(method=args.method, mode=args.mode, voxel_size=args.voxel, depth_max=args.depth_max,
                           device=args.device, carve_every=args.carve_every, raycast=args.raycast,
                           bend_angle=args.bend_angle, track_min_weight=args.track_weight)
    if args.frames == "labeled":  # prelabel's 'labeled' means the labeling frames: this one was renamed
        print("warning: --frames labeled is deprecated, use --frames annotated", file=sys.stderr)
        args.frames = "annotated"
    return {"config": config, "mask_source": args.mask_source,
            "classes": [c.strip() for c in args.classes.split(",") if c.strip()],
            "missing": args.missing_masks, "model_file": args.model_file, "frames": args.frames}


def _reconstruct(args) -> int:
    import sys

    from app.progress_bar import ProgressBar
    from labeling.project import Project
    from reconstruction.pipeline import reconstruct

    with Project.open(args.dir) as project:
        done = reconstruct(project, args.run_name, **tracking_options(args), out=args.out,
                           progress=ProgressBar(f"reconstruct {args.run_name}"))
    print(done.describe())
    share = done.share()
    print(share.text())
    if share.low:
        print(share.warning(), file=sys.stderr)
    for warning in done.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    print(f"wrote {done.folder}")
    return 0
