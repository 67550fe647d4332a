"""Masked RGB-D odometry (thesis 3.1) on ``open3d.t.pipelines.odometry.rgbd_odometry_multi_scale``.

Convention: an estimate's ``transform`` is ``target_from_source``; it maps a
point in the source camera's frame into the target camera's frame, so
``world_from_source = world_from_target @ transform``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labeling.errors import BarnlabError
from labeling.run import Frame, Intrinsics, Run
from reconstruction.choices import ODOMETRY_METHODS
from reconstruction.rgbd import PreparedFrame, intrinsic_tensor, prepare, resolve_device, undistorter_for

METHODS = ODOMETRY_METHODS
UNSOLVABLE = ("Singular 6x6 linear system", "Invalid inlier_count")


@dataclass(frozen=True)
class OdometryConfig:
    """``iterations`` per pyramid level, coarse to fine (three levels); ``mask_dilation`` in pixels."""

    method: str = "p2p"
    iterations: tuple[int, ...] = (10, 10, 10)
    depth_max: float = 3.0
    depth_diff: float = 0.07
    mask_dilation: int = 4
    undistort: bool = True
    device: str | None = None

    def __post_init__(self):
        if self.method not in METHODS:
            raise BarnlabError(f"unknown odometry method {self.method!r}; use one of {', '.join(METHODS)}")

    @property
    def uses_color(self) -> bool:
        return self.method != "p2p"


@dataclass
class OdometryEstimate:
    """``transform``: 4x4 target_from_source; ``fitness_valid``: inlier share of the source's valid pixels.

    ``ok`` is False when Open3D could not solve (singular system, no inliers); ``transform`` is then ``init``.
    """

    transform: np.ndarray
    fitness_valid: float
    inlier_rmse: float
    ok: bool


def _o3d_method(name: str):
    from open3d.t.pipelines import odometry

    return {"p2p": odometry.Method.PointToPlane, "hybrid": odometry.Method.Hybrid,
            "intensity": odometry.Method.Intensity}[name]


def register(source, target, intrinsics: Intrinsics, depth_scale: float, source_valid: int,
             config: OdometryConfig, init: np.ndarray | None = None) -> OdometryEstimate:
    """Align the ``source`` RGBDImage to the ``target`` one (both on one device), starting at ``init``.

    ``source_valid`` is the number of source pixels with usable depth: Open3D's
    fitness divides inliers by all pixels, so masking would lower it; we divide by the valid ones.
    """
    import open3d as o3d
    import open3d.core as o3c
    from open3d.t.pipelines import odometry

    init = np.eye(4) if init is None else np.asarray(init, float)
    criteria = [odometry.OdometryConvergenceCriteria(int(n)) for n in config.iterations]
    try:
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            result = odometry.rgbd_odometry_multi_scale(
                source, target, intrinsic_tensor(intrinsics), o3c.Tensor(init, o3c.float64), depth_scale,
                config.depth_max, criteria, _o3d_method(config.method), odometry.OdometryLossParams(config.depth_diff))
    except RuntimeError as exc:  # nothing to align: too few valid pixels or no overlap
        if not any(text in str(exc) for text in UNSOLVABLE):
            raise
        return OdometryEstimate(init, 0.0, float("inf"), False)
    pixels = source.depth.rows * source.depth.columns
    fitness_valid = result.fitness * pixels / source_valid if source_valid else 0.0
    return OdometryEstimate(result.transformation.cpu().numpy(), float(fitness_valid),
                            float(result.inlier_rmse), True)


def prepare_frame(frame: Frame, intrinsics: Intrinsics, depth_scale: float, mask: np.ndarray | None,
                  config: OdometryConfig) -> PreparedFrame:
    """Undistort (when configured and the camera has distortion) and mask one frame."""
    if frame.depth is None:
        raise BarnlabError(f"frame {frame.index} has no depth; odometry needs RGB-D frames")
    undistorter = undistorter_for(intrinsics) if config.undistort else None
    return prepare(frame.color, frame.depth, mask, config.mask_dilation, config.depth_max, depth_scale, undistorter)


def frame_to_frame(source: Frame, target: Frame, intrinsics: Intrinsics, depth_scale: float,
                   source_mask: np.ndarray | None = None, target_mask: np.ndarray | None = None,
                   config: OdometryConfig = OdometryConfig(), init: np.ndarray | None = None) -> OdometryEstimate:
    """Masked odometry from ``source`` to ``target``: ``transform`` is target_from_source (see module doc).

    Both masks (H×W bool, True = dynamic) are dilated by ``config.mask_dilation``
    and removed from the depth; ``init`` is the prior target_from_source (identity when None).
    """
    device = resolve_device(config.device)
    src = prepare_frame(source, intrinsics, depth_scale, source_mask, config)
    dst = prepare_frame(target, intrinsics, depth_scale, target_mask, config)
    return register(src.rgbd(device), dst.rgbd(device), intrinsics, depth_scale, src.valid_pixels, config, init)


def relative_pose(run: Run, source: Frame, target: Frame, source_dynamic: np.ndarray | None,
                  target_dynamic: np.ndarray | None) -> np.ndarray:
    """target_from_source by masked RGB-D odometry (``labeling.propagation.PoseEstimate``); the dynamic masks (cows) are left out of the fit.

    Odometry converges only over small motions, so when frames lie between the two
    it first chains frame-to-frame estimates through them (without masks), then
    refines the direct estimate from that start.
    """
    measured = source.depth[source.depth > 0]
    if measured.size == 0:
        raise BarnlabError(f"frame {source.index} has no depth measurements; odometry needs depth")
    depth_max = float(np.percentile(measured, 99)) / run.depth_scale + 0.5
    config = OdometryConfig(method="hybrid", depth_max=depth_max)
    quick = OdometryConfig(method="p2p", iterations=(6, 4, 2), depth_max=depth_max)  # small steps converge fast
    step = 1 if target.index > source.index else -1
    chained, previous = np.eye(4), source
    for index in range(source.index + step, target.index, step):
        frame = run.load(index)
        if frame.depth is None:
            continue
        estimate = frame_to_frame(previous, frame, run.intrinsics, run.depth_scale, config=quick)
        if estimate.ok:
            chained, previous = estimate.transform @ chained, frame
    if previous is not source:
        estimate = frame_to_frame(previous, target, run.intrinsics, run.depth_scale, None, target_dynamic, quick)
        if estimate.ok:
            chained = estimate.transform @ chained
    estimate = frame_to_frame(source, target, run.intrinsics, run.depth_scale, source_dynamic, target_dynamic,
                              config, init=chained)
    if not estimate.ok:
        raise BarnlabError(f"odometry from frame {source.index} to frame {target.index} of run {run.name!r} failed "
                           "(too little depth structure); static masks cannot be warped")
    return estimate.transform
