"""Masked TSDF tracking (thesis algorithm 4) with tracking-loss recovery (thesis 3.3.4).

Per frame, frame-to-model: raycast the model (``open3d.t.pipelines.slam.Model``)
at the pose predicted by a constant-velocity motion prior, track the masked input
against that raycast, check the result, integrate the masked frame. When the
check fails (low fitness on the valid pixels, high inlier RMSE, a jump away from
the prior, or too little raycast coverage) the frame is tracked frame-to-frame
against the last good frame instead ("recovered"; integrated too, so the model
grows into parts of the scene it does not cover yet). When that fails too, the
camera is searched for against the model (:mod:`reconstruction.relocalise`:
constant velocity over the time since the last good frame, a wider
frame-to-model search, global registration), and a pose that passes the same
checks makes the frame "relocalised"; otherwise it is "lost" and kept at the
constant-velocity guess. After a lost or relocalised frame, integration waits
until ``confirm_frames`` frames in a row have accepted poses again, so lost
frames never reach the model. The same code runs on CPU:0 and CUDA:0.

Raycast: Open3D stores each voxel's TSDF at the voxel's corner, but its raycast
reads a sample at ``p`` from the voxel ``floor(p / voxel_size)`` without
interpolating: a staircase, on average half a voxel along +x, +y and +z from the
integrated surface. ``raycast="refined"`` (default) puts each pixel back on the
trilinear TSDF and leaves out the model pixels near bends, whose rounded corners
pull every pose the same way (:mod:`reconstruction.raycast_surface`); ``"shifted"``
renders from a camera moved by the same half voxel, which cancels the mean but not
the staircase (0.1 degrees of drift per metre of alley); ``"plain"`` is Open3D's.

Integration offset: a voxel that projects to pixel coordinates ``(u, v)`` reads
the depth of pixel ``(floor(u), floor(v))``, not of the nearest pixel, while the
odometry and the raycast put pixel ``(i, j)`` at exactly ``(i, j)``; each frame is
fused half a pixel off. Integrating with the principal point moved by +0.5
pixel makes Open3D read the nearest pixel (``integration_correction``).
``tests/reconstruction/test_reconstruction_raycast.py`` measures both offsets and both fixes.

Poses are world_from_camera, world = first tracked camera, stamped with the
depth image's timestamp (the pose comes from the depth).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from labeling.errors import BarnlabError
from labeling.progress import Progress, silent
from labeling.projection import back_project, project_points, transform_points
from labeling.run import Frame, Run
from reconstruction.free_space import FreeSpaceCarver
from reconstruction.mask_sources import MaskContext, MaskSource, union
from reconstruction.model_capacity import CapacityGuard
from reconstruction.odometry import OdometryEstimate, register
from reconstruction import raycast_surface
from reconstruction.relocalise import Anchor, Relocaliser, scale_motion
from reconstruction.rgbd import PreparedFrame, intrinsic_tensor, prepare, resolve_device, undistorter_for
from reconstruction.tracker_config import SettingError, TrackerConfig
from reconstruction.tracking_result import FrameReport, TrackingResult


def pose_difference(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Translation (m) and rotation (degrees) of ``inv(a) @ b``."""
    delta = np.linalg.inv(a) @ b
    cos = np.clip((np.trace(delta[:3, :3]) - 1.0) / 2.0, -1.0, 1.0)
    return float(np.linalg.norm(delta[:3, 3])), float(np.degrees(np.arccos(cos)))


@dataclass
class _Keyframe:
    """The last frame whose pose we trust, kept on the device for frame-to-frame fallback."""

    rgbd: object
    pose: np.ndarray
    valid: int
    timestamp: float


