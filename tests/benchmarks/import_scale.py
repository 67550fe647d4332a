"""Benchmark: import a 3-minute, 30 fps RealSense recording (5,400 frame sets); time and peak memory.

    .venv/bin/python tests/benchmarks/import_scale.py [--seconds S] [--frames N ...] [--keep DIR]

Writes a ROS 2 ``.db3`` recording of colour and depth at 640×480 with the RealSense
SDK (``tests/support/realsense_recordings.py``), then imports its first N frames
(``--duration``) into a fresh project, each import in its own process, and prints
the wall time, frames per second and that process's peak resident memory. Frames
stream to disk, so the peak must not grow with N.
"""

from __future__ import annotations

import argparse
import dataclasses
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from tests.support.realsense_recordings import FPS, SPECS, write  # noqa: E402


def import_once(recording: Path, frames: int, folder: Path) -> tuple[float, int, float]:
    """Import the first ``frames`` frames in a child process: (seconds, frames imported, peak RSS in MiB)."""
    # VmHWM, not ru_maxrss: after exec, ru_maxrss starts at the parent's peak (the recorder's).
    code = ("import re, sys; from labeling.project import Project; from labeling.sources import import_run\n"
            "with Project.create(sys.argv[1]) as p:\n"
            "    count = import_run(p, sys.argv[2], duration=float(sys.argv[3])).frame_count\n"
            "print(count, re.search(r'VmHWM:\\s+(\\d+)', open('/proc/self/status').read()).group(1))")
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", code, str(folder), str(recording), str((frames - 0.5) / FPS)],
                          capture_output=True, text=True, cwd=REPO)
    if done.returncode != 0:
        sys.exit(f"importing {frames} frames failed:\n{done.stderr[-2000:]}")
    seconds = time.perf_counter() - start
    count, peak_kib = done.stdout.split()[-2:]
    return seconds, int(count), int(peak_kib) / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=180.0, help="recording length (default 180 s)")
    parser.add_argument("--frames", type=int, nargs="+", default=[1000, 5400], help="frames to import per run")
    parser.add_argument("--keep", type=Path, help="write the recording and projects here instead of a temp dir")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as temporary:
        root = args.keep or Path(temporary)
        root.mkdir(parents=True, exist_ok=True)
        total = int(round(args.seconds * FPS))
        recording = root / "barn_3min.db3"
        spec = dataclasses.replace(SPECS["with_imu"], name="barn_3min", frames=total, color=(640, 480, "rgb8"),
                                   depth=(640, 480), color_focal=615.0, depth_focal=425.0, imu=False)
        start = time.perf_counter()
        write(spec, recording, rate=2 * FPS)
        print(f"wrote {recording.name}: {total} frame sets of 640x480 colour and depth, "
              f"{recording.stat().st_size / 2**20:.0f} MiB, in {time.perf_counter() - start:.0f} s\n")
        rows = []
        for frames in sorted(args.frames):
            seconds, imported, peak = import_once(recording, min(frames, total), root / f"project_{frames}")
            rows.append((frames, imported, seconds, imported / seconds, peak))
        print(f"{'frames':>7} {'imported':>9} {'time s':>8} {'frames/s':>9} {'peak MiB':>9}")
        for frames, imported, seconds, rate, peak in rows:
            print(f"{frames:7d} {imported:9d} {seconds:8.1f} {rate:9.1f} {peak:9.0f}")
        short = [(frames, imported) for frames, imported, *_ in rows if imported < min(frames, total)]
        if short:
            print(f"\nFEWER FRAMES than asked for {short}: the SDK's recorder drops frames when its writer "
                  "falls behind (a busy machine); rerun")
        growth = rows[-1][4] - rows[0][4]
        print(f"\npeak memory from {rows[0][0]} to {rows[-1][0]} frames: {growth:+.0f} MiB "
              f"({'flat' if growth < 0.1 * rows[0][4] else 'GROWS'})")


if __name__ == "__main__":
    main()
