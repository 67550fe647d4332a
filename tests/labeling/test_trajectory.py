"""TUM trajectory files: reading, writing, bad rows."""

from __future__ import annotations

import numpy as np
import pytest

from labeling.errors import Cancelled, InputError
from labeling import trajectory as trajectory_module
from labeling.trajectory import Trajectory, matrix_to_quaternion, quaternion_to_matrix, read_tum, write_tum


def random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return quaternion_to_matrix(q)


def test_quaternion_order_is_x_y_z_w(tmp_path):
    path = tmp_path / "t.tum"
    half = np.sqrt(0.5)
    path.write_text(f"# comment line\n1.5 1 2 3 0 0 {half} {half}  # trailing comment\n\n")
    trajectory = read_tum(path)
    assert trajectory.timestamps.tolist() == [1.5]
    np.testing.assert_allclose(trajectory.poses[0, :3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(trajectory.positions[0], [1, 2, 3])


def test_matrix_quaternion_round_trip_covers_every_pivot():
    rng = np.random.default_rng(3)
    rotations = random_rotations(rng, 500)
    # Add rotations by ~180 degrees about each axis, where the trace pivot fails.
    rotations = np.concatenate([rotations, np.diag([1.0, -1, -1])[None], np.diag([-1.0, 1, -1])[None],
                                np.diag([-1.0, -1, 1])[None]])
    back = quaternion_to_matrix(np.array([matrix_to_quaternion(r) for r in rotations]))
    np.testing.assert_allclose(back, rotations, atol=1e-12)


def test_write_then_read_keeps_full_precision(tmp_path, fr1_rpy):
    groundtruth = read_tum(fr1_rpy / "groundtruth.txt")
    rng = np.random.default_rng(0)
    timestamps = groundtruth.timestamps + rng.uniform(0, 1e-6, len(groundtruth))
    original = Trajectory(timestamps, groundtruth.poses)
    path = tmp_path / "out" / "trajectory.tum"
    write_tum(path, original)
    path.write_text(path.read_text())  # a second write must replace, not append
    write_tum(path, original)
    again = read_tum(path)
    assert np.array_equal(again.timestamps, original.timestamps)
    np.testing.assert_allclose(again.poses, original.poses, atol=1e-14)
    assert [p.name for p in path.parent.iterdir()] == ["trajectory.tum"]


def test_cancelled_write_leaves_old_file_and_no_temporary(tmp_path, monkeypatch):
    path = tmp_path / "trajectory.tum"
    write_tum(path, Trajectory(np.array([1.0]), np.eye(4)[None]))
    before = path.read_text()

    def cancelled_formatting(trajectory):  # a test double: the user cancels mid-write
        raise Cancelled("writing")

    monkeypatch.setattr(trajectory_module, "format_tum", cancelled_formatting)
    with pytest.raises(Cancelled):
        write_tum(path, Trajectory(np.array([1.0, 2.0]), np.tile(np.eye(4), (2, 1, 1))))
    assert path.read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ["trajectory.tum"]


@pytest.mark.parametrize("text, problem", [
    ("1 2 3 4 5 6 7\n", "line 1: expected 8 numbers"),
    ("# header\n1 0 0 0 0 0 0 1\n2 0 0 x 0 0 0 1\n", "line 3: not a number"),
    ("1 0 0 0 0 0 0 0\n", "line 1: quaternion has zero length"),
    ("1 0 0 nan 0 0 0 1\n", "line 1: values must be finite"),
    ("2 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n", "must not decrease"),
    ("# only a comment\n", "holds no poses"),
])
def test_bad_rows_name_the_file_and_line(tmp_path, text, problem):
    path = tmp_path / "bad.tum"
    path.write_text(text)
    with pytest.raises(InputError, match=problem) as error:
        read_tum(path)
    assert error.value.path == path


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(InputError, match="missing"):
        read_tum(tmp_path / "absent.tum")
    binary = tmp_path / "depth.png"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe\x00")
    with pytest.raises(InputError, match="cannot be read"):
        read_tum(binary)
