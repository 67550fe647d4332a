"""Play a RealSense SDK recording (``.bag`` rosbag 1, ``.db3`` ROS 2) through pyrealsense2, every frame.

The SDK's pipeline loses frames (2.59 drops a ``.bag``'s first frame set and
repeats ``.db3`` ones), so the recording is opened as a playback device in
non-real-time mode and its colour and depth sensors stream each recorded frame,
in order, into a bounded queue: the player waits while the queue is full, so a
slow consumer loses nothing and the recording is never held in memory. Colour
and depth frames are paired by timestamp (:class:`Pairing`), each pair is made
into one frame set and aligned to colour by ``rs.align``.
"""

from __future__ import annotations

import queue
import threading
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from labeling.errors import InputError

QUEUE_FRAMES = 8
STALL_SECONDS = 10.0
"""A player that sends no frame and does not stop for this long is reported as stuck."""


def sdk(path: Path):
    """The pyrealsense2 module, or InputError naming ``path`` when it is not installed."""
    try:
        import pyrealsense2
    except ImportError:
        raise InputError(path, "reading RealSense recordings needs pyrealsense2, which is not installed (it has "
                         "no wheel for some platforms); convert the recording to a TUM or image folder elsewhere, "
                         "or install pyrealsense2") from None
    return pyrealsense2


@dataclass(frozen=True)
class Recording:
    """What a recording says of itself: device, streams and the recorded duration in seconds."""

    device: str
    serial: str
    streams: tuple[str, ...]
    duration: float

    def describe(self) -> str:
        return (f"{self.device} #{self.serial}, {self.duration:.1f} s recorded; "
                f"streams: {', '.join(self.streams) or 'none'}")


@dataclass
class Pair:
    """A colour frame and its depth frame (``None`` when none was recorded near it)."""

    color: object
    depth: object | None


class Pairing:
    """Pairs each colour frame with the depth frame nearest in time, at most ``tolerance`` ms apart, each used once.

    Frames of each stream come in recorded order (``stamp(frame)`` in ms). A colour frame
    is settled once a depth frame after its window has come, or ``horizon`` ms of colour
    after it, or :meth:`finish`; depth frames that no colour frame takes are counted.
    """

    def __init__(self, tolerance: float, stamp=lambda frame: frame.get_timestamp(), horizon: float = 1000.0):
        self.tolerance, self.stamp, self.horizon = tolerance, stamp, horizon
        self.colors: deque = deque()
        self.depths: deque = deque()
        self.unpaired_depth = 0

    def add(self, frame, is_color: bool) -> list[Pair]:
        (self.colors if is_color else self.depths).append(frame)
        return self._settle(False)

    def finish(self) -> list[Pair]:
        return self._settle(True)

    def _settle(self, final: bool) -> list[Pair]:
        pairs = []
        while self.colors:
            t = self.stamp(self.colors[0])
            depth_after = self.depths and self.stamp(self.depths[-1]) > t + self.tolerance
            if not (final or depth_after or self.stamp(self.colors[-1]) - t > self.horizon):
                break
            pairs.append(Pair(self.colors.popleft(), self._take(t)))
        if not self.colors and not final:
            while len(self.depths) > 1 and self.stamp(self.depths[-1]) - self.stamp(self.depths[0]) > self.horizon:
                self._drop()
        if final:
            while self.depths:
                self._drop()
        return pairs

    def _take(self, t: float):
        """The depth frame nearest ``t`` within the tolerance (older ones are dropped), or None."""
        while self.depths and self.stamp(self.depths[0]) < t - self.tolerance:
            self._drop()
        near = [d for d in self.depths if abs(self.stamp(d) - t) <= self.tolerance]
        if not near:
            return None
        best = min(near, key=lambda d: abs(self.stamp(d) - t))
        while self.depths[0] is not best:
            self._drop()
        return self.depths.popleft()

    def _drop(self) -> None:
        self.depths.popleft()
        self.unpaired_depth += 1


