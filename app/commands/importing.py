"""`barnlab import`: add a recording (TUM folder, image folders, RealSense .bag/.db3, video) to a project as a run."""

from __future__ import annotations

import argparse

from labeling.choices import SOURCE_FORMATS, TUM_CAMERAS


def register(sub) -> None:
    p = sub.add_parser("import", help="import a recording as a run (frames in folders are referenced, "
                                      "RealSense and video frames are extracted into the project)")
    p.add_argument("dir", metavar="PROJECT", help="project folder or postgresql://HOST/DB")
    p.add_argument("source", help="TUM folder, folder of color/ (+ depth/) images, RealSense .bag/.db3 or video file")
    p.add_argument("--name", help="run name (default: the source's folder or file name)")
    p.add_argument("--format", choices=SOURCE_FORMATS, help="source format (default: detected)")
    p.add_argument("--stride", type=_positive_int, default=1, metavar="N",
                   help="label every Nth frame (all frames are kept for reconstruction; default 1)")
    p.add_argument("--camera", choices=TUM_CAMERAS, help="TUM camera preset (default: from the folder name, "
                                                     "else the ROS default 525/525/319.5/239.5)")
    p.add_argument("--intrinsics", type=_intrinsics, metavar="FX,FY,CX,CY", help="pinhole intrinsics in pixels")
    p.add_argument("--depth-scale", type=float, metavar="S",
                   help="depth units per metre (default: TUM 5000, folders camera.json or 1000, RealSense the "
                        "depth sensor's depth units)")
    p.add_argument("--fps", type=float, metavar="F", help="frame rate for timestamps when the source has none "
                                                          "(default 15)")
    p.add_argument("--start", type=float, default=0.0, metavar="S",
                   help="RealSense: skip the first S seconds of the recording")
    p.add_argument("--duration", type=float, metavar="S", help="RealSense: import S seconds (default: to the end)")
    p.set_defaults(run=_import)


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _intrinsics(text: str) -> tuple[float, float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 4:
        raise argparse.ArgumentTypeError(f"expected four numbers fx,fy,cx,cy, got {text!r}")
    return values


def _import(args) -> int:
    from app.progress_bar import ProgressBar
    from labeling.project import Project
    from labeling.sources import import_run, import_summary

    with Project.open(args.dir) as project:
        info = import_run(project, args.source, name=args.name, format=args.format, stride=args.stride,
                          camera=args.camera, intrinsics=args.intrinsics, depth_scale=args.depth_scale,
                          fps=args.fps, start=args.start, duration=args.duration,
                          progress=ProgressBar(f"import {args.source}"))
        print(import_summary(project.run(info.name)))
    return 0
