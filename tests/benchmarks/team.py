"""Several annotators on one project at once: 8 processes each label 200 frames, some frames on two lists.

Each process claims each frame, looks at it, saves one 640x480 mask (one transaction, synchronous=FULL), and
when its save is refused (someone saved the frame since it looked) reloads and saves again. One process is
SIGKILLed in the middle and started again. Checked from the database afterwards: every save reported is
there, each frame's saves form one chain of versions (every concurrent save was detected), no claim is
left but the killed process's. With ``--postgresql`` the project is on a throwaway PostgreSQL server (fsync
on) and the server is killed in the middle instead (``pg_ctl stop -m immediate``, started again a second later):
the annotators are told the connection is lost, keep their unsaved masks and retry. Prints the save latency
p50/p95 (target p95 < 50 ms locally).
Run: ``.venv/bin/python tests/benchmarks/team.py [--postgresql] [--annotators 8] [--frames 200] [--shared 20]``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from labeling.project_location import CACHE_ENV, FRAMES_ROOT_ENV  # noqa: E402
from tests.support.postgres_server import PostgresServer, postgres_bin  # noqa: E402
from tests.support.team_load import check, make_load_project, plan, run_load  # noqa: E402

TARGET_P95_MS = 50.0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--annotators", type=int, default=8)
    parser.add_argument("--frames", type=int, default=200, help="frames each annotator labels")
    parser.add_argument("--shared", type=int, default=20,
                        help="of those, frames also on the next annotator's list (and as many on the previous one's)")
    parser.add_argument("--kill-after", type=int, default=100, help="SIGKILL the first annotator after N saves")
    parser.add_argument("--think", type=float, default=0.004, help="seconds (at most) between looking and saving")
    parser.add_argument("--postgresql", action="store_true", help="on a throwaway PostgreSQL server, killed mid-way")
    args = parser.parse_args()
    lists, total = plan(args.annotators, args.frames, args.shared)
    with tempfile.TemporaryDirectory() as tmp:
        server = None
        location: Path | str = Path(tmp) / "project"
        if args.postgresql:
            if postgres_bin() is None:
                print("no PostgreSQL binaries (apt-get install -y postgresql)", file=sys.stderr)
                return 2
            server = PostgresServer(postgres_bin(), Path(tempfile.mkdtemp(prefix="barnlab-pg-")), fsync=True)
            os.environ.update({"PGPASSFILE": str(server.passfile), FRAMES_ROOT_ENV: tmp,
                               CACHE_ENV: str(Path(tmp) / "shared-cache")})
            location = server.database()
        try:
            make_load_project(location, total, Path(tmp))
            result = run_load(location, lists, Path(tmp) / "go", args.think, args.kill_after, server)
            report = check(location, result, lists)
        finally:
            if server is not None:
                server.stop("immediate")
                shutil.rmtree(server.root, ignore_errors=True)
    shared = sum(len(set(a) & set(b)) for a, b in zip(lists, lists[1:] + lists[:1]))
    print(f"{args.annotators} annotators x {args.frames} frames ({total} frames, {shared} on two lists), "
          + ("PostgreSQL (throwaway server, fsync on)" if server else "SQLite"))
    print(f"{'saves':>6} {'conflicts':>9} {'claims refused':>14} {'p50 ms':>7} {'p95 ms':>7} {'saves/s':>8} "
          f"{'lost':>5}  killed")
    print(f"{report.saves:6d} {report.conflicts:9d} {report.claims_refused:14d} {report.p50_ms:7.1f} "
          f"{report.p95_ms:7.1f} {report.saves_per_second:8.1f} {report.lost:5d}  {', '.join(result.killed)} "
          f"(after {args.kill_after} saves of annotator0, restarted)")
    print("nothing reported as saved is missing; every concurrent save was refused and made again")
    verdict = "PASS" if report.p95_ms < TARGET_P95_MS else "FAIL"
    print(f"{verdict}: save p95 {report.p95_ms:.1f} ms (target < {TARGET_P95_MS:.0f} ms)")
    return 0 if verdict == "PASS" else 1


if __name__ == "__main__":
    sys.exit(main())
