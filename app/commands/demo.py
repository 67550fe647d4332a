"""`barnlab demo`: create (or reopen) the synthetic barn demo project and open it."""

from __future__ import annotations

from pathlib import Path

from app.display import check_display
from labeling.choices import DEMO_SIZES


def register(sub) -> None:
    p = sub.add_parser("demo", help="create the synthetic barn demo project (or reuse it) and open the app")
    p.add_argument("dir", nargs="?", help="project folder (default: the demo project in your user data folder)")
    p.add_argument("--no-open", action="store_true", help="only create the project, do not open the app")
    p.add_argument("--with-labels", action="store_true",
                   help="also store the exact cow and silage masks as annotations on every labeling frame")
    p.add_argument("--size", choices=DEMO_SIZES, default="small", help="320x240 (default) or 640x480")
    p.add_argument("--seed", type=int, default=0, help="scene seed; the same seed gives the same run")
    length = p.add_mutually_exclusive_group()
    length.add_argument("--frames", type=int, metavar="N",
                        help="frames to render (default 120); more drive the robot along a longer alley")
    length.add_argument("--length", type=float, metavar="M",
                        help="metres of alley to drive instead (at the robot's 0.45 m/s, 15 frames/s)")
    p.set_defaults(run=_demo)


def _demo(args) -> int:
    from app.progress_bar import ProgressBar
    from labeling.demo import FRAME_COUNT, create_demo_project, frames_for_length
    from labeling.project import DB_NAME

    if args.dir:
        folder = Path(args.dir).expanduser()
    else:
        from app.paths import default_demo_dir

        folder = default_demo_dir()
    if (folder / DB_NAME).is_file():
        print(f"reusing the existing project {folder} (delete it to generate the demo again)")
    else:
        frames = frames_for_length(args.length) if args.length is not None else args.frames
        create_demo_project(folder, size=args.size, with_labels=args.with_labels, seed=args.seed,
                            progress=ProgressBar("demo"), frames=frames or FRAME_COUNT).close()
        print(f"created demo project {folder}")
    if args.no_open:
        return 0
    check_display()
    from app.main_window import run_app

    return run_app(str(folder))
