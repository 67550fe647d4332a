"""The model's surface as frame-to-model tracking sees it: sub-voxel depth, and the pixels near bends.

Sub-voxel depth (``refine``): Open3D's raycast reads each ray sample from the voxel
``floor(p / voxel)`` without interpolating, so its depth is a staircase that lies
up to a voxel off the integrated surface (on the demo alley at 1 cm voxels, for a
model integrated at the true poses and rendered from one: 8 mm median too far;
rendering from a camera moved half a voxel, the old correction, leaves 2-10 mm per
image band). One Newton step on the trilinearly interpolated TSDF along each ray,
from the eight voxels around the rendered point, puts it back: 0.0-0.5 mm.

Bends (``bend_mask``): where two surfaces meet (the curb's edge, the windrow
against the curb, the rail), the TSDF rounds the corner by several millimetres
over the truncation band, in the same way in every frame. Tracking against those
pixels pulls each pose the same way, and the model, integrated at those poses,
inherits the pull: on a straight alley the camera tilts a little more every metre.
The tracker leaves out the model pixels near a bend sharper than ``angle`` or a gap,
as long as :data:`BEND_KEEP` of the view stays: a view of little but corners (a box
room at coarse voxels) would keep too few surfaces to hold every direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ATTRIBUTES = ["index", "interp_ratio", "mask"]  # what ``refine`` needs from the raycast besides the depth
SMOOTHING = 5  # pixels: the box the depth is averaged over before normals are taken
NORMAL_STEP = 3  # pixels between the normals compared for a bend
BEND_GROW = 2  # pixels left out around each bend
ALL_EIGHT = np.frombuffer(bytes([1] * 8), np.uint64)[0]  # eight true bools read as one word
BEND_KEEP = 0.6  # the bends are left out only while this share of the rendered pixels stays


def trilinear_weights() -> np.ndarray:
    """8×32: the raycast's eight corner ratios (k = dx + 2 dy + 4 dz, each the product of the corner's weights
    along x, y and z) times this give, per corner, its weight in the trilinear value (columns 0-7) and in the
    value's derivative along x, y and z (8-15, 16-23, 24-31). Along x, a corner's weight is +-(the other two
    axes' weights), which is the sum of its ratio and that of the corner across x."""
    weights = np.zeros((8, 32), np.float32)
    weights[range(8), range(8)] = 1.0
    for axis, bit in enumerate((1, 2, 4), start=1):
        for k in range(8):
            sign = 1.0 if k & bit else -1.0
            weights[k, 8 * axis + k] += sign
            weights[k ^ bit, 8 * axis + k] += sign
    return weights


TRILINEAR = trilinear_weights()


@dataclass
class View:
    """The model seen from a camera: ``depth`` in metres (H×W NumPy, 0 = none); on the grid's device, in sensor
    units (H×W×1), ``whole`` the same and ``tracked`` the depth to track against (without the bends where they are
    left out); ``left_out`` the pixels of ``depth`` missing from ``tracked`` (H×W bool); ``color`` (on the device;
    None unless asked for)."""

    depth: np.ndarray
    whole: object
    tracked: object
    left_out: np.ndarray
    color: object | None


def depth_only_pose(pose: np.ndarray, config) -> np.ndarray:
    """Where to put the camera (world from camera) to see the surface at ``pose`` with Open3D's raycast of depth
    alone, for the tracker's ``config``: moved half a voxel along +x, +y and +z (its mean offset), unless the
    ``raycast`` is "plain"."""
    if config.raycast == "plain":
        return pose
    shifted = pose.copy()
    shifted[:3, 3] += 0.5 * config.voxel_size
    return shifted


def render(grid, blocks, K, pose: np.ndarray, rays: np.ndarray, config, depth_scale: float, color: bool,
           bend_angle: float, min_weight: float) -> View:
    """Raycast ``blocks`` of ``grid`` seen from a camera at ``pose`` (world from camera) with the tracker's
    ``config`` (its ``raycast`` surface, depth range and truncation), voxels fused from at least ``min_weight``
    frames; the bends
    sharper than ``bend_angle`` are left out of ``tracked`` (0: none). ``K``: the camera matrix (Open3D tensor);
    ``rays``: H×W×3 pixel rays (z = 1)."""
    import open3d.core as o3c

    refined = config.raycast == "refined"
    height, width = rays.shape[:2]
    attributes = ["depth"] + (["color"] if color else []) + (ATTRIBUTES if refined else [])
    camera = pose if refined else depth_only_pose(pose, config)
    result = grid.ray_cast(blocks, K, o3c.Tensor(np.linalg.inv(camera), o3c.float64), width, height, attributes,
                           depth_scale, config.depth_min, config.depth_max, min_weight, config.trunc)
    if refined:
        depth = refine(result, grid, depth_scale, config.voxel_size, rays, pose[:3, :3])
    else:
        depth = result["depth"].cpu().numpy()[..., 0] / depth_scale
    device = grid.hashmap().device
    whole = o3c.Tensor((depth * depth_scale)[..., None], device=device) if refined else result["depth"]
    kept = without_bends(depth, rays, bend_angle) if bend_angle else None
    if kept is None:
        return View(depth, whole, whole, np.zeros(depth.shape, bool), result["color"] if color else None)
    tracked = o3c.Tensor((kept * depth_scale)[..., None], device=device)
    return View(depth, whole, tracked, (depth > 0) & (kept == 0), result["color"] if color else None)


def refine(result, grid, depth_scale: float, voxel: float, rays: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Depth in metres (H×W, 0 = none) of the surface along each ray of ``result``, a raycast of ``grid`` made with
    :data:`ATTRIBUTES` and "depth" from a camera with ``rotation`` (world from camera) at ``voxel`` metres;
    ``rays``: H×W×3 pixel rays (z = 1) in the camera. One Newton step on the trilinear TSDF along the ray, at
    most a voxel and a half; a ray whose eight voxels around the rendered point were not all observed keeps the
    raycast's depth."""
    depth = result["depth"].cpu().numpy()[..., 0] / depth_scale
    mask = result["mask"].cpu().numpy()
    # all eight neighbours observed: the eight bools of a pixel, read as one 64-bit word, are all ones
    complete = np.flatnonzero((depth.reshape(-1) > 0) & (mask.reshape(-1, 8).view(np.uint64)[:, 0] == ALL_EIGHT))
    tsdf = grid.attribute("tsdf").reshape((-1,))
    values = corner_values(tsdf, result["index"], result["mask"], complete, on_device=not tsdf.is_cpu)
    ratio = np.take(result["interp_ratio"].cpu().numpy().reshape(-1, 8), complete, axis=0)
    # rows: the trilinear value and its derivatives along x, y, z per voxel (:func:`trilinear_weights`)
    terms = np.einsum("nak,nk->an", (ratio @ TRILINEAR).reshape(-1, 4, 8), values)
    value = terms[0]
    directions = np.take(rays.reshape(-1, 3), complete, axis=0) @ rotation.T.astype(np.float32)
    slope = np.einsum("an,na->n", terms[1:], directions) / voxel
    usable = slope < -1e-6  # the TSDF falls along the ray, as in front of a surface seen from here
    step = np.zeros_like(value)
    step[usable] = -value[usable] / slope[usable]
    refined = depth.astype(np.float32).reshape(-1)
    refined[complete] += np.clip(step, -1.5 * voxel, 1.5 * voxel)
    return refined.reshape(depth.shape)


def corner_values(tsdf, index, mask, pixels: np.ndarray, on_device: bool) -> np.ndarray:
    """The TSDF (flat tensor) at the eight voxels of each of ``pixels`` (flat indices into the raycast's ``index``
    and ``mask``, H×W×8 tensors), N×8: gathered in NumPy, or ``on_device`` (a GPU's grid: only the eight values
    per pixel come over; the suite runs this path on the CPU)."""
    import open3d.core as o3c

    if not on_device:
        return tsdf.numpy()[np.take(index.numpy().reshape(-1, 8), pixels, axis=0)]
    safe = index * mask.to(o3c.int64)  # voxel 0 where a neighbour is missing; those pixels are not asked for
    return np.take(tsdf[safe.reshape((-1,))].cpu().numpy().reshape(-1, 8), pixels, axis=0)


def bend_mask(depth: np.ndarray, rays: np.ndarray, angle: float) -> np.ndarray:
    """Pixels of ``depth`` (metres, 0 = none) within :data:`BEND_GROW` of a bend sharper than ``angle`` degrees or
    of a gap. ``rays``: H×W×3 pixel rays (z = 1) in the camera."""
    import cv2

    valid = (depth > 0).astype(np.float32)
    box = (SMOOTHING, SMOOTHING)
    total = cv2.boxFilter(depth, -1, box, normalize=False)
    count = cv2.boxFilter(valid, -1, box, normalize=False)
    smooth = np.where(count > 0, total / np.maximum(count, 1.0), 0.0).astype(np.float32)
    points = [rays[..., 0] * smooth, rays[..., 1] * smooth, smooth]
    du = [p[1:-1, 2:] - p[1:-1, :-2] for p in points]
    dv = [p[2:, 1:-1] - p[:-2, 1:-1] for p in points]
    normal = np.stack([du[1] * dv[2] - du[2] * dv[1], du[2] * dv[0] - du[0] * dv[2], du[0] * dv[1] - du[1] * dv[0]])
    normal /= np.sqrt((normal * normal).sum(0)) + 1e-12
    near = np.ones(depth.shape, bool)  # the border has no normal: it counts as a gap
    inner = near[1:-1, 1:-1]
    inner[:] = (valid[1:-1, 1:-1] * valid[1:-1, 2:] * valid[1:-1, :-2] * valid[2:, 1:-1] * valid[:-2, 1:-1]) == 0
    cos, s = np.cos(np.radians(angle)), NORMAL_STEP
    across = (normal[:, :, :-s] * normal[:, :, s:]).sum(0) < cos  # normals s pixels apart along a row
    inner[:, :-s] |= across
    inner[:, s:] |= across
    down = (normal[:, :-s] * normal[:, s:]).sum(0) < cos  # and along a column
    inner[:-s] |= down
    inner[s:] |= down
    kernel = np.ones((2 * BEND_GROW + 1, 2 * BEND_GROW + 1), np.uint8)
    return cv2.dilate(near.astype(np.uint8), kernel) > 0


def without_bends(depth: np.ndarray, rays: np.ndarray, angle: float) -> np.ndarray | None:
    """``depth`` with the pixels of :func:`bend_mask` set to 0, or None when less than :data:`BEND_KEEP` of its
    pixels would stay."""
    rendered = depth > 0
    kept = rendered & ~bend_mask(depth, rays, angle)
    if np.count_nonzero(kept) < BEND_KEEP * np.count_nonzero(rendered):
        return None
    return np.where(kept, depth, 0.0).astype(np.float32)
