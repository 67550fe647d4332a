"""Decimating a long run's mesh for the 3D tab's preview: Open3D's vertex clustering against quadric decimation.

Builds synthetic 1 cm alley meshes (tests/support/dense_mesh.py) of a few million
triangles and decimates each to the preview target (2 M triangles) with
:func:`reconstruction.preview.decimate` (vertex clustering, as the app does) and,
with ``--quadric``, with ``simplify_quadric_decimation``; prints one table.
Target: the preview is at most 2 M triangles and made in under a minute on a 2-core machine.

Run: ``.venv/bin/python tests/benchmarks/preview_decimation.py [--lengths 50,100] [--quadric]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from reconstruction.preview import PREVIEW_TRIANGLES, decimate  # noqa: E402
from tests.support.dense_mesh import alley_mesh  # noqa: E402

TARGET_SECONDS = 60.0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lengths", default="50,100", help="comma list of alley lengths in metres (3 m wide)")
    parser.add_argument("--quadric", action="store_true", help="also time quadric decimation (minutes)")
    args = parser.parse_args()
    print(f"target: at most {PREVIEW_TRIANGLES / 1e6:g} M triangles in under {TARGET_SECONDS:g} s")
    print(f"{'alley m':>7} {'full M tri':>10} {'method':18} {'preview M tri':>13} {'seconds':>8}")
    failed = False
    for length in (float(v) for v in args.lengths.split(",")):
        mesh = alley_mesh(length)
        full = len(mesh.triangles)
        methods = [("vertex clustering", lambda m: decimate(m, PREVIEW_TRIANGLES))]
        if args.quadric:
            methods.append(("quadric", lambda m: m.simplify_quadric_decimation(PREVIEW_TRIANGLES)))
        for name, method in methods:
            start = time.perf_counter()
            small = method(mesh)
            seconds = time.perf_counter() - start
            print(f"{length:7.0f} {full / 1e6:10.2f} {name:18} {len(small.triangles) / 1e6:13.2f} {seconds:8.1f}")
            if name == "vertex clustering":
                failed |= len(small.triangles) > PREVIEW_TRIANGLES or seconds > TARGET_SECONDS
    print(f"target {'missed' if failed else 'met'}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
