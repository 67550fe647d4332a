"""`barnlab annotations`: list one frame's annotations, or delete one by id (e.g. a mask that does not fit)."""

from __future__ import annotations

import json
import time


def register(sub) -> None:
    p = sub.add_parser("annotations", help="list the annotations of one frame, or delete one of them by id")
    p.add_argument("dir", metavar="PROJECT", help="project folder or postgresql://HOST/DB")
    p.add_argument("--run", dest="run_name", required=True, metavar="R")
    p.add_argument("--frame", type=int, required=True, metavar="I", help="frame index (0-based)")
    p.add_argument("--delete", type=int, metavar="ID", help="delete the annotation with this id from the frame")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(run=_annotations)


def _annotations(args) -> int:
    from dataclasses import asdict

    from labeling.actions import delete_annotation
    from labeling.frame_annotations import frame_annotations
    from labeling.project import Project
    from labeling.project_team import UNKNOWN_AUTHOR

    with Project.open(args.dir, write=args.delete is not None) as project:
        if args.delete is not None:
            gone = delete_annotation(project, args.run_name, args.frame, args.delete)
            print(f"deleted annotation {gone.id} ({gone.class_name}, {gone.source}, {gone.area} pixels) "
                  f"from {gone.run} frame {gone.frame_index}")
            return 0
        rows = frame_annotations(project, args.run_name, args.frame)
    if args.json:
        print(json.dumps([asdict(row) for row in rows], indent=2))
        return 0
    if not rows:
        print(f"{args.run_name} frame {args.frame} has no annotations")
        return 0
    print(f"{'id':>6} {'class':12} {'source':11} {'area':>8} {'bbox x,y,w,h':19} {'author':12} updated")
    for row in rows:
        bbox = ",".join(f"{v:g}" for v in row.bbox) if row.bbox else "-"
        updated = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(row.updated))
        author = row.author or UNKNOWN_AUTHOR
        print(f"{row.id:6d} {row.class_name:12} {row.source:11} {row.area:8d} {bbox:19} {author:12} {updated}"
              + (f"  INVALID: {row.problem} (delete it with --delete {row.id})" if row.problem else ""))
    return 0
