"""`barnlab propagate` (masks to the next labeled frame) and `barnlab prelabel` (semantic ONNX model)."""

from __future__ import annotations

import sys

from labeling.errors import BarnlabError


def register(sub) -> None:
    p = sub.add_parser("propagate", help="carry the masks of one frame over to another frame")
    p.add_argument("dir", metavar="PROJECT", help="project folder or postgresql://HOST/DB")
    p.add_argument("--run", dest="run_name", required=True, metavar="R")
    p.add_argument("--from", dest="source", type=int, required=True, metavar="I", help="frame with the masks")
    p.add_argument("--to", dest="target", type=int, required=True, metavar="J", help="frame to label")
    p.add_argument("--class", dest="classes", action="append", metavar="C",
                   help="only this class (repeatable; default: every class on frame I)")
    p.add_argument("--model", default="builtin", metavar="NAME",
                   help="segmenter that re-segments cows and grows silage into new view (default: builtin)")
    p.add_argument("--models", metavar="DIR", help="models folder (default: $BARNLAB_MODELS or the user folder)")
    p.add_argument("--overwrite", action="store_true",
                   help="also propagate classes a person labeled on frame J, replacing its propagated and model "
                        "masks (the person's are always kept; default: skip those classes)")
    p.set_defaults(run=_propagate)

    p = sub.add_parser("prelabel", help="propose all masks of frames with a semantic segmentation ONNX model")
    p.add_argument("dir", metavar="PROJECT", help="project folder or postgresql://HOST/DB")
    p.add_argument("--run", dest="run_name", required=True, metavar="R")
    p.add_argument("--model-file", required=True, metavar="M.onnx",
                   help="model with M.json beside it naming the classes")
    p.add_argument("--frames", default="labeled", metavar="labeled|all|I,J,...",
                   help="frames selected for labeling (default), every frame, or a list of indices")
    p.add_argument("--overwrite", action="store_true",
                   help="also label classes a person labeled on a frame, replacing its model and propagated "
                        "masks (the person's are always kept; default: skip those)")
    p.set_defaults(run=_prelabel)


def _propagate(args) -> int:
    from app.paths import models_dir_for
    from labeling.project import Project
    from labeling.propagation import propagate
    from reconstruction.odometry import relative_pose

    with Project.open(args.dir) as project:
        made = propagate(project, args.run_name, args.source, args.target, classes=args.classes,
                         segmenter_name=args.model, models_dir=models_dir_for(args.models),
                         overwrite=args.overwrite, estimate_pose=relative_pose)
    counts: dict[str, int] = {}
    for annotation in made.created:
        counts[annotation.class_name] = counts.get(annotation.class_name, 0) + 1
    summary = ", ".join(f"{n} {name}" for name, n in counts.items()) or "nothing"
    print(f"propagated {summary} from frame {args.source} to frame {args.target}"
          + (f" (replacing {len(made.replaced)} earlier automatic masks)" if made.replaced else ""))
    if made.skipped:
        print(f"skipped {', '.join(made.skipped)}: already labeled by a person on frame {args.target} "
              "(--overwrite propagates them beside the person's masks)")
    for warning in made.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    return 0


def _prelabel(args) -> int:
    import sys

    from app.progress_bar import ProgressBar
    from labeling.prelabel import PrelabelCancelled, prelabel
    from labeling.project import Project

    with Project.open(args.dir) as project:
        frames = _frame_selection(args.frames, len(project.run(args.run_name).frames))
        try:
            done = prelabel(project, args.run_name, args.model_file, frames=frames,
                            progress=ProgressBar("prelabel"), overwrite=args.overwrite)
        except PrelabelCancelled as stopped:
            print(f"\nbarnlab: {stopped}", file=sys.stderr)
            return 130
    print(f"stored {done.stored} masks" + (f", replacing {done.replaced} earlier ones" if done.replaced else ""))
    if done.skipped:
        frames_skipped = sorted({index for index, _ in done.skipped})
        print(f"skipped {len(done.skipped)} class(es) on {len(frames_skipped)} frame(s) a person already labeled "
              f"(frames {', '.join(map(str, frames_skipped[:10]))}{' ...' if len(frames_skipped) > 10 else ''}; "
              "--overwrite labels them beside the person's masks)")
    return 0


def _frame_selection(text: str, frame_count: int) -> list[int] | None:
    """``labeled`` -> None (the run's labeling frames), ``all`` -> every index, else ``I,J,...``."""
    if text == "labeled":
        return None
    if text == "all":
        return list(range(frame_count))
    try:
        return [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise BarnlabError(f"--frames takes labeled, all or a list like 0,10,20, not {text!r}") from None
