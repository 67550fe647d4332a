"""Write the committed rosbag 1 test recordings with a RealSense SDK release that still writes them (2.55.x).

The product's pyrealsense2 writes ROS 2 ``.db3`` only (the tests write those at
test time), so these ``.bag`` files were made once, in a throwaway environment
outside the repository::

    python3.11 -m venv /tmp/rs255-venv
    /tmp/rs255-venv/bin/pip install pyrealsense2==2.55.1.6486 numpy
    /tmp/rs255-venv/bin/python tests/data/realsense/make_recordings.py

Each recording is one ``tests/realsense_recordings.SPECS`` entry, written by the SDK's
``software_device`` + ``recorder``.
"""

from __future__ import annotations

import sys
from importlib.metadata import version
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[2]))

from tests.support.realsense_recordings import SPECS, write  # noqa: E402


def main() -> None:
    release = version("pyrealsense2")
    if not release.startswith("2.55"):
        sys.exit(f"pyrealsense2 {release} writes ROS 2 recordings; run this with 2.55.x (see the docstring)")
    for name, spec in SPECS.items():
        path = HERE / f"{name}.bag"
        write(spec, path)
        print(f"{path.name}: {path.stat().st_size // 1024} KiB")


if __name__ == "__main__":
    main()