class Tracker:
    """``Tracker(config).run(run, masks)`` tracks a run; see the module doc for the algorithm. ``fixed_hashmap``:
    keep the model's hash map from filling (:mod:`reconstruction.model_capacity`); default on CUDA only."""

    def __init__(self, config: TrackerConfig = TrackerConfig(), fixed_hashmap: bool | None = None):
        self.config = config
        self.device = resolve_device(config.device)
        self.fixed_hashmap = fixed_hashmap
        self.odometry = config.odometry()
        self.frame_odometry = config.odometry(frame_to_frame=True)

    def run(self, run: Run, masks: Sequence[MaskSource] = (), frames: Sequence[int] | None = None,
            progress: Progress = silent) -> TrackingResult:
        """Track ``frames`` (indices into ``run.frames``, default all) of ``run`` with ``masks`` removed."""
        self.config.check(run)
        sources = list(masks)
        indices = list(range(len(run.frames))) if frames is None else list(frames)
        if not indices:
            raise SettingError(f"run {run.name!r}: no frames to reconstruct")
        import open3d as o3d

        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            loop = _Loop(self, run, sources)
            for done, index in enumerate(indices):
                progress(done, len(indices), f"frame {index}")
                loop.step(index)
        progress(len(indices), len(indices), "done")
        return TrackingResult(np.array([r.timestamp for r in loop.reports]), np.array(loop.poses), loop.reports,
                              str(self.device), self.config, loop.model, [s.name for s in sources],
                              loop.capacity.growths)


