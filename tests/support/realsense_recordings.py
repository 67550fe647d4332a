"""RealSense recordings written by the RealSense SDK itself (``software_device`` + ``recorder``), for the tests.

Each :class:`Spec` describes a recording: stream sizes and formats, depth units, the
depth-to-colour extrinsic, which frame sets lack a stream, IMU streams. :func:`write`
records it with whatever ``pyrealsense2`` is installed: the product's release writes
ROS 2 ``.db3`` at test time; ``tests/data/make_realsense_bags.py`` runs this module
under SDK 2.55 to write the committed rosbag 1 ``.bag`` files. The frames are made
by :func:`color_image` and :func:`depth_image`, so a test can compare the imported
pixels with what was written.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

FPS = 30
START_MS = 1_700_000_000_000.0  # global-time stamps, as a D435 records them
COLOR_OFFSET_MS = 2.125          # colour exposes a little after depth: each keeps its own stamp


@dataclass(frozen=True)
class Spec:
    """One recording: ``depth=None`` is colour only; ``missing`` maps frame numbers to the stream left out."""

    name: str
    frames: int
    color: tuple[int, int, str] = (640, 480, "rgb8")
    depth: tuple[int, int] | None = (640, 480)
    depth_units: float = 0.001
    color_focal: float = 615.0
    depth_focal: float = 425.0
    distortion: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    rotation_deg: float = 0.0           # about the camera's y axis, depth to colour
    translation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    missing: dict[int, str] = field(default_factory=dict)
    imu: bool = False
    one_sensor: bool = False            # colour and depth from one sensor, as on a D405


DEVICE_NAME = "Intel RealSense D435I (software device)"
SERIAL = "233522070918"

SPECS = {
    "d435_depth848_color1280": Spec("d435_depth848_color1280", 4, color=(1280, 720, "rgb8"), depth=(848, 480),
                                    color_focal=910.0, depth_focal=425.0,
                                    distortion=(0.08, -0.12, 0.0015, -0.0008, 0.02),
                                    rotation_deg=1.5, translation=(0.0148, 0.0003, -0.0004)),
    "missing_depth": Spec("missing_depth", 6, color=(424, 240, "rgb8"), depth=(480, 270), depth_units=0.0001,
                          color_focal=305.0, depth_focal=240.0, missing={2: "depth", 4: "color"}),
    "color_only": Spec("color_only", 3, color=(640, 480, "bgr8"), depth=None),
    "d405_one_sensor": Spec("d405_one_sensor", 3, color=(424, 240, "rgb8"), depth=(424, 240), depth_units=0.0001,
                            color_focal=228.0, depth_focal=215.0, one_sensor=True),
    "with_imu": Spec("with_imu", 4, color=(424, 240, "rgb8"), depth=(424, 240), color_focal=305.0,
                     depth_focal=212.0, imu=True, translation=(0.015, 0.0, 0.0)),
}


def stamp_ms(spec: Spec, n: int, stream: str) -> float:
    """The recorded timestamp (ms) of frame ``n`` of ``stream`` (``"color"`` or ``"depth"``)."""
    return START_MS + n * 1000.0 / FPS + (COLOR_OFFSET_MS if stream == "color" else 0.0)


def color_image(spec: Spec, n: int) -> np.ndarray:
    """Frame ``n``'s colour as H×W×3 RGB: tiles of 32 pixels (they compress) and a square that moves."""
    width, height, _ = spec.color
    image = _tiles(width, height).copy()
    image[..., 2] = (40 * n) % 256
    s = height // 6
    image[s:2 * s, s + n * 8:2 * s + n * 8] = (250, 20, 120)
    return image


