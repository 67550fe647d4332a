"""Camera trajectories and the TUM trajectory file format.

A TUM trajectory file has one pose per line, ``timestamp tx ty tz qx qy qz qw``
(world-from-camera, unit quaternion with the scalar last); lines starting with
``#`` are comments.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from labeling.atomic import atomic_file, write_text
from labeling.errors import InputError


@dataclass(frozen=True)
class Trajectory:
    """Timestamped poses: ``timestamps`` (N,) seconds, ``poses`` (N, 4, 4) world-from-camera."""

    timestamps: np.ndarray
    poses: np.ndarray

    def __post_init__(self) -> None:
        timestamps = np.asarray(self.timestamps, dtype=np.float64).reshape(-1)
        poses = np.asarray(self.poses, dtype=np.float64)
        if poses.shape != (len(timestamps), 4, 4):
            raise ValueError(f"poses must have shape ({len(timestamps)}, 4, 4), got {poses.shape}")
        object.__setattr__(self, "timestamps", timestamps)
        object.__setattr__(self, "poses", poses)

    def __len__(self) -> int:
        return len(self.timestamps)

    @property
    def positions(self) -> np.ndarray:
        """(N, 3) camera centres in world coordinates."""
        return self.poses[:, :3, 3]

    def subset(self, indices: np.ndarray) -> "Trajectory":
        return Trajectory(self.timestamps[indices], self.poses[indices])


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions ``qx qy qz qw`` (normalised here) -> (..., 3, 3) rotation matrices."""
    q = np.asarray(q, dtype=np.float64)
    x, y, z, w = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def matrix_to_quaternion(rotation: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix -> unit quaternion ``qx qy qz qw`` with ``qw >= 0``."""
    m = np.asarray(rotation, dtype=np.float64)
    # Shepperd's method: pivot on the largest of w, x, y, z for numerical stability.
    diagonal = np.array([m[0, 0], m[1, 1], m[2, 2]])
    trace = diagonal.sum()
    pivot = int(np.argmax([trace, *diagonal]))
    if pivot == 0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = np.array([(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4])
    else:
        i = pivot - 1
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = np.empty(4)
        q[i] = s / 4
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
        q[3] = (m[k, j] - m[j, k]) / s
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def read_tum(path: str | Path) -> Trajectory:
    """Read a TUM trajectory file; raise InputError naming the file and line of a bad row."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "trajectory file is missing")
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(path, f"cannot be read as a text trajectory ({exc})") from None
    rows = []
    for number, line in enumerate(lines, start=1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        fields = text.split()
        if len(fields) != 8:
            raise InputError(path, f"line {number}: expected 8 numbers (timestamp tx ty tz qx qy qz qw), "
                                   f"got {len(fields)}")
        try:
            values = [float(v) for v in fields]
        except ValueError:
            raise InputError(path, f"line {number}: not a number in {text!r}") from None
        if not np.all(np.isfinite(values)):
            raise InputError(path, f"line {number}: values must be finite")
        if np.linalg.norm(values[4:]) < 1e-9:
            raise InputError(path, f"line {number}: quaternion has zero length")
        rows.append(values)
    if not rows:
        raise InputError(path, "holds no poses")
    data = np.array(rows)
    if np.any(np.diff(data[:, 0]) < 0):
        line = int(np.argmax(np.diff(data[:, 0]) < 0)) + 2
        raise InputError(path, f"timestamps must not decrease (pose {line} is earlier than the one before)")
    poses = np.tile(np.eye(4), (len(data), 1, 1))
    poses[:, :3, :3] = quaternion_to_matrix(data[:, 4:])
    poses[:, :3, 3] = data[:, 1:4]
    return Trajectory(data[:, 0], poses)


def format_tum(trajectory: Trajectory) -> str:
    """The TUM text of ``trajectory``; floats are written in full (round-trip) precision."""
    lines = ["# timestamp tx ty tz qx qy qz qw"]
    for timestamp, pose in zip(trajectory.timestamps, trajectory.poses):
        values = [timestamp, *pose[:3, 3], *matrix_to_quaternion(pose[:3, :3])]
        lines.append(" ".join(repr(float(v)) for v in values))
    return "\n".join(lines) + "\n"


def write_tum(path: str | Path, trajectory: Trajectory) -> None:
    """Write ``trajectory`` as a TUM file atomically (a temporary file renamed into place)."""
    with atomic_file(path) as temporary:
        write_text(temporary, format_tum(trajectory))
