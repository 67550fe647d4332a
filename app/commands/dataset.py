"""`barnlab split`, `splits`, `export`, `export-paths` and `import-coco`: leak-free splits and training-set files."""

from __future__ import annotations

import json

from labeling.choices import EXPORT_FORMATS, SPLIT_MODES
from labeling.export.lists import PATH_MODES


def register(sub) -> None:
    p = sub.add_parser("split", help="plan run-wise temporal train/val folds (with buffers) and store them")
    p.add_argument("dir", metavar="PROJECT", help="project folder or postgresql://HOST/DB")
    p.add_argument("--name", required=True, help="name to store the split under")
    p.add_argument("--mode", choices=SPLIT_MODES, default="blocks",
                   help="blocks: K contiguous blocks per run (default); leave-one-run-out: one fold per run")
    p.add_argument("--folds", type=int, default=5, metavar="K", help="number of folds in blocks mode (default 5)")
    buffer = p.add_mutually_exclusive_group()
    buffer.add_argument("--buffer", type=int, default=0, metavar="N",
                        help="leave frames within N frame indices of a validation block out of training")
    buffer.add_argument("--buffer-seconds", type=float, metavar="S",
                        help="leave frames within S seconds of a validation block out of training")
    p.add_argument("--test-run", action="append", default=[], metavar="RUN",
                   help="hold this run out as test data (repeatable)")
    p.add_argument("--seed", type=int, default=0, help="seed of the block permutation (default 0)")
    p.add_argument("--force", action="store_true", help="replace a stored split of the same name")
    p.add_argument("--json", action="store_true", help="print the balance report as JSON")
    p.set_defaults(run=_split)

    p = sub.add_parser("splits", help="list, show or delete the stored splits")
    p.add_argument("dir", metavar="PROJECT", help="project folder or postgresql://HOST/DB")
    action = p.add_mutually_exclusive_group()
    action.add_argument("--show", metavar="NAME", help="parameters, per-run timeline and balance of one split")
    action.add_argument("--delete", metavar="NAME", help="delete a stored split")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(run=_splits)

    p = sub.add_parser("export", help="write a COCO or semantic-segmentation training set")
    p.add_argument("dir", metavar="PROJECT", help="project folder or postgresql://HOST/DB")
    p.add_argument("out", help="export folder (created; must be empty unless --force)")
    p.add_argument("--format", choices=EXPORT_FORMATS, required=True)
    p.add_argument("--split", metavar="NAME", help="stored split to write per fold and role")
    p.add_argument("--paths", choices=PATH_MODES,
                   help="semantic: list images by absolute path (default; loads from any working directory) "
                        "or relative to OUT (movable)")
    p.add_argument("--force", action="store_true", help="replace OUT if it is an unchanged earlier export")
    p.set_defaults(run=_export)

    p = sub.add_parser("export-paths", help="rewrite a semantic export's image lists after moving it")
    p.add_argument("out", help="export folder, where it lies now")
    p.add_argument("--root", metavar="DIR", help="write absolute paths under DIR instead of OUT (where another "
                                                  "machine mounts the export)")
    p.add_argument("--paths", choices=PATH_MODES, help="switch the path mode (default: keep it)")
    p.set_defaults(run=_export_paths)

    p = sub.add_parser("import-coco", help="import masks from a COCO instances JSON (CVAT, other tools)")
    p.add_argument("dir", metavar="PROJECT", help="project folder or postgresql://HOST/DB")
    p.add_argument("file", help="COCO instances JSON")
    p.add_argument("--run", dest="run_name", metavar="RUN", help="match images only against this run")
    p.add_argument("--skip-invalid", action="store_true",
                   help="skip segmentations that do not fit their frame and list them (default: import nothing)")
    p.add_argument("--json", action="store_true", help="print the import report as JSON")
    p.set_defaults(run=_import)


def _split(args) -> int:
    from labeling.project import Project
    from labeling.split_balance import balance_report
    from labeling.splits import SplitPlan, describe_split, plan_split, save_split

    plan = SplitPlan(args.mode, args.folds, args.buffer, args.buffer_seconds, tuple(args.test_run), args.seed)
    with Project.open(args.dir) as project:
        result = plan_split(project, plan)
        save_split(project, args.name, result, replace=args.force)
        report = balance_report(project, result)
    if args.json:
        print(json.dumps({"name": args.name, "params": result.params, "balance": report.to_dict()}, indent=2))
        return 0
    print(f"stored split {args.name!r}: {describe_split(result.params)}")
    _print_balance(report)
    return 0


