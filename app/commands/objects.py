"""`barnlab composite-objects`: a real static TUM run with synthetic walking cows and their exact masks."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("composite-objects",
                       help="composite synthetic walking cows into a static TUM run with ground truth (exact masks)")
    p.add_argument("source", help="TUM folder with depth and groundtruth.txt, e.g. ../shared/data/tum_fr1_rpy_0_119")
    p.add_argument("out", help="new folder to write (TUM layout plus masks/ and objects.json)")
    p.add_argument("--frames", type=int, help="use only the first N frames")
    p.add_argument("--objects", type=int, default=3, help="number of cows (default 3)")
    p.add_argument("--seed", type=int, default=0, help="seed of the cows' sizes, paths and coats (default 0)")
    p.add_argument("--project", metavar="DIR",
                   help="also add the run to this project, its masks as cow annotations (source groundtruth)")
    p.add_argument("--name", help="run name in the project (default: the output folder's name)")
    p.set_defaults(run=_composite)


def _composite(args) -> int:
    import dataclasses
    from pathlib import Path

    from app.progress_bar import ProgressBar
    from labeling.errors import InputError
    from labeling.project import Project
    from labeling.sources import check_run_name, tum
    from labeling.sources.common import ImportOptions
    from labeling.demo.composite import CompositeConfig, add_to_project, composite_run

    source = Path(args.source)
    if not tum.detect(source):
        raise InputError(source, "is not a TUM folder (no rgb.txt or associations.txt)")
    name = args.name or Path(args.out).name
    project = Project.open(args.project) if args.project else None
    try:
        if project is not None:
            check_run_name(project, name)
        config = CompositeConfig(objects=args.objects, seed=args.seed)
        run = composite_run(tum.read(source, ImportOptions()), args.out, config, args.frames,
                            ProgressBar("composite objects"))
        coverage = run.meta["composited_objects"]["coverage"]
        print(f"wrote {args.out}: {len(run.frames)} frames, cows cover {100 * sum(coverage) / len(coverage):.0f}% "
              f"of the image on average ({100 * max(coverage):.0f}% at most)")
        if project is not None:
            add_to_project(project, dataclasses.replace(run, name=name))
            print(f"added run {name!r} to {project.public_location} with its masks as cow annotations")
    finally:
        if project is not None:
            project.close()
    return 0
