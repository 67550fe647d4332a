"""The tracker's settings and their rules, checked before any work.

:class:`TrackerConfig` refuses an impossible value when it is made, and
:meth:`TrackerConfig.check` also refuses a run the tracker cannot use (no depth,
intrinsics or depth scale that are not positive). The CLI and the app's 3D tab
both go through them (via :func:`reconstruction.pipeline.reconstruct`), so the
messages name the setting, not a command-line flag.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from labeling.errors import BarnlabError
from labeling.run import Run
from reconstruction.choices import RAYCAST_SURFACES, TRACKING_MODES
from reconstruction.odometry import METHODS, OdometryConfig

MODES = TRACKING_MODES


class SettingError(BarnlabError):
    """A reconstruction setting, or the run it would be applied to, cannot work."""


@dataclass(frozen=True)
class TrackerConfig:
    """Tracking settings. Lengths in metres, ``trunc`` in voxels, rotations in degrees.

    ``iterations`` per pyramid level, coarse to fine, for frame-to-model tracking
    (Open3D's dense SLAM default; the thesis's 10/10/10 costs three times the
    tracking time for the same ATE on fr1_rpy), ``frame_iterations`` for
    frame-to-frame odometry (mode and fallback; the thesis's 10/10/10, which a
    model-less alignment needs); ``mask_dilation`` in pixels;
    ``device`` "cpu", "cuda" or None for CUDA:0 when available else CPU:0.
    ``block_count`` (voxel blocks to reserve) defaults to 40000 on CUDA, whose hash
    map cannot grow, and 2000 on the CPU, whose hash map grows on demand.
    The ``min_*``/``max_*`` fields and ``confirm_frames`` drive loss detection;
    ``relocalise`` turns on the search for a lost camera (:mod:`reconstruction.relocalise`);
    ``carve_every`` N > 0 clears model surface that every Nth integrated frame sees through
    (:mod:`reconstruction.free_space`), 0 leaves it.
    ``raycast``: how the model's depth is rendered for tracking: "refined" (sub-voxel,
    :mod:`reconstruction.raycast_surface`), "shifted" (Open3D's raycast from a camera moved half
    a voxel, see :mod:`reconstruction.tracker`) or "plain"; ``bend_angle``: model pixels near a
    bend sharper than this are left out of frame-to-model tracking (0: none are).
    ``track_min_weight`` N > 0: frames are tracked against model surface fused from at least N frames (over
    the first 2N frames, from half of those fused so far), so the young edge of the model, seen by a few frames
    at the image's border, cannot turn the camera: for a robot's pass along an alley (30 holds the heading
    over 90 m); a hand-held camera that sweeps a room sees too little old surface for it. 0: off.
    ``raycast_min_weight``: the surface the raycasts find (> 0: fused at least once).
    """

    method: str = "p2p"
    mode: str = "frame-to-model"
    voxel_size: float = 0.01
    block_resolution: int = 16
    block_count: int | None = None
    depth_min: float = 0.1
    depth_max: float = 3.0
    trunc: float = 8.0
    depth_diff: float = 0.07
    iterations: tuple[int, ...] = (6, 3, 1)
    frame_iterations: tuple[int, ...] = (10, 10, 10)
    mask_dilation: int = 4
    undistort: bool = True
    device: str | None = None
    integrate: bool = True
    motion_prior: bool = True
    raycast: str = "refined"
    integration_correction: bool = True
    raycast_min_weight: float = 0.5  # > 0: never-observed (weight 0) voxels are not surfaces
    track_min_weight: float = 0.0
    bend_angle: float = 30.0
    min_fitness: float = 0.3
    max_rmse: float = 0.05
    max_jump_translation: float = 0.1
    max_jump_rotation: float = 10.0
    min_coverage: float = 0.3
    confirm_frames: int = 3
    relocalise: bool = True
    carve_every: int = 0

    def __post_init__(self):
        problems = _problems(self)
        if problems:
            raise SettingError("reconstruction settings: " + "; ".join(problems))
        check_device(self.device)

    def check(self, run: Run) -> None:
        """Raise :class:`SettingError` when ``run`` cannot be reconstructed (no depth, bad camera or scale)."""
        k = run.intrinsics
        problems = [f"{name} is {value:g} (must be > 0)" for name, value in
                    (("fx", k.fx), ("fy", k.fy), ("the depth scale", run.depth_scale),
                     ("the image width", k.width), ("the image height", k.height)) if not _positive(value)]
        if problems:
            raise SettingError(f"run {run.name!r} cannot be reconstructed: {', '.join(problems)}; "
                               "import it again with the right camera and depth scale")
        if not run.has_depth:
            raise SettingError(f"run {run.name!r} has no depth images; reconstruction needs RGB-D frames "
                               "(import a source with depth)")

    def odometry(self, frame_to_frame: bool = False) -> OdometryConfig:
        iterations = self.frame_iterations if frame_to_frame else self.iterations
        return OdometryConfig(self.method, tuple(iterations), self.depth_max, self.depth_diff,
                              self.mask_dilation, self.undistort, self.device)

    def as_dict(self) -> dict:
        data = asdict(self)
        data["iterations"], data["frame_iterations"] = list(self.iterations), list(self.frame_iterations)
        return data


def _positive(value) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value) and value > 0


def _problems(c: TrackerConfig) -> list[str]:
    """Every rule ``c`` breaks, as text for the user."""
    def number(value) -> bool:
        return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)

    rules = [
        (c.method in METHODS, f"unknown odometry method {c.method!r}; use one of {', '.join(METHODS)}"),
        (c.mode in MODES, f"unknown tracking mode {c.mode!r}; use one of {', '.join(MODES)}"),
        (number(c.voxel_size) and c.voxel_size > 0, f"the voxel size must be > 0 m (got {c.voxel_size})"),
        (number(c.depth_min) and c.depth_min >= 0, f"the minimum depth must be >= 0 m (got {c.depth_min})"),
        (number(c.depth_max) and c.depth_max > 0, f"the maximum depth must be > 0 m (got {c.depth_max})"),
        (not (number(c.depth_min) and number(c.depth_max)) or c.depth_max <= 0 or c.depth_max > c.depth_min,
         f"the maximum depth ({c.depth_max} m) must be beyond the minimum depth ({c.depth_min} m)"),
        (number(c.trunc) and c.trunc > 0, f"the truncation must be > 0 voxels (got {c.trunc})"),
        (number(c.depth_diff) and c.depth_diff > 0,
         f"the correspondence distance must be > 0 m (got {c.depth_diff})"),
        (isinstance(c.block_resolution, int) and c.block_resolution > 0,
         f"the block resolution must be a whole number > 0 (got {c.block_resolution})"),
        (c.block_count is None or (isinstance(c.block_count, int) and c.block_count > 0),
         f"the voxel block count must be a whole number > 0 (got {c.block_count})"),
        (isinstance(c.mask_dilation, int) and c.mask_dilation >= 0,
         f"the mask dilation must be a whole number >= 0 pixels (got {c.mask_dilation})"),
        (isinstance(c.confirm_frames, int) and c.confirm_frames >= 0,
         f"the confirmation frames must be a whole number >= 0 (got {c.confirm_frames})"),
        (isinstance(c.carve_every, int) and not isinstance(c.carve_every, bool) and c.carve_every >= 0,
         f"the free-space carving interval must be a whole number >= 0 frames (got {c.carve_every})"),
        (number(c.min_fitness) and 0 <= c.min_fitness <= 1,
         f"the minimum fitness must be in [0, 1] (got {c.min_fitness})"),
        (number(c.min_coverage) and c.min_coverage >= 0, f"the minimum coverage must be >= 0 (got {c.min_coverage})"),
        (c.raycast in RAYCAST_SURFACES,
         f"unknown raycast surface {c.raycast!r}; use one of {', '.join(RAYCAST_SURFACES)}"),
        (number(c.bend_angle) and 0 <= c.bend_angle < 90,
         f"the bend angle must be in [0, 90) degrees (got {c.bend_angle})"),
        (number(c.raycast_min_weight) and c.raycast_min_weight >= 0,
         f"the raycast weight must be >= 0 (got {c.raycast_min_weight})"),
        (number(c.track_min_weight) and c.track_min_weight >= 0,
         f"the tracking weight must be >= 0 frames (got {c.track_min_weight})"),
    ]
    for name, value in (("maximum inlier RMSE", c.max_rmse), ("maximum jump", c.max_jump_translation),
                        ("maximum turn", c.max_jump_rotation)):
        rules.append((number(value) and value > 0, f"the {name} must be > 0 (got {value})"))
    for name, levels in (("iterations", c.iterations), ("frame-to-frame iterations", c.frame_iterations)):
        rules.append((len(levels) > 0 and all(isinstance(n, int) and n > 0 for n in levels),
                      f"the {name} per pyramid level must be whole numbers > 0 (got {list(levels)})"))
    return [text for ok, text in rules if not ok]


def check_device(name: str | None) -> None:
    """Raise :class:`SettingError` unless ``name`` (None, "cpu", "cuda", "CUDA:1", ...) is a device Open3D can use."""
    if name is None:
        return
    kind, _, number = name.upper().partition(":")
    if kind not in ("CPU", "CUDA") or (number and not number.isdigit()):
        raise SettingError(f"unknown device {name!r}; use cpu or cuda")
    if kind == "CPU":
        return
    import open3d as o3d
    import open3d.core as o3c

    count = o3c.cuda.device_count() if o3c.cuda.is_available() else 0
    if count > int(number or 0):
        return
    if not o3d._build_config.get("BUILD_CUDA_MODULE"):
        why = "Open3D was built without CUDA"
    elif count:
        why = f"Open3D was built with CUDA and sees {count} GPU(s), not {name}"
    else:
        why = "Open3D was built with CUDA but finds no GPU or no working driver"
    raise SettingError(f"no CUDA device ({why}); reconstruct on the CPU instead")