@lru_cache(maxsize=4)
def _tiles(width: int, height: int) -> np.ndarray:
    y, x = np.mgrid[0:height, 0:width] // 32
    return np.stack([x * 255 // max(width // 32, 1), y * 255 // max(height // 32, 1), np.zeros_like(x)],
                    axis=-1).astype(np.uint8)


def depth_image(spec: Spec, n: int) -> np.ndarray:
    """Frame ``n``'s raw depth as H×W uint16 (in ``depth_units``): floor steps of 16 rows and a nearer box."""
    width, height = spec.depth
    depth = _floor(width, height, spec.depth_units).copy()
    x0, y0 = width // 2 + 4 * n - width // 8, height // 2 - height // 6
    depth[y0 + 1:y0 + 2 * (height // 6), max(x0 + 1, 0):x0 + 2 * (width // 8)] = round(1.2 / spec.depth_units)
    return depth


@lru_cache(maxsize=4)
def _floor(width: int, height: int, units: float) -> np.ndarray:
    y = np.arange(height)[:, None] // 16 * 16
    metres = np.broadcast_to(2.0 + 0.8 * (height - y) / height, (height, width))
    return np.round(metres / units).astype(np.uint16)


def extrinsic_matrix(spec: Spec) -> np.ndarray:
    """The 4×4 depth-to-colour transform of ``spec``."""
    a = math.radians(spec.rotation_deg)
    transform = np.eye(4)
    transform[:3, :3] = [[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]]
    transform[:3, 3] = spec.translation
    return transform


def write(spec: Spec, path, rate: float | None = None) -> None:
    """Record ``spec`` to ``path`` with the installed SDK's recorder (its release picks rosbag 1 or ROS 2).

    ``rate`` (frame sets per second) paces a long recording, so that the frames the recorder
    holds until its writer gets to them stay few.
    """
    import pyrealsense2 as rs

    device = rs.software_device()
    device.register_info(rs.camera_info.name, DEVICE_NAME)
    device.register_info(rs.camera_info.serial_number, SERIAL)
    streams = {}
    color_sensor = device.add_sensor("RGB Camera")
    width, height, fmt = spec.color
    streams["color"] = (color_sensor, _video(color_sensor, rs.stream.color, getattr(rs.format, fmt), width, height,
                                             3, 1, spec.color_focal, spec.distortion))
    if spec.depth is not None:
        depth_sensor = color_sensor if spec.one_sensor else device.add_sensor("Stereo Module")
        streams["depth"] = (depth_sensor, _video(depth_sensor, rs.stream.depth, rs.format.z16, *spec.depth, 2, 0,
                                                 spec.depth_focal, (0.0,) * 5))
        depth_sensor.add_read_only_option(rs.option.depth_units, spec.depth_units)
        extrinsics = rs.extrinsics()
        extrinsics.rotation = extrinsic_matrix(spec)[:3, :3].T.ravel().tolist()  # column-major, as the SDK keeps it
        extrinsics.translation = list(spec.translation)
        streams["depth"][1].register_extrinsics_to(streams["color"][1], extrinsics)
    motion = _motion(device, rs) if spec.imu else None
    recorder = rs.recorder(str(path), device)
    sink = rs.frame_queue(1)  # holds no frames back from the sensors' pools
    sensors = ([(color_sensor, [p for _, p in streams.values()])] if spec.one_sensor else
               [(sensor, [profile]) for sensor, profile in streams.values()]) + ([motion] if motion else [])
    for sensor, profiles in sensors:
        # Frames waiting in the recorder count against the sensor's pool (16 by default), and past
        # that the sensor drops new ones; 0 lifts the limit. (Flushing the recorder with pause and
        # resume instead breaks the order of the file's capture times.)
        sensor.set_option(rs.option.frames_queue_size, 0)
        sensor.open(profiles)
        sensor.start(sink)
    began = time.monotonic()
    for n in range(spec.frames):
        if rate:  # the recorder queues what its writer has not written yet: give it time
            time.sleep(max(0.0, began + n / rate - time.monotonic()))
        if motion:
            _motion_frames(rs, spec, n, *motion)
        for stream, (sensor, profile) in streams.items():
            if spec.missing.get(n) == stream:
                continue
            pixels = color_image(spec, n) if stream == "color" else depth_image(spec, n)
            if stream == "color" and spec.color[2] == "bgr8":
                pixels = np.ascontiguousarray(pixels[..., ::-1])
            frame = rs.software_video_frame()
            frame.pixels = pixels
            frame.bpp = pixels.itemsize * (3 if pixels.ndim == 3 else 1)
            frame.stride = pixels.shape[1] * frame.bpp
            frame.timestamp = stamp_ms(spec, n, stream)
            frame.domain = rs.timestamp_domain.global_time
            frame.frame_number = n
            frame.profile = profile
            if stream == "depth":
                frame.depth_units = spec.depth_units
            sensor.on_video_frame(frame)
    for sensor, _ in sensors:
        sensor.stop()
        sensor.close()
    recorder.pause()
    del recorder


def _video(sensor, kind, fmt, width, height, bpp, uid, focal, distortion):
    import pyrealsense2 as rs

    intrinsics = rs.intrinsics()
    intrinsics.width, intrinsics.height = width, height
    intrinsics.fx, intrinsics.fy = focal, focal * 1.002
    intrinsics.ppx, intrinsics.ppy = width / 2 + 3.25, height / 2 - 1.75
    intrinsics.model = rs.distortion.brown_conrady
    intrinsics.coeffs = list(distortion)
    stream = rs.video_stream()
    stream.type, stream.index, stream.uid = kind, 0, uid
    stream.width, stream.height, stream.fps, stream.bpp, stream.fmt = width, height, FPS, bpp, fmt
    stream.intrinsics = intrinsics
    return sensor.add_video_stream(stream).as_video_stream_profile()


def _motion(device, rs):
    sensor = device.add_sensor("Motion Module")
    profiles = []
    for kind, uid, fps in ((rs.stream.accel, 10, 200), (rs.stream.gyro, 11, 400)):
        intrinsics = rs.motion_device_intrinsic()
        intrinsics.data = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]]
        intrinsics.noise_variances = [0.01] * 3
        intrinsics.bias_variances = [0.001] * 3
        stream = rs.motion_stream()
        stream.type, stream.index, stream.uid, stream.fps = kind, 0, uid, fps
        stream.fmt = rs.format.motion_xyz32f
        stream.intrinsics = intrinsics
        profiles.append(sensor.add_motion_stream(stream).as_motion_stream_profile())
    return sensor, profiles


def _motion_frames(rs, spec: Spec, n: int, sensor, profiles) -> None:
    """Six accel and gyro samples between frame ``n`` and the next, as a D435i interleaves them."""
    for k in range(6):
        for profile in profiles:
            frame = rs.software_motion_frame()
            data = rs.vector()
            data.x, data.y, data.z = 0.01 * k, -9.81, 0.02 * n
            frame.data = data
            frame.timestamp = stamp_ms(spec, n, "depth") + k * 5.0 + 0.5
            frame.domain = rs.timestamp_domain.global_time
            frame.frame_number = n * 6 + k
            frame.profile = profile
            sensor.on_motion_frame(frame)
