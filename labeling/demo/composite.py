"""Synthetic moving objects composited into a real static RGB-D run: a dynamic scene with known poses and masks.

Walking cows (the demo's ellipsoid cows, scaled to calf size) move in WORLD
coordinates past the camera of a real run that has ground-truth poses (e.g. TUM
fr1_rpy). Each frame is rendered with the ground-truth camera pose at the
frame's timestamps (colour at the colour stamp, depth at the depth stamp),
through the run's pinhole intrinsics, with the demo's Kinect-like sensor model
(depth noise, quantisation and edge holes; shading). Per pixel the nearer
surface wins; where the scene has no depth the object wins. The mask of every
pixel the object took (in colour or depth) is kept exactly.

Each object is anchored to the view of one reference frame: it passes through a
point ``distance`` metres in front of that camera, walking sideways through its
view, upright in it. References are spread over the run, so objects are seen
through most of it. Everything is a deterministic function of the seed.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from labeling.atomic import atomic_folder, write_image, write_json, write_text
from labeling.errors import BarnlabError, InputError
from labeling.progress import Progress, silent
from labeling.run import FrameRef, Run, read_color, read_depth
from labeling.trajectory import Trajectory, read_tum

MASKS_FOLDER = "masks"
INFO_FILE = "objects.json"
# Light direction in the first frame's camera coordinates (from above, slightly left, towards the scene).
LIGHT_CAMERA = np.array([-0.3, -0.8, -0.5]) / np.linalg.norm([-0.3, -0.8, -0.5])


@dataclass(frozen=True)
class CompositeConfig:
    """How many objects, how large, how near and how fast; ``seed`` fixes everything."""

    objects: int = 3
    seed: int = 0
    scale: float = 0.42
    """Size relative to the demo's adult cow (about 2.2 m long with the head): 0.42 is calf-sized."""
    distance: tuple[float, float] = (0.8, 1.1)
    """Range of the distance (m) from the reference camera at which an object crosses its view."""
    speed: tuple[float, float] = (0.25, 0.45)
    """Walking speed range, m/s."""


@dataclass(frozen=True)
class PlacedCow:
    """A demo cow moved into the run's world by ``placement`` (rigid, 4×4) and scaled by ``scale``."""

    cow: object  # labeling.demo.cows.Cow
    placement: np.ndarray
    scale: float
    reference_time: float

    def parts(self, t: float) -> list:
        """The cow's ellipsoids at absolute time ``t`` (seconds), in world coordinates."""
        rotation, offset, s = self.placement[:3, :3], self.placement[:3, 3], self.scale
        parts = []
        for part in self.cow.parts(t - self.reference_time):
            parts.append(dataclasses.replace(
                part, center=offset + s * rotation @ part.center, semi=s * np.asarray(part.semi),
                rotation=rotation @ part.rotation, material=_moved_material(part.material, rotation, offset, s)))
        return parts


