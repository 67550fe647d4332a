"""PLY files of meshes and point clouds, written by Open3D and verified by reading their header back.

Open3D's writers return False on failure and its PLY library prints one
``RPly: Failed writing`` line per failed buffer on stderr (thousands on a full
disk); :func:`write_ply` silences that and raises one WriteError instead.
:func:`check_ply` compares a file's header counts with what should be there
and, for binary PLY, its size with what those counts take, so a truncated
file is found without reading it.
"""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from labeling.atomic import write_failed, write_text
from labeling.errors import InputError

EMPTY_PLY = ("ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\n"
             "end_header\n")
_TYPE_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2,
               "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8}
_MAX_HEADER = 65536


def write_ply(path: Path, geometry) -> None:
    """Write an Open3D legacy TriangleMesh or PointCloud (empty: a valid vertex-less PLY) and verify it."""
    import open3d as o3d

    if isinstance(geometry, o3d.geometry.TriangleMesh):
        counts = {"vertex": len(geometry.vertices), "face": len(geometry.triangles)}
        writer = o3d.io.write_triangle_mesh
    else:
        counts = {"vertex": len(geometry.points)}
        writer = o3d.io.write_point_cloud
    if not counts["vertex"]:
        write_text(path, EMPTY_PLY)  # Open3D refuses to write empty geometry
        return
    with _quiet_stderr():
        written = writer(str(path), geometry)
    if not written:
        raise write_failed(path, "Open3D's PLY writer failed")
    try:
        check_ply(path, counts)
    except InputError as exc:
        raise write_failed(path, f"Open3D's PLY writer stopped short: {exc.problem}") from None


def check_ply(path: Path, counts: dict[str, int] | None = None) -> dict[str, int]:
    """The element counts of a whole PLY file; InputError when they differ from ``counts`` or it is truncated."""
    path = Path(path)
    try:
        with open(path, "rb") as handle:
            head = handle.read(_MAX_HEADER)
        size = path.stat().st_size
    except OSError as exc:
        raise InputError(path, f"cannot be read ({exc.strerror})") from None
    end = head.find(b"end_header\n")
    if not head.startswith(b"ply\n") or end < 0:
        raise InputError(path, "is not a PLY file (or its header is cut off)")
    body_format, elements = _parse_header(head[:end].decode("ascii", "replace"))
    found = {name: count for name, count, _ in elements}
    for name, count in (counts or {}).items():
        if found.get(name, 0) != count:
            raise InputError(path, f"holds {found.get(name, 0)} {name} entries where {count} were written")
    if body_format.startswith("binary"):
        expected = end + len(b"end_header\n") + sum(count * row for _, count, row in elements if row is not None)
        if all(row is not None for _, _, row in elements) and size != expected:
            raise InputError(path, f"the file is cut off after {size} of its {expected} bytes")
    return found


def _parse_header(text: str) -> tuple[str, list[tuple[str, int, int | None]]]:
    """The body format and (element, count, bytes per binary row; None if rows vary) of a PLY header."""
    body_format, elements = "", []
    for line in text.splitlines():
        words = line.split()
        if words[:1] == ["format"] and len(words) > 1:
            body_format = words[1]
        elif words[:1] == ["element"] and len(words) == 3 and words[2].isdigit():
            elements.append([words[1], int(words[2]), 0])
        elif words[:1] == ["property"] and elements:
            row = elements[-1][2]
            if words[1:2] == ["list"] and len(words) == 5:  # a face list is taken as triangles, as Open3D writes
                item = _TYPE_SIZES.get(words[3])
                fixed = None if elements[-1][0] != "face" or item is None else _TYPE_SIZES.get(words[2], 0) + 3 * item
            else:
                fixed = _TYPE_SIZES.get(words[1]) if len(words) == 3 else None
            elements[-1][2] = None if row is None or fixed is None else row + fixed
    return body_format, [tuple(e) for e in elements]


@contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Send the process's C-level stderr to the null device for the duration (RPly prints there)."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):
        yield
        return
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)