class _Loop:
    """The state of one tracking run; :meth:`step` handles one frame."""

    def __init__(self, tracker: Tracker, run: Run, sources: list[MaskSource]):
        import open3d.core as o3c
        from open3d.t.pipelines import slam

        self.cfg, self.odo, self.device, self.run = tracker.config, tracker.odometry, tracker.device, run
        self.frame_odo = tracker.frame_odometry
        self.image_sources = [s for s in sources if not s.needs_raycast]
        self.model_sources = [s for s in sources if s.needs_raycast]
        self.intrinsics = run.intrinsics
        self.scale = run.depth_scale
        self.undistorter = undistorter_for(run.intrinsics) if self.cfg.undistort else None
        self.K = intrinsic_tensor(run.intrinsics)
        self.K_integrate = self._integration_intrinsics()
        v, u = np.indices((run.intrinsics.height, run.intrinsics.width))
        self.rays = back_project(u, v, 1.0, run.intrinsics).astype(np.float32)  # H×W×3 pixel rays (z = 1)
        cuda = self.device.get_type() == o3c.Device.DeviceType.CUDA
        blocks = self.cfg.block_count or (40000 if cuda else 2000)
        self.model = slam.Model(self.cfg.voxel_size, self.cfg.block_resolution, blocks,
                                o3c.Tensor(np.eye(4)), self.device)
        self.capacity = CapacityGuard(self.model, run.name, self.cfg.voxel_size, self.cfg.block_resolution,
                                      cuda if tracker.fixed_hashmap is None else tracker.fixed_hashmap)
        self.carver = FreeSpaceCarver(self.cfg, run.intrinsics, run.depth_scale, self.K)
        self.relocaliser = Relocaliser(self.cfg, run.intrinsics, run.depth_scale, self.model) \
            if self.cfg.relocalise else None
        self.poses: list[np.ndarray] = []
        self.reports: list[FrameReport] = []
        self.velocity = np.eye(4)  # motion over frame_dt seconds, the last frame interval tracked
        self.frame_dt = 0.0
        self.keyframe: _Keyframe | None = None
        self.model_empty = True
        self.integrated_last = False
        self.fused = 0  # frames integrated so far
        self.streak = 0
        self.was_lost = False
        self.lost_last = False

    # ----- one frame -----------------------------------------------------

    def step(self, index: int) -> None:
        cfg, timings = self.cfg, {}
        clock = time.perf_counter()
        frame = self.run.load(index)
        if frame.depth is None:
            raise BarnlabError(f"run {self.run.name!r}: frame {index} has no depth image")
        timings["load"] = time.perf_counter() - clock
        report = FrameReport(index, frame.depth_stamp, "tracked", timings=timings)
        last = self.poses[-1] if self.poses else np.eye(4)
        # After a lost frame the motion is unknown: predict no motion rather than extrapolate a guess.
        predicted = last @ self.velocity if cfg.motion_prior and not self.lost_last else last

        clock = time.perf_counter()
        prepared = self._prepare(frame)
        timings["mask"] = time.perf_counter() - clock

        use_model = cfg.mode == "frame-to-model" and not self.model_empty
        raycast = None
        if use_model or self.model_sources:
            clock = time.perf_counter()
            raycast = self._raycast(predicted, frame, prepared) if not self.model_empty else None
            timings["raycast"] = time.perf_counter() - clock
        clock = time.perf_counter()
        plain = prepared.rgbd(self.device)
        if self.keyframe is None or not self.keyframe.valid:
            pose, report.note = predicted, "first frame with depth"
        else:
            pose = self._track(report, plain, prepared, predicted, raycast if use_model else None)
        timings["track"] = time.perf_counter() - clock
        if self.model_sources and raycast is not None and report.status == "tracked":
            # Residual-style sources compare the frame with the model at the tracked pose; what they
            # mask is dropped and the frame is tracked again without it.
            clock = time.perf_counter()
            masked = self._model_masks(frame, prepared, raycast["depth_m"], np.linalg.inv(predicted) @ pose)
            timings["mask"] += time.perf_counter() - clock
            if masked is not prepared:
                clock = time.perf_counter()
                prepared, plain = masked, masked.rgbd(self.device)
                pose = self._track(report, plain, prepared, predicted, raycast)
                timings["track"] += time.perf_counter() - clock
        report.masked_pixels = int(prepared.mask.sum()) if prepared.mask is not None else 0
        if report.status == "lost" and self.relocaliser is not None and not self.model_empty:
            clock = time.perf_counter()
            pose = self._relocalise(report, frame, prepared, plain)
            timings["relocalise"] = time.perf_counter() - clock
        if report.status in ("lost", "relocalised"):  # the poses since then wait for confirmation
            self.streak, self.was_lost = int(report.status == "relocalised"), True
        else:
            self.streak += 1

        clock = time.perf_counter()
        self._integrate(report, prepared, plain, pose)
        timings["integrate"] = time.perf_counter() - clock

        self._moved(report, plain, prepared, pose)
        self.poses.append(pose)
        self.reports.append(report)

    def _moved(self, report: FrameReport, plain, prepared: PreparedFrame, pose: np.ndarray) -> None:
        """Update the motion prior and the keyframe after a frame's pose is settled."""
        stamp, after_gap = report.timestamp, self.lost_last or report.status == "relocalised"
        self.lost_last = report.status == "lost"
        if self.lost_last:
            return
        if self.keyframe is not None and after_gap:  # the mean motion since the last good frame, per frame
            steps = (stamp - self.keyframe.timestamp) / self.frame_dt if self.frame_dt > 0 else 1.0
            self.velocity = scale_motion(np.linalg.inv(self.keyframe.pose) @ pose, 1.0 / max(steps, 1.0))
        elif self.poses:
            self.velocity = np.linalg.inv(self.poses[-1]) @ pose
            self.frame_dt = stamp - self.reports[-1].timestamp
        self.keyframe = _Keyframe(plain, pose, prepared.valid_pixels, stamp)

    def _relocalise(self, report: FrameReport, frame: Frame, prepared: PreparedFrame, plain) -> np.ndarray:
        """Search for a lost frame's camera (module doc); its pose, or the constant-velocity guess when lost."""
        key = self.keyframe
        anchor = Anchor(key.pose, key.timestamp, self.velocity if self.cfg.motion_prior else np.eye(4), self.frame_dt)
        failed = report.note

        def verify(candidate: np.ndarray) -> tuple[np.ndarray, float, float] | None:
            raycast = self._raycast(candidate, frame, prepared, filtered=False)
            pose, ok = self._frame_to_model(report, plain, prepared, candidate, raycast, check_jump=True)
            return (pose, report.fitness, report.coverage) if ok else None

        found = self.relocaliser.search(anchor, report.timestamp, plain, prepared.depth, prepared.valid_pixels,
                                        lambda pose: self._raycast(pose, frame, prepared, filtered=False), verify)
        if found is None:
            report.note = f"{failed}; relocalisation failed"
            return anchor.predict(report.timestamp)
        report.status, report.note = "relocalised", f"{failed}; relocalised by {found[1]}"
        return found[0]

    def _prepare(self, frame: Frame) -> PreparedFrame:
        mask = union([s.mask(MaskContext(frame)) for s in self.image_sources])
        return prepare(frame.color, frame.depth, mask, self.cfg.mask_dilation, self.cfg.depth_max, self.scale,
                       self.undistorter)

    def _model_masks(self, frame: Frame, prepared: PreparedFrame, model_depth: np.ndarray,
                     model_from_frame: np.ndarray) -> PreparedFrame:
        """Apply the model sources; ``model_depth`` was rendered from a camera at ``model_from_frame``.

        Each pixel's point is moved into the rendering camera and compared there with the
        rendered depth, so the sources see both depths on this frame's pixel grid.
        """
        k = self.intrinsics
        depth = prepared.depth / self.scale
        moved = transform_points(model_from_frame, self.rays * depth[..., None])
        mu, mv, inside = project_points(moved, k, model_depth.shape)
        inside &= depth > 0
        rendered = np.zeros_like(depth)
        rendered[inside] = model_depth[mv[inside], mu[inside]]
        context = MaskContext(frame, np.where(inside, moved[..., 2], 0.0), rendered)
        extra = union([s.mask(context) for s in self.model_sources])
        return prepared.masked(extra, self.cfg.mask_dilation, self.cfg.depth_max, self.scale)

    # ----- raycast, track, integrate --------------------------------------

    def _integration_intrinsics(self):
        """Camera matrix for integration: Open3D reads the depth pixel ``floor(u)`` for a voxel projecting to
        ``u`` (see module doc); half a pixel on the principal point makes that the nearest pixel."""
        import open3d.core as o3c

        matrix = self.intrinsics.matrix()
        if self.cfg.integration_correction:
            matrix[:2, 2] += 0.5
        return o3c.Tensor(matrix, o3c.float64)

    def _raycast(self, pose: np.ndarray, frame: Frame, prepared: PreparedFrame, filtered: bool = True) -> dict:
        """Model at ``pose``: RGBDImages on the device, "target" (the bends left out) and "whole", and "depth_m",
        the depth in metres (NumPy), all without the young surface (``track_min_weight``); nothing left out when
        ``filtered`` is False. :mod:`reconstruction.raycast_surface`."""
        import open3d as o3d
        import open3d.core as o3c

        cfg = self.cfg
        grid = self.model.voxel_grid
        if self.integrated_last:
            blocks = self.model.frustum_block_coords
        else:  # the last integrated frustum may be far away: take the blocks this view touches
            blocks = grid.compute_unique_block_coordinates(
                o3d.t.geometry.Image(o3c.Tensor(prepared.depth, device=self.device)), self.K,
                o3c.Tensor(np.linalg.inv(pose), o3c.float64), self.scale, cfg.depth_max, cfg.trunc)
        # surface fused from track_min_weight frames, or from half the frames fused so far while they are fewer
        min_weight = max(cfg.raycast_min_weight, min(cfg.track_min_weight, 0.5 * self.fused) if filtered else 0.0)
        view = raycast_surface.render(grid, blocks, self.K, pose, self.rays, cfg, self.scale, self.odo.uses_color,
                                      cfg.bend_angle if filtered else 0.0, min_weight)
        # point-to-plane ignores colour; any image of the right size will do
        color = o3d.t.geometry.Image(view.color if view.color is not None else
                                     o3c.Tensor(prepared.color, device=self.device))
        target, whole = (o3d.t.geometry.RGBDImage(color, o3d.t.geometry.Image(d)) for d in (view.tracked, view.whole))
        return {"target": target, "whole": whole, "depth_m": view.depth, "left_out": view.left_out}

    def _track(self, report: FrameReport, source, prepared: PreparedFrame, predicted: np.ndarray,
               raycast: dict | None) -> np.ndarray:
        """Pose of the frame; ``source`` is its RGBDImage with uint8 colour (as frame-to-frame odometry needs)."""
        cfg = self.cfg
        if raycast is not None:
            pose, ok = self._frame_to_model(report, source, prepared, predicted, raycast, not self.lost_last)
            if not ok and raycast["left_out"].any():  # what was left out may be missing: the whole model
                whole = {**raycast, "target": raycast["whole"], "left_out": np.zeros_like(raycast["left_out"])}
                pose, ok = self._frame_to_model(report, source, prepared, predicted, whole, not self.lost_last)
            if ok:
                return pose
            rejected = f"frame-to-model rejected ({report.note})"
        else:
            rejected = ""
        # Frame-to-frame: against the previous frame in that mode, else the last good frame as fallback.
        key = self.keyframe
        estimate = register(source, key.rgbd, self.intrinsics, self.scale, prepared.valid_pixels, self.frame_odo,
                            np.linalg.inv(key.pose) @ predicted)
        pose = key.pose @ estimate.transform
        if self._accept(report, estimate, pose, predicted, coverage_ok=True, check_jump=not self.lost_last):
            if not (raycast is None and cfg.mode == "frame-to-frame"):
                report.status, report.note = "recovered", rejected
            return pose
        report.status = "lost"
        report.note = "; ".join(n for n in (rejected, f"frame-to-frame rejected ({report.note})") if n)
        return predicted

    def _frame_to_model(self, report: FrameReport, source, prepared: PreparedFrame, predicted: np.ndarray,
                        raycast: dict, check_jump: bool) -> tuple[np.ndarray, bool]:
        """Track against the model rendered at ``predicted``: (pose, whether the checks accept it)."""
        # pixels whose model pixel was left out (near a bend) count neither for the coverage nor the fitness
        seen = (prepared.depth > 0) & ~raycast["left_out"]
        report.coverage = float(np.count_nonzero((raycast["depth_m"] > 0) & seen) / max(1, np.count_nonzero(seen)))
        matchable = int(np.count_nonzero(seen & (prepared.depth < self.cfg.depth_max * self.scale)))  # = valid_pixels
        # The raycast colour is float in [0, 1]: give the input the same range for Intensity and Hybrid.
        model_source = prepared.rgbd(self.device, float_color=True) if self.odo.uses_color else source
        estimate = register(model_source, raycast["target"], self.intrinsics, self.scale, matchable, self.odo,
                            np.eye(4))
        pose = predicted @ estimate.transform
        return pose, self._accept(report, estimate, pose, predicted, report.coverage >= self.cfg.min_coverage,
                                  check_jump)

    def _accept(self, report: FrameReport, estimate: OdometryEstimate, pose: np.ndarray, predicted: np.ndarray,
                coverage_ok: bool, check_jump: bool) -> bool:
        """Whether ``estimate`` passes the checks; ``check_jump``: also that ``pose`` stays near ``predicted``
        (not after a lost frame, whose prediction is a guess)."""
        cfg = self.cfg
        jump_t, jump_r = pose_difference(predicted, pose)
        checks = {
            "singular system": estimate.ok,
            "low fitness": estimate.fitness_valid >= cfg.min_fitness,
            "high rmse": estimate.inlier_rmse <= cfg.max_rmse,
            "pose jump": not check_jump or (jump_t <= cfg.max_jump_translation and jump_r <= cfg.max_jump_rotation),
            "low raycast coverage": coverage_ok,
        }
        failed = [name for name, ok in checks.items() if not ok]
        report.note = ", ".join(failed)
        if not failed:
            report.fitness, report.inlier_rmse = estimate.fitness_valid, estimate.inlier_rmse
            report.jump_translation, report.jump_rotation = jump_t, jump_r
        return not failed

    def _integrate(self, report: FrameReport, prepared: PreparedFrame, rgbd, pose: np.ndarray) -> None:
        """Fuse a tracked or recovered frame (``rgbd``: ``prepared`` on the device, uint8 colour), unless it is
        one of the first ``confirm_frames`` accepted frames after a lost or relocalised one."""
        import open3d.core as o3c
        from open3d.t.pipelines import slam

        cfg = self.cfg
        confirmed = report.status in ("tracked", "recovered") and (not self.was_lost or
                                                                 self.streak >= cfg.confirm_frames)
        if confirmed:
            self.was_lost = False
        self.integrated_last = False
        if not cfg.integrate or not confirmed or prepared.valid_pixels == 0:
            return
        height, width = prepared.depth.shape
        input_frame = slam.Frame(height, width, self.K_integrate, self.device)
        input_frame.set_data_from_image("depth", rgbd.depth)
        input_frame.set_data_from_image("color", rgbd.color)
        self.model.update_frame_pose(len(self.poses), o3c.Tensor(pose, o3c.float64))
        try:
            self.model.integrate(input_frame, self.scale, cfg.depth_max, cfg.trunc)
        except RuntimeError as exc:
            if "No block is touched" not in str(exc):
                raise
            report.note = "nothing to integrate"
            return
        report.integrated = self.integrated_last = True
        self.model_empty, self.fused = False, self.fused + 1
        self.capacity.integrated(report.index)
        self.carver.integrated(self.model, prepared.depth, pose)

