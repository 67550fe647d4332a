"""The store's two backends side by side: saving one annotation on SQLite and on PostgreSQL, and `share`.

Builds the 10,000-frame / 50,000-annotation project of ``project_scale.py``,
copies it onto a PostgreSQL server with ``barnlab share``'s core (seconds, counts
verified), then times ``add_annotation`` (one transaction each, RLE encoding
included) on the local project (synchronous=FULL) and on the shared one.
Without ``--url`` it starts a throwaway local server (fsync on, as a real one)
from the distribution's binaries, as the tests do.
Run: ``.venv/bin/python tests/benchmarks/store_backends.py [--url postgresql://HOST/EMPTY_DB] [--saves N]``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from labeling import masks  # noqa: E402
from labeling.project import Project  # noqa: E402
from labeling.project_share import share_project  # noqa: E402
from project_scale import build, insert_times, row  # noqa: E402
from tests.support.postgres_server import PostgresServer, postgres_bin  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", help="an empty database to share into (default: a throwaway local server)")
    parser.add_argument("--saves", type=int, default=300)
    args = parser.parse_args()
    base = Path(tempfile.mkdtemp(prefix="barnlab-backends-"))
    server = None
    try:
        url = args.url
        if url is None:
            bin_dir = postgres_bin()
            if bin_dir is None:
                print("no PostgreSQL binaries (apt-get install -y postgresql), or pass --url", file=sys.stderr)
                return 2
            server = PostgresServer(bin_dir, Path(tempfile.mkdtemp(prefix="barnlab-pg-")), fsync=True)
            os.environ["PGPASSFILE"] = str(server.passfile)
            url = server.database()
        folder = base / "project"
        project, cows = build(folder)
        edited = [masks.decode(rle) for rle in cows[:20]]
        start = time.perf_counter()
        shared = share_project(folder, url)
        share_s = time.perf_counter() - start
        print(f"share: {share_s:.1f} s for {shared.describe()}")
        lines = [row("add_annotation, SQLite (synchronous=FULL)", insert_times(project, edited, args.saves))]
        project.close()
        with Project.open(url, frames_root=folder) as remote:
            print(f"PostgreSQL server: {remote.label}{' (throwaway, fsync on)' if server else ''}")
            lines.append(row("add_annotation, PostgreSQL", insert_times(remote, edited, args.saves)))
        print(f"| {'operation':<44} | {'median ms':>9} | {'p95 ms':>8} | {'max ms':>8} | {'n':>4} | {'target':<8} |")
        print(f"|{'-' * 46}|{'-' * 11}|{'-' * 10}|{'-' * 10}|{'-' * 6}|{'-' * 10}|")
        print("\n".join(lines))
    finally:
        if server is not None:
            server.stop("fast")
            shutil.rmtree(server.root, ignore_errors=True)
        shutil.rmtree(base, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
