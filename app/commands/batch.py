"""`barnlab batch reconstruct|volume|embed|prelabel`: one task per run, on a process pool or a Ray cluster."""

from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("batch", help="reconstruct, measure, embed or pre-label many runs at once "
                                     "(local process pool, or a Ray cluster)")
    kinds = p.add_subparsers(dest="kind", metavar="TASK", required=True)
    from app.commands.reconstruct import add_tracking_arguments

    made = kinds.add_parser("reconstruct", help="`barnlab reconstruct` of each run, into the project cache")
    add_tracking_arguments(made)
    made = kinds.add_parser("volume", help="silage volume of each run (reconstructing it first where needed)")
    made.add_argument("--classes", default="silage", help="comma list of classes that count as feed (default silage)")
    made.add_argument("--device", choices=("cpu", "cuda"), help="default: cuda when available, else cpu")
    made = kinds.add_parser("embed", help="segmenter embeddings of each run's labeling frames")
    made.add_argument("--model", default="builtin", metavar="NAME", help="segmenter (default: builtin)")
    made.add_argument("--models", metavar="DIR", help="folder with NAME.encoder.onnx + NAME.decoder.onnx")
    made = kinds.add_parser("prelabel", help="`barnlab prelabel` of each run with a semantic ONNX model")
    made.add_argument("--model-file", required=True, metavar="M.onnx", help="model with M.json beside it")
    made.add_argument("--frames", default="labeled", choices=("labeled", "all"),
                      help="the frames selected for labeling (default) or every frame")
    made.add_argument("--overwrite", action="store_true", help="also label classes a person labeled on a frame")
    for made in kinds.choices.values():
        made.add_argument("dir", metavar="PROJECT", help="project folder or postgresql://HOST/DB")
        which = made.add_mutually_exclusive_group()
        which.add_argument("--runs", metavar="A,B", help="comma list of runs")
        which.add_argument("--all", action="store_true", help="every run of the project (the default)")
        made.add_argument("--engine", choices=("local", "ray"), default="local",
                          help="local process pool (default, no server) or Ray")
        made.add_argument("--address", metavar="ADDR",
                          help="Ray cluster address (default: start Ray on this machine)")
        made.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: CPUs, at most 4)")
        made.add_argument("--force", action="store_true", help="also redo runs whose result is current")
        made.set_defaults(run=_batch)


def _options(args) -> dict:
    """The task options: plain values, paths absolute (workers do not share our working folder)."""
    def absolute(path):
        return str(Path(path).expanduser().resolve()) if path else None

    if args.kind == "reconstruct":
        from app.commands.reconstruct import tracking_options

        options = tracking_options(args)
        return {**options, "config": options["config"].as_dict(), "model_file": absolute(options["model_file"])}
    if args.kind == "volume":
        return {"volume_classes": [c.strip() for c in args.classes.split(",") if c.strip()],
                "config": {"device": args.device}}
    if args.kind == "embed":
        from app.paths import models_dir_for

        return {"model": args.model, "models_dir": str(models_dir_for(args.models)) if args.model != "builtin" else None}
    frames = None if args.frames == "labeled" else "all"
    return {"model_file": absolute(args.model_file), "frames": frames, "overwrite": args.overwrite}


def _batch(args) -> int:
    from app.progress_bar import RunsProgress
    from labeling.errors import Cancelled
    from reconstruction.batch import batch_tasks, make_engine, run_batch

    runs = [r.strip() for r in args.runs.split(",") if r.strip()] if args.runs else None
    tasks = batch_tasks(args.dir, args.kind, runs, _options(args))
    engine = make_engine(args.engine, args.address, args.workers)
    status = RunsProgress(f"batch {args.kind} on {engine.name}")
    try:
        report = run_batch(tasks, engine, status.overall, status.run, args.force)
    except Cancelled:
        status.end()
        print("stopped; the runs finished so far are kept, nothing is half-written (run it again to go on)")
        return 130
    finally:
        engine.close()
    status.end()
    for run in report.skipped:
        print(f"{run}: current, skipped")
    for outcome in report.outcomes:
        if outcome.ok:
            print(f"{outcome.task.run}: {outcome.summary} ({outcome.seconds:.1f} s)")
        else:
            print(f"{outcome.task.run}: FAILED: {outcome.error}")
    print(report.summary())
    return 1 if report.failed else 0
