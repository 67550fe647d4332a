"""`barnlab new`, `barnlab info`, `barnlab check` and `barnlab gui`."""

from __future__ import annotations

import json

from app.display import check_display


def register(sub) -> None:
    p = sub.add_parser("new", help="create an empty project: a folder, or postgresql://HOST/DB (an empty database)")
    p.add_argument("dir", metavar="PROJECT")
    p.set_defaults(run=_new)

    p = sub.add_parser("info", help="runs, frame counts and labeled counts per class")
    p.add_argument("dir", metavar="PROJECT", help="project folder or postgresql://HOST/DB")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(run=_info)

    p = sub.add_parser("check", help="check the project database: integrity, schema, readable rows, masks")
    p.add_argument("dir", metavar="PROJECT", help="local project folder (a shared project's server checks itself)")
    p.add_argument("--masks", action="store_true",
                   help="decode every mask too (thorough; about 1 ms per 640x480 mask)")
    p.add_argument("--recover", metavar="OUT",
                   help="write the readable rows into a new project folder OUT (decodes every mask)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(run=_check)

    p = sub.add_parser("gui", help="open the app (the default when no command is given)")
    p.add_argument("project", nargs="?", help="project folder to open")
    p.set_defaults(run=_gui)


def _new(args) -> int:
    from labeling.project import Project

    with Project.create(args.dir) as project:
        print(f"created project {project.public_location}")
    return 0


def project_summary(project) -> dict:
    """The facts `info` prints, as plain data."""
    from labeling.sources import realsense

    runs = []
    for info in project.runs():
        run = project.run(info.name)
        k = run.intrinsics
        runs.append({
            "name": info.name, "format": info.source_format, "source": run.source,
            "frames": info.frame_count, "labeling_frames": info.labeling_count, "has_depth": run.has_depth,
            "first_timestamp": run.frames[0].timestamp, "last_timestamp": run.frames[-1].timestamp,
            "intrinsics": {"width": k.width, "height": k.height, "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy,
                           "distortion": list(k.distortion)},
            "depth_scale": run.depth_scale, "groundtruth": str(run.groundtruth) if run.groundtruth else None,
            "labeled": project.labeled_counts(info.name),
            "recording": realsense.notes(run.meta) if run.source_format == "realsense" else None,
        })
    return {"project": project.public_location,
            "classes": [{"name": c.name, "color": c.color, "priority": c.priority} for c in project.classes()],
            "runs": runs, "splits": [s.name for s in project.splits()],
            "annotators": [p._asdict() for p in project.progress_by_person()]}


def _info(args) -> int:
    from labeling.project import Project
    from labeling.project_team import PersonProgress

    with Project.open(args.dir, write=False) as project:
        summary = project_summary(project)
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(f"project {summary['project']}")
    print("classes: " + ", ".join(f"{c['name']} (priority {c['priority']})" for c in summary["classes"]))
    names = [c["name"] for c in summary["classes"]]
    print(f"{'run':24} {'frames':>7} {'label':>6} {'depth':>5}  " + " ".join(f"{n:>8}" for n in names))
    for run in summary["runs"]:
        depth = "yes" if run["has_depth"] else "no"
        print(f"{run['name']:24} {run['frames']:7d} {run['labeling_frames']:6d} {depth:>5}  "
              + " ".join(f"{run['labeled'].get(n, 0):8d}" for n in names))
        if run["recording"]:
            print(f"  {run['recording']}")
    if summary["splits"]:
        print("splits: " + ", ".join(summary["splits"]))
    if summary["annotators"]:
        print("annotators: " + "; ".join(PersonProgress(**p).describe() for p in summary["annotators"]))
    return 0


def _check(args) -> int:
    """Exit 0 when the project is healthy, 1 when it has problems (also when --recover copied what it could)."""
    from labeling.errors import InputError
    from labeling.project_check import check_project, recover_project
    from labeling.project_location import is_url, public_url

    if is_url(args.dir):
        raise InputError(public_url(args.dir), "`barnlab check` reads local project files (SQLite) only; a shared "
                                               "project's server keeps its own pages consistent")
    if args.recover:
        report, copied = recover_project(args.dir, args.recover)
    else:
        report, copied = check_project(args.dir, decode_masks=args.masks), None
    if args.json:
        print(json.dumps({**report.to_dict(), **({"recovered": copied} if copied is not None else {})}, indent=2))
    else:
        print("\n".join(report.lines(hint=copied is None)))
        if copied is not None:
            print(f"recovered project written to {args.recover}: "
                  + ", ".join(f"{name} {n}/{len(report.tables[name].rows)}" for name, n in copied.items())
                  + " rows (copied/readable); its frames are the ones in " + str(report.path.parent))
    return 0 if report.healthy else 1


def _gui(args) -> int:
    check_display()
    from app.main_window import run_app

    return run_app(args.project)
