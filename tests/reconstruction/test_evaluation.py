"""ATE / RPE against the `evo` package on the same trajectories, association, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from evo.core import metrics, sync
from evo.core.trajectory import PoseTrajectory3D

from app.cli import main
from labeling.errors import BarnlabError
from reconstruction.evaluation import associate, evaluate
from labeling.trajectory import Trajectory, quaternion_to_matrix, read_tum, write_tum


def perturbed(trajectory: Trajectory, rng: np.random.Generator, metres: float, radians: float) -> np.ndarray:
    """Poses of ``trajectory`` with random position and rotation noise, in a rotated and shifted world."""
    noise = quaternion_to_matrix(np.concatenate([rng.normal(0, radians / 2, (len(trajectory), 3)),
                                                 np.ones((len(trajectory), 1))], axis=1))
    poses = trajectory.poses.copy()
    poses[:, :3, :3] = poses[:, :3, :3] @ noise
    poses[:, :3, 3] += rng.normal(0, metres, (len(trajectory), 3))
    world = np.eye(4)
    world[:3, :3] = quaternion_to_matrix(rng.normal(size=4))
    world[:3, 3] = rng.normal(0, 2, 3)
    return world @ poses


def random_walk(rng: np.random.Generator, timestamps: np.ndarray) -> Trajectory:
    steps = quaternion_to_matrix(np.concatenate([rng.normal(0, 0.02, (len(timestamps), 3)),
                                                 np.ones((len(timestamps), 1))], axis=1))
    poses = np.tile(np.eye(4), (len(timestamps), 1, 1))
    for k in range(1, len(timestamps)):
        step = np.eye(4)
        step[:3, :3] = steps[k]
        step[:3, 3] = rng.normal(0, 0.01, 3) + [0.01, 0, 0]
        poses[k] = poses[k - 1] @ step
    return Trajectory(timestamps, poses)


def evo_numbers(groundtruth: Trajectory, estimate: Trajectory, max_diff: float, delta_frames: list[int]) -> dict:
    reference = PoseTrajectory3D(poses_se3=list(groundtruth.poses), timestamps=groundtruth.timestamps)
    estimated = PoseTrajectory3D(poses_se3=list(estimate.poses), timestamps=estimate.timestamps)
    reference, estimated = sync.associate_trajectories(reference, estimated, max_diff=max_diff)
    numbers = {"matched": reference.num_poses}
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    aligned = estimated.__class__(poses_se3=estimated.poses_se3, timestamps=estimated.timestamps)
    aligned.align(reference)
    ape.process_data((reference, aligned))
    numbers["ate"] = ape.get_all_statistics()
    for delta in delta_frames:
        for name, relation in (("translation", metrics.PoseRelation.translation_part),
                               ("rotation", metrics.PoseRelation.rotation_angle_deg)):
            rpe = metrics.RPE(relation, delta=delta, delta_unit=metrics.Unit.frames, all_pairs=True)
            rpe.process_data((reference, estimated))
            numbers[f"rpe{delta}_{name}"] = rpe.get_all_statistics()
    return numbers


def assert_same(ours, theirs) -> None:
    for key in ("rmse", "mean", "median", "max"):
        assert getattr(ours, key) == pytest.approx(theirs[key], abs=1e-6, rel=1e-6), key


def test_fr1_rpy_groundtruth_against_a_perturbed_copy_matches_evo(fr1_rpy):
    groundtruth = read_tum(fr1_rpy / "groundtruth.txt")
    depth_stamps = np.loadtxt(fr1_rpy / "associations.txt", usecols=2)
    nearest = np.abs(groundtruth.timestamps[None] - depth_stamps[:, None]).argmin(axis=1)
    estimate = Trajectory(depth_stamps, perturbed(groundtruth.subset(nearest), np.random.default_rng(1), 0.02, 0.01))
    ours = evaluate(groundtruth, estimate, 0.02)
    theirs = evo_numbers(groundtruth, estimate, 0.02, [1])
    assert ours.matched == theirs["matched"] == 120
    assert ours.ate.rmse > 0.02  # the world transform was undone, the noise was not
    assert_same(ours.ate, theirs["ate"])
    assert_same(ours.rpe_frame_translation, theirs["rpe1_translation"])
    assert_same(ours.rpe_frame_rotation, theirs["rpe1_rotation"])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_trajectories_match_evo_per_frame_and_per_second(seed):
    rng = np.random.default_rng(seed)
    rate = 30.0
    groundtruth = random_walk(rng, 100.0 + np.arange(150) / rate)
    # Estimate stamps jitter by a few ms around the ground truth's, as sensor stamps do.
    stamps = groundtruth.timestamps + rng.uniform(-0.004, 0.004, len(groundtruth))
    estimate = Trajectory(stamps, perturbed(groundtruth, rng, 0.05, 0.02))
    ours = evaluate(groundtruth, estimate, 0.02)
    theirs = evo_numbers(groundtruth, estimate, 0.02, [1, 30])
    assert ours.matched == 150
    assert_same(ours.ate, theirs["ate"])
    assert_same(ours.rpe_frame_translation, theirs["rpe1_translation"])
    assert_same(ours.rpe_frame_rotation, theirs["rpe1_rotation"])
    # One second is 30 frames at 30 Hz.
    assert ours.rpe_second_translation.count == 120
    assert_same(ours.rpe_second_translation, theirs["rpe30_translation"])
    assert_same(ours.rpe_second_rotation, theirs["rpe30_rotation"])


def test_identical_trajectories_in_another_world_have_zero_error():
    rng = np.random.default_rng(5)
    groundtruth = random_walk(rng, np.arange(60) / 30.0)
    world = np.eye(4)
    world[:3, :3] = quaternion_to_matrix(np.array([0.3, -0.2, 0.5, 0.7]))
    world[:3, 3] = [4.0, -1.0, 2.0]
    result = evaluate(groundtruth, Trajectory(groundtruth.timestamps, world @ groundtruth.poses))
    assert result.ate.rmse < 1e-9 and result.rpe_frame_rotation.max < 1e-6
    np.testing.assert_allclose(result.alignment, np.linalg.inv(world), atol=1e-9)


def test_association_is_nearest_and_one_to_one():
    groundtruth = np.array([0.00, 0.01, 0.02, 0.10, 0.50])
    estimate = np.array([0.012, 0.011, 0.099, 0.20, 0.515])
    gt_index, est_index = associate(groundtruth, estimate, 0.02)
    # 0.011 is closest to 0.01 and wins it; 0.012 then takes the nearest free one, 0.02; 0.20 has none.
    assert dict(zip(est_index.tolist(), gt_index.tolist())) == {1: 1, 0: 2, 2: 3, 4: 4}


def test_too_few_matches_is_a_user_error():
    groundtruth = random_walk(np.random.default_rng(0), np.arange(30) / 30.0)
    late = Trajectory(groundtruth.timestamps + 100.0, groundtruth.poses)
    with pytest.raises(BarnlabError, match="only 0 of 30 estimated poses"):
        evaluate(groundtruth, late)


def test_cli_prints_table_and_json_and_reports_bad_files(tmp_path, capsys):
    rng = np.random.default_rng(2)
    groundtruth = random_walk(rng, 10.0 + np.arange(90) / 30.0)
    write_tum(tmp_path / "gt.tum", groundtruth)
    write_tum(tmp_path / "est.tum", Trajectory(groundtruth.timestamps, perturbed(groundtruth, rng, 0.01, 0.0)))
    assert main(["evaluate", str(tmp_path / "gt.tum"), str(tmp_path / "est.tum"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    expected = evaluate(groundtruth, read_tum(tmp_path / "est.tum"))
    assert data["matched"] == 90 and data["ate"]["rmse"] == pytest.approx(expected.ate.rmse)
    assert main(["evaluate", str(tmp_path / "gt.tum"), str(tmp_path / "est.tum")]) == 0
    assert "ATE (m)" in capsys.readouterr().out
    (tmp_path / "bad.tum").write_text("1 2 3\n")
    assert main(["evaluate", str(tmp_path / "gt.tum"), str(tmp_path / "bad.tum")]) == 1
    assert "bad.tum: line 1" in capsys.readouterr().err
