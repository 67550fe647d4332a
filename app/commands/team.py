"""`barnlab claims` and `barnlab claim`: who has which frame open, and claiming or releasing one from a script."""

from __future__ import annotations

import json
import time


def register(sub) -> None:
    p = sub.add_parser("claims", help="the frames annotators have open (claimed), by run")
    p.add_argument("dir", help="project folder")
    p.add_argument("--run", dest="run_name", metavar="R", help="only this run (default: every run)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(run=_claims)

    p = sub.add_parser("claim", help="claim a frame as the app does when it opens it (or --release the claim)")
    p.add_argument("dir", help="project folder")
    p.add_argument("--run", dest="run_name", required=True, metavar="R")
    p.add_argument("--frame", type=int, required=True, metavar="I", help="frame index (0-based)")
    p.add_argument("--release", action="store_true", help="give the claim up instead")
    p.set_defaults(run=_claim)


def _claims(args) -> int:
    from labeling.claims import in_progress
    from labeling.project import Project

    with Project.open(args.dir, write=False) as project:
        runs = [args.run_name] if args.run_name else [r.name for r in project.runs()]
        held = [claim for run in runs for claim in project.claims(run).values()]
    if args.json:
        print(json.dumps([{"run": c.run, "frame": c.frame_index, "user": c.user, "seen": c.seen} for c in held],
                         indent=2))
        return 0
    if not held:
        print("no frame is claimed")
    now = time.time()
    for claim in held:
        print(f"{claim.run} frame {claim.frame_index}: {in_progress(claim.user)} "
              f"(last active {max(0, now - claim.seen) / 60:.0f} min ago)")
    return 0


def _claim(args) -> int:
    from labeling.claims import in_progress, leave_frame, open_frame
    from labeling.errors import BarnlabError
    from labeling.project import Project
    from labeling.project_team import CLAIM_IDLE

    with Project.open(args.dir) as project:
        project.run(args.run_name).check_index(args.frame)
        if args.release:
            leave_frame(project, args.run_name, args.frame)
            print(f"released {args.run_name} frame {args.frame} (if {project.user} held it)")
            return 0
        claim = open_frame(project, args.run_name, args.frame)
    if claim.user != project.user:
        raise BarnlabError(f"{args.run_name} frame {args.frame} is {in_progress(claim.user)}; pick another frame "
                           f"or wait until it is released (or {CLAIM_IDLE / 60:.0f} idle minutes pass)")
    print(f"claimed {args.run_name} frame {args.frame} for {claim.user}")
    return 0