def _moved_material(material, rotation: np.ndarray, offset: np.ndarray, scale: float):
    def moved(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        return material((points - offset) @ rotation / scale, normals @ rotation)

    return moved


def place_objects(groundtruth: Trajectory, timestamps: np.ndarray, config: CompositeConfig) -> list[PlacedCow]:
    """Objects for a run whose frames are at ``timestamps``, anchored at evenly spread reference frames."""
    from labeling.demo.cows import COATS, PLATFORM_Z, Cow
    from labeling.demo.textures import NoiseTile

    rng = np.random.default_rng(config.seed)
    patches = NoiseTile(rng, cells_per_m=9.0, falloff=2.2)
    coats = sorted(COATS)
    objects = []
    for k in range(config.objects):
        reference = float(timestamps[int((k + 0.5) / config.objects * len(timestamps))])
        camera = interpolate_pose(groundtruth, reference)
        right, up, forward = camera[:3, 0], -camera[:3, 1], camera[:3, 2]
        yaw = rng.uniform(-0.5, 0.5)
        walk = np.cos(yaw) * right + np.sin(yaw) * forward
        walk *= rng.choice([-1.0, 1.0])
        rotation = np.column_stack([walk, np.cross(up, walk), up])
        anchor = camera[:3, 3] + rng.uniform(*config.distance) * forward + rng.uniform(-0.1, 0.1) * up
        placement = np.eye(4)
        placement[:3, :3] = rotation
        # The cow's body centre (1 m above its origin on the platform) passes the anchor at the reference time.
        placement[:3, 3] = anchor - config.scale * rotation @ np.array([0.0, 0.0, PLATFORM_Z + 1.0])
        cow = Cow(label=2 + k, x=0.0, y=0.0, heading=0.0, coat=coats[k % len(coats)], patches=patches,
                  patch_offset=tuple(rng.uniform(0, 20, 2)), velocity=rng.uniform(*config.speed) / config.scale,
                  phase=rng.uniform(0, 2 * np.pi))
        objects.append(PlacedCow(cow, placement, config.scale, reference))
    return objects


def interpolate_pose(trajectory: Trajectory, t: float) -> np.ndarray:
    """World-from-camera pose at time ``t``: linear in position, spherical-linear in rotation."""
    import cv2

    stamps = trajectory.timestamps
    if not stamps[0] <= t <= stamps[-1]:
        raise BarnlabError(f"time {t:.4f} lies outside the ground truth ({stamps[0]:.4f}..{stamps[-1]:.4f})")
    j = int(np.clip(np.searchsorted(stamps, t), 1, len(stamps) - 1))
    a, b = trajectory.poses[j - 1], trajectory.poses[j]
    span = stamps[j] - stamps[j - 1]
    w = 0.0 if span <= 0 else (t - stamps[j - 1]) / span
    delta, _ = cv2.Rodrigues(a[:3, :3].T @ b[:3, :3])
    step, _ = cv2.Rodrigues(w * delta)
    pose = np.eye(4)
    pose[:3, :3] = a[:3, :3] @ step
    pose[:3, 3] = (1 - w) * a[:3, 3] + w * b[:3, 3]
    return pose


@dataclass
class ObjectLayer:
    """The objects as seen in one image: colour (uint8), depth in the run's units (0 = hole), and where they are."""

    color: np.ndarray
    depth: np.ndarray
    true_depth: np.ndarray
    hit: np.ndarray


def render_objects(objects: list[PlacedCow], t: float, world_from_camera: np.ndarray, rays: np.ndarray,
                   light: np.ndarray, depth_scale: float, rng: np.random.Generator) -> ObjectLayer:
    """Render ``objects`` at time ``t`` from ``world_from_camera`` through the H×W×3 camera ``rays`` (z = 1)."""
    from labeling.demo import sensor
    from labeling.demo.raycast import cast

    hits = cast([part for obj in objects for part in obj.parts(t)], world_from_camera, rays)
    hit = np.isfinite(hits.depth)
    view = rays @ world_from_camera[:3, :3].T
    incidence = np.abs(np.einsum("hwc,hwc->hw", hits.normals, view)) / np.linalg.norm(view, axis=-1)
    color = sensor.expose(hits.albedo, hits.normals, hit, light, rng)
    millimetres = sensor.measure_depth(hits.depth, incidence, rng).astype(np.float64)
    depth = np.round(millimetres * depth_scale / sensor.DEPTH_SCALE).astype(np.uint16)
    return ObjectLayer(color, depth, hits.depth, hit)


def composite(scene_color: np.ndarray, scene_depth: np.ndarray, color_layer: ObjectLayer,
              depth_layer: ObjectLayer, depth_scale: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Colour, depth and mask of the frame with the objects in it: per pixel the nearer surface wins,
    the object wins where the scene has no depth. The mask holds every pixel an object took."""
    scene = scene_depth.astype(np.float64) / depth_scale
    in_front = {}
    for name, layer in (("color", color_layer), ("depth", depth_layer)):
        in_front[name] = layer.hit & ((scene_depth == 0) | (layer.true_depth < scene))
    color = scene_color.copy()
    color[in_front["color"]] = color_layer.color[in_front["color"]]
    depth = scene_depth.copy()
    depth[in_front["depth"]] = depth_layer.depth[in_front["depth"]]
    return color, depth, in_front["color"] | in_front["depth"]


def composite_run(run: Run, out: str | Path, config: CompositeConfig = CompositeConfig(),
                  frames: int | None = None, progress: Progress = silent) -> Run:
    """Write ``run`` (with depth and ground truth) with moving objects composited in as a TUM folder ``out``
    (``rgb/``, ``depth/``, ``masks/`` with 255 where an object is, the TUM lists, ``groundtruth.txt`` and
    ``objects.json``) and return the run that reads it. ``frames`` keeps only the first frames."""
    out = Path(out)
    if out.exists():
        raise InputError(out, "already exists; choose a new output folder")
    if run.groundtruth is None:
        raise InputError(run.source or run.name, "run has no ground-truth trajectory to place the objects by")
    if not run.has_depth:
        raise InputError(run.source or run.name, "run has no depth images")
    from labeling.demo.render import camera_rays

    groundtruth = read_tum(run.groundtruth)
    refs = run.frames[:frames] if frames else run.frames
    stamps = np.array([f.depth_stamp for f in refs])
    times = np.concatenate([stamps, [f.timestamp for f in refs]])
    if times.min() < groundtruth.timestamps[0] or times.max() > groundtruth.timestamps[-1]:
        raise InputError(run.groundtruth, f"covers {groundtruth.timestamps[0]:.3f}..{groundtruth.timestamps[-1]:.3f} "
                         f"but the frames span {times.min():.3f}..{times.max():.3f}")
    objects = place_objects(groundtruth, stamps, config)
    k = run.intrinsics
    rays = camera_rays(k)
    light = interpolate_pose(groundtruth, stamps[0])[:3, :3] @ LIGHT_CAMERA
    with atomic_folder(out) as staging:
        for folder in ("rgb", "depth", MASKS_FOLDER):
            (staging / folder).mkdir()
        new_refs, coverage = [], []
        for position, ref in enumerate(refs):
            progress(position, len(refs), f"compositing frame {ref.index}")
            new_refs.append(_composite_frame(run, ref, objects, groundtruth, rays, light, staging, config.seed))
            coverage.append(float(np.count_nonzero(read_mask(staging, new_refs[-1]))) / (k.width * k.height))
        progress(len(refs), len(refs), "writing lists")
        _write_lists(staging, new_refs)
        shutil.copyfile(run.groundtruth, staging / "groundtruth.txt")
        info = {"source": run.source, "name": run.name, "intrinsics": dataclasses.asdict(k),
                "depth_scale": run.depth_scale, "config": dataclasses.asdict(config), "coverage": coverage}
        write_json(staging / INFO_FILE, info, indent=1)
    return _moved_run(run, new_refs, staging, out, info)


def open_composite(folder: str | Path) -> Run:
    """The run of a folder written by :func:`composite_run`."""
    from labeling.run import Intrinsics
    from labeling.sources import tum
    from labeling.sources.common import ImportOptions

    folder = Path(folder)
    if not (folder / INFO_FILE).is_file():
        raise InputError(folder, f"is not a composited run (no {INFO_FILE})")
    info = json.loads((folder / INFO_FILE).read_text())
    intrinsics = info["intrinsics"]
    intrinsics = Intrinsics(**{**intrinsics, "distortion": tuple(intrinsics["distortion"])})
    run = tum.read(folder, ImportOptions())
    return dataclasses.replace(run, name=f"{info['name']}-objects", intrinsics=intrinsics,
                               depth_scale=info["depth_scale"], meta={**run.meta, "composited_objects": info})


def _composite_frame(run: Run, ref: FrameRef, objects: list[PlacedCow], groundtruth: Trajectory,
                     rays: np.ndarray, light: np.ndarray, folder: Path, seed: int) -> FrameRef:
    import cv2

    rng = np.random.default_rng([seed, ref.index])
    layers = [render_objects(objects, t, interpolate_pose(groundtruth, t), rays, light, run.depth_scale, rng)
              for t in (ref.timestamp, ref.depth_stamp)]
    color, depth, mask = composite(read_color(ref.color_path), read_depth(ref.depth_path), *layers,
                                   run.depth_scale)
    color_path = folder / "rgb" / ref.color_path.name
    depth_path = folder / "depth" / ref.depth_path.name
    for path, image in ((color_path, cv2.cvtColor(color, cv2.COLOR_RGB2BGR)), (depth_path, depth),
                        (folder / MASKS_FOLDER / ref.color_path.name, mask.astype(np.uint8) * 255)):
        write_image(path, image)
    return dataclasses.replace(ref, color_path=color_path, depth_path=depth_path)


def _write_lists(folder: Path, refs: list[FrameRef]) -> None:
    def stamp(t: float) -> str:
        return f"{t:.6f}"

    rgb = [f"{stamp(r.timestamp)} rgb/{r.color_path.name}" for r in refs]
    depth = [f"{stamp(r.depth_stamp)} depth/{r.depth_path.name}" for r in refs]
    write_text(folder / "rgb.txt", "# timestamp filename\n" + "\n".join(rgb) + "\n")
    write_text(folder / "depth.txt", "# timestamp filename\n" + "\n".join(depth) + "\n")
    write_text(folder / "associations.txt", "\n".join(f"{a} {b}" for a, b in zip(rgb, depth)) + "\n")


def _moved_run(run: Run, refs: list[FrameRef], staging: Path, out: Path, info: dict) -> Run:
    def move(path: Path) -> Path:
        return out / path.relative_to(staging)

    frames = [dataclasses.replace(r, index=i, color_path=move(r.color_path), depth_path=move(r.depth_path))
              for i, r in enumerate(refs)]
    meta = {**run.meta, "composited_objects": info}
    return Run(f"{run.name}-objects", run.intrinsics, run.depth_scale, frames, out / "groundtruth.txt",
               str(out), run.source_format, meta)


def read_mask(folder: Path, ref: FrameRef) -> np.ndarray:
    """The exact object mask (H×W bool) of frame ``ref`` of a composited run in ``folder``."""
    import cv2

    path = Path(folder) / MASKS_FOLDER / ref.color_path.name
    mask = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if mask is None:
        raise InputError(path, "object mask is missing or cannot be decoded")
    return mask > 0


def add_to_project(project, run: Run, class_name: str = "cow"):
    """Store the composited ``run`` in ``project`` with its exact masks as ``groundtruth`` annotations of
    ``class_name``; return the run's RunInfo."""
    from labeling import masks

    project.class_info(class_name)
    info = project.add_run(run)
    project.add_annotations((run.name, ref.index, class_name, masks.encode(mask), "groundtruth", {})
                            for ref in run.frames if (mask := read_mask(Path(run.source), ref)).any())
    return info