def _splits(args) -> int:
    from labeling.project import Project
    from labeling.split_balance import balance_report
    from labeling.splits import describe_split, load_split

    with Project.open(args.dir, write=bool(args.delete)) as project:
        if args.delete:
            project.delete_split(args.delete)
            print(f"deleted split {args.delete!r}")
            return 0
        if args.show:
            result = load_split(project, args.show)
            report = balance_report(project, result)
            timeline = {fold: result.timeline(fold) for fold in range(result.folds)}
            if args.json:
                print(json.dumps({"name": args.show, "params": result.params, "timeline": timeline,
                                  "balance": report.to_dict()}, indent=2))
                return 0
            print(f"split {args.show!r}: {describe_split(result.params)}")
            for fold, runs in timeline.items():
                print(f"fold {fold}:")
                for run, spans in runs.items():
                    print(f"  {run:20} " + " ".join(f"{role}[{a}-{b}]" for a, b, role in spans))
            _print_balance(report)
            return 0
        splits = project.splits()
    if args.json:
        print(json.dumps([{"name": s.name, "params": s.params, "created": s.created} for s in splits], indent=2))
    elif not splits:
        print("no splits; plan one with `barnlab split DIR --name NAME`")
    for s in [] if args.json else splits:
        print(f"{s.name:20} {describe_split(s.params)}")
    return 0


def _print_balance(report) -> None:
    names = report.classes
    print(f"{'fold':>4} {'role':7} {'frames':>7}  " + " ".join(f"{n + ' px':>12} {n + ' %':>8}" for n in names))
    for row in report.rows:
        fold = "-" if row.fold is None else str(row.fold)
        print(f"{fold:>4} {row.role:7} {row.frames:7d}  "
              + " ".join(f"{row.pixels[n]:12d} {100 * row.fraction[n]:7.1f}%" for n in names))
    for warning in report.warnings:
        print(f"warning: {warning}")


def _export(args) -> int:
    from app.progress_bar import ProgressBar
    from labeling.export import export
    from labeling.project import Project

    with Project.open(args.dir, write=False) as project:
        manifest = export(project, args.out, args.format, args.split, args.force, ProgressBar("export"), args.paths)
    counts = manifest["counts"]
    per_class = ", ".join(f"{n} {c}" for n, c in counts["annotations"].items())
    print(f"exported {counts['frames']} frames ({per_class}) as {args.format} to {args.out}")
    if manifest.get("paths"):
        print(f"image lists hold {manifest['paths']} paths")
    print(f"content hash {manifest['content_hash']}")
    if counts["annotated_frames_not_in_split"]:
        print(f"warning: {counts['annotated_frames_not_in_split']} annotated frames are not in split "
              f"{args.split!r} (annotated after it was planned); plan it again to include them")
    return 0


def _export_paths(args) -> int:
    from labeling.export.paths import rebase_export

    manifest = rebase_export(args.out, args.root, args.paths)
    where = f"absolute under {manifest['root']}" if manifest["root"] else f"relative to {args.out}"
    print(f"image lists of {args.out} now list paths {where}")
    return 0


def _import(args) -> int:
    from app.progress_bar import ProgressBar
    from labeling.import_coco import import_coco
    from labeling.project import Project

    with Project.open(args.dir) as project:
        report = import_coco(project, args.file, args.run_name, ProgressBar("import"), args.skip_invalid)
    if args.json:
        print(json.dumps(report.to_dict(), indent=2))
        return 0
    per_class = ", ".join(f"{n} {c}" for n, c in report.per_class.items()) or "none"
    print(f"imported {report.imported} annotations ({per_class}) on {report.matched_images} matched images")
    for label, names in (("unmatched", report.unmatched_images), ("ambiguous", report.ambiguous_images)):
        if names:
            shown = ", ".join(names[:10]) + (f", ... ({len(names) - 10} more)" if len(names) > 10 else "")
            print(f"warning: {len(names)} {label} images: {shown}")
    for name, count in report.unknown_categories.items():
        print(f"warning: unknown category {name!r}: {count} annotations skipped (add the class to import them)")
    for reason, count in report.skipped.items():
        print(f"skipped {count} annotations: {reason}")
    for problem in report.invalid[:10]:
        print(f"  {problem}")
    if len(report.invalid) > 10:
        print(f"  ... ({len(report.invalid) - 10} more; --json lists them all)")
    return 0