class Playback:
    """An open recording: ``color`` and ``depth`` stream profiles (depth None if it has none), :meth:`pairs`."""

    def __init__(self, path: Path):
        self.path = path
        self.rs = rs = sdk(path)
        try:
            self.device = rs.context().load_device(str(path))
        except RuntimeError as exc:
            raise InputError(path, f"cannot be read as a RealSense recording ({exc})") from None
        self.player = self.device.as_playback()
        self.player.set_real_time(False)
        self._sensors = self.device.query_sensors()
        self.color = self._profile(rs.stream.color)
        self.depth = self._profile(rs.stream.depth)
        if self.color is None:
            raise InputError(path, "RealSense recording has no colour stream")
        self._align = rs.align(rs.stream.color)
        self._pending: list = []
        self._composed = rs.frame_queue(1, keep_frames=True)
        self._composer = rs.processing_block(
            lambda frame, source: source.frame_ready(source.allocate_composite_frame(self._pending)))
        self._composer.start(self._composed)
        self._queue: queue.Queue = queue.Queue(QUEUE_FRAMES)
        self._closing = False
        self._stopped = threading.Event()
        self._started: list = []
        self.pairing = Pairing(tolerance=500.0 / self.color[1].fps())

    def _profile(self, kind):
        """``(sensor, profile)`` of the first video stream of ``kind``, or None."""
        for sensor in self._sensors:
            for profile in sensor.get_stream_profiles():
                if profile.stream_type() == kind and profile.is_video_stream_profile():
                    return sensor, profile.as_video_stream_profile()
        return None

    def recording(self) -> Recording:
        rs = self.rs
        info = {key: self.device.get_info(key) if self.device.supports(key) else "unknown"
                for key in (rs.camera_info.name, rs.camera_info.serial_number)}
        streams = tuple(_describe(p) for s in self._sensors for p in s.get_stream_profiles())
        return Recording(info[rs.camera_info.name], info[rs.camera_info.serial_number], streams,
                         self.player.get_duration().total_seconds())

    def depth_units(self) -> float | None:
        """Metres per depth unit, from the depth sensor's ``depth_units`` option."""
        if self.depth is None:
            return None
        sensor = self.depth[0]
        if not sensor.supports(self.rs.option.depth_units):
            return None
        return float(sensor.get_option(self.rs.option.depth_units))

    def pairs(self) -> Iterator[Pair]:
        """Every colour frame in recorded order with its depth frame; the caller closes the playback after."""
        self._start()
        color_uid = self.color[1].unique_id()
        while True:
            frame = self._next()
            if frame is None:
                break
            yield from self.pairing.add(frame, frame.get_profile().unique_id() == color_uid)
        yield from self.pairing.finish()

    def _start(self) -> None:
        self.player.set_status_changed_callback(self._status)
        profiles: dict[int, list] = {}  # some cameras (D405) give colour and depth from one sensor
        for sensor, profile in [self.color] + ([self.depth] if self.depth else []):
            profiles.setdefault(id(sensor), [sensor]).append(profile)
        self.player.pause()  # so that no sensor misses frames while the next one starts
        for sensor, *wanted in profiles.values():
            sensor.open(wanted)
            sensor.start(self._feed)
            self._started.append(sensor)
        self.player.resume()

    def _status(self, status) -> None:
        if status == self.rs.playback_status.stopped:
            self._stopped.set()

    def _feed(self, frame) -> None:
        """Sensor callback on the player's threads: hold the frame and wait while the queue is full."""
        frame.keep()
        while not self._closing:
            try:
                self._queue.put(frame, timeout=0.1)
                return
            except queue.Full:
                pass

    def _next(self):
        """The next recorded frame, or None at the end of the recording."""
        waited = 0.0
        while True:
            try:
                return self._queue.get(timeout=0.05)
            except queue.Empty:
                if self._stopped.is_set() and self._queue.empty():
                    return None
                waited += 0.05
                if waited > STALL_SECONDS:
                    raise InputError(self.path, f"RealSense playback sent no frame for {STALL_SECONDS:.0f} s "
                                     "and did not end (damaged recording?)") from None

    def aligned(self, pair: Pair) -> tuple[np.ndarray, np.ndarray]:
        """``(colour, depth)`` of a pair as arrays, depth aligned to colour by ``rs.align``."""
        self._pending[:] = [pair.depth, pair.color]  # rs.align takes frame sets only: the composer makes one
        self._composer.invoke(pair.color)
        frames = self._align.process(self._composed.wait_for_frame(1000).as_frameset())
        self._pending.clear()
        return _array(frames.get_color_frame()), _array(frames.get_depth_frame())

    def close(self) -> None:
        """Stop the player (waking its threads if they wait on the queue) and release the recording."""
        self._closing = True
        for sensor in self._started:
            _drain(self._queue)
            for step in (sensor.stop, sensor.close):
                try:
                    step()
                except RuntimeError:  # the player stops its sensors itself at the end of the recording
                    pass
        self._started.clear()
        _drain(self._queue)

    def __enter__(self) -> Playback:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _array(frame) -> np.ndarray:
    return np.asanyarray(frame.get_data())


def format_name(profile) -> str:
    """A stream profile's pixel format as the SDK names it (``rgb8``, ``z16``, ...)."""
    return str(profile.format()).split(".")[-1]


def _describe(profile) -> str:
    size = ""
    if profile.is_video_stream_profile():
        video = profile.as_video_stream_profile()
        size = f" {video.width()}x{video.height()}"
    return f"{profile.stream_name().lower()}{size} {format_name(profile)} {profile.fps()} fps"


def _drain(q: queue.Queue) -> None:
    while True:
        try:
            q.get_nowait()
        except queue.Empty:
            return
