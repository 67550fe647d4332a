"""`barnlab volume`: silage volume of a run from its reconstruction and silage annotations."""

from __future__ import annotations

import json
import sys


def register(sub) -> None:
    p = sub.add_parser("volume", help="silage volume (m^3 and m^3 per metre of feed alley) of a reconstructed run")
    p.add_argument("dir", metavar="PROJECT", help="project folder or postgresql://HOST/DB")
    p.add_argument("--run", dest="run_name", required=True, metavar="R", help="run to measure")
    p.add_argument("--reconstruction", metavar="OUT_DIR",
                   help="result folder of `barnlab reconstruct --out` (default: the newest masked one in the "
                        "project's cache; when there is none, one is built with the cows masked by their "
                        "annotations, frames between labeled ones by the nearest labeled frame's mask)")
    p.add_argument("--classes", default="silage", help="comma list of classes that count as feed (default silage)")
    p.add_argument("--voxel", type=float, metavar="M", help="grid cell in metres (default: the reconstruction's voxel)")
    p.add_argument("--height-map", metavar="OUT.png", help="also save the height map as a colour image")
    p.add_argument("--profile", metavar="OUT",
                   help="also write the volume per metre along the alley: OUT.csv (one row per bin) and OUT.png")
    p.add_argument("--bin", type=float, default=0.25, metavar="M",
                   help="the profile's bin length along the alley in metres (default 0.25)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(run=_volume)


def _volume(args) -> int:
    from app.progress_bar import ProgressBar
    from labeling.project import Project
    from reconstruction.cache import latest_result
    from reconstruction.choices import ALLEY_TRACK_WEIGHT
    from reconstruction.pipeline import reconstruct
    from reconstruction.results import load_result
    from reconstruction.silage import camera_positions, measure_silage, write_height_map
    from reconstruction.tracker_config import TrackerConfig
    from reconstruction.volume_profile import check_bin_width, volume_profile, write_profile

    if args.profile:
        check_bin_width(args.bin)
    classes = [c.strip() for c in args.classes.split(",") if c.strip()]
    with Project.open(args.dir, write=False) as project:
        project.run_info(args.run_name)
        if args.reconstruction:
            result = load_result(args.reconstruction)
        else:
            result = latest_result(project, args.run_name)
            if result is None:
                project.require_writable("its run has no reconstruction yet, and making one stores it in the project")
                result = reconstruct(project, args.run_name, TrackerConfig(track_min_weight=ALLEY_TRACK_WEIGHT),
                                     missing="nearest", progress=ProgressBar(f"reconstruct {args.run_name}"))
        volume = measure_silage(project, args.run_name, result, classes, args.voxel)
    profile = volume_profile(volume, camera_positions(result), args.run_name, args.bin) if args.profile else None
    if args.height_map:
        write_height_map(volume, args.height_map)
    written = write_profile(profile, args.profile) if profile is not None else ()
    share = result.share()
    if share.low:
        print(share.warning(), file=sys.stderr)
    if args.json:
        print(json.dumps({"run": args.run_name, "reconstruction": str(result.folder), "classes": classes,
                          "tracking": share.as_dict(), **volume.summary(),
                          **({"profile": list(written), "profile_bin_m": profile.bin_width} if profile else {})},
                         indent=2))
        return 0
    print(f"{'+'.join(classes)} volume: {volume.describe()}")
    print(f"reconstruction: {result.folder} ({share.text()})")
    if args.height_map:
        print(f"height map: {args.height_map}")
    if profile is not None:
        print(f"profile: {profile.describe()}: {' and '.join(written)}")
    return 0
