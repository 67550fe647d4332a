"""The synthetic barn: feed-alley floor, curb, neck rail, silage windrow, cows, and the robot camera's path.

World frame: x along the alley (the robot drives towards +x), y across it
towards the cows, z up; alley floor z = 0; the curb's front face is y = 0.
Everything is a deterministic function of the seed and the time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labeling.demo.cows import PLATFORM_Z, Cow
from labeling.demo.raycast import Box, Cylinder, HeightField, Primitive
from labeling.demo.textures import NoiseTile
from labeling.demo.windrow import Windrow
from labeling.errors import BarnlabError

FPS = 15.0
FRAME_COUNT = 120
LABEL_STRIDE = 6
SPEED = 0.45  # m/s, the feed-pushing robot's speed
CURB_DEPTH, CURB_HEIGHT = 0.2, 0.5
RAIL_Y, RAIL_Z, RAIL_RADIUS = 0.12, 1.2, 0.03
POST_SPACING, POST_RADIUS = 2.4, 0.045
BACK_WALL_Y = 7.0
SILAGE, FIRST_COW = 1, 2  # label values; 0 is background
CAMERA_Y, CAMERA_Z, CAMERA_PITCH_DEG = -2.6, 1.1, 12.0
LIGHT = np.array([0.25, -0.55, 1.0]) / np.linalg.norm([0.25, -0.55, 1.0])
SEGMENT = SPEED * (FRAME_COUNT - 1) / FPS  # the bundled run's travel: a longer alley repeats its herd per segment
VIEW_REACH = 10.0  # m along the alley: cows farther from the camera are left out of a frame


def frames_for_length(metres: float) -> int:
    """Frames of a run that drives ``metres`` of alley at the robot's speed."""
    if not metres > 0:
        raise BarnlabError(f"the demo alley must be longer than 0 m, not {metres}")
    return int(round(metres / SPEED * FPS)) + 1


@dataclass(frozen=True)
class DemoScene:
    seed: int
    windrow: Windrow
    cows: tuple[Cow, ...]
    static: tuple[Primitive, ...]
    wobble: np.ndarray  # (6, 2) amplitude/phase rows for roll, pitch, yaw, y, z, speed
    frame_count: int = FRAME_COUNT

    @classmethod
    def build(cls, seed: int, frame_count: int = FRAME_COUNT) -> "DemoScene":
        """The scene of ``seed`` for a run of ``frame_count`` frames (the alley is as long as the robot drives).

        The bundled length gives the bundled scene; a longer alley has a windrow with as many lumps per metre
        and, beside the bundled herd, two eating cows and one walking cow per further stretch of that length.
        """
        rng = np.random.default_rng(seed)
        travel = SPEED * (frame_count - 1) / FPS
        segments = max(1, round(travel / SEGMENT))
        windrow = Windrow.random(rng, x0=-1.1 + rng.uniform(-0.1, 0.1), length=travel + 2.1, stretches=segments)
        concrete = NoiseTile(rng, cells_per_m=60.0, falloff=1.1)
        stains = NoiseTile(rng, cells_per_m=6.0, falloff=1.6)
        fibres = NoiseTile(rng, cells_per_m=140.0, falloff=0.7)
        patches = NoiseTile(rng, cells_per_m=40.0, falloff=2.5, cutoff=1.2)
        static = [
            Box(_concrete(concrete, stains, (0.56, 0.55, 0.52), 0.10), lo=np.array([-np.inf, -8.0, -0.2]),
                hi=np.array([np.inf, 0.0, 0.0])),
            Box(_concrete(concrete, stains, (0.70, 0.69, 0.66), 0.06), lo=np.array([-np.inf, 0.0, -0.2]),
                hi=np.array([np.inf, CURB_DEPTH, CURB_HEIGHT])),
            Box(_concrete(concrete, stains, (0.33, 0.31, 0.28), 0.12), lo=np.array([-np.inf, CURB_DEPTH, -0.2]),
                hi=np.array([np.inf, BACK_WALL_Y, PLATFORM_Z])),
            Box(_concrete(concrete, stains, (0.52, 0.50, 0.47), 0.08), lo=np.array([-np.inf, BACK_WALL_Y, -0.2]),
                hi=np.array([np.inf, BACK_WALL_Y + 0.3, 4.0])),
            HeightField(_silage(fibres, stains), SILAGE, windrow.height,
                        lo=np.array([windrow.x0, windrow.y_front, 0.0]),
                        hi=np.array([windrow.x1, 0.0, windrow.max_height() + 1e-3]), envelope=windrow.envelope),
            Cylinder(_steel(), center=np.array([0.0, RAIL_Y, RAIL_Z]), radius=RAIL_RADIUS, axis=0,
                     extent=(-np.inf, np.inf)),
        ]
        first_post = rng.uniform(-1.0, 1.0)
        for k in range(-3, int(travel / POST_SPACING) + 4):
            static.append(Cylinder(_steel(), center=np.array([first_post + k * POST_SPACING, RAIL_Y, 0.0]),
                                   radius=POST_RADIUS, axis=2,
                                   extent=(CURB_HEIGHT, RAIL_Z + 0.08)))
        cows = _herd(rng, patches, travel)
        wobble = np.column_stack([rng.uniform(0.5, 1.0, 6), rng.uniform(0, 2 * np.pi, 6)])
        for segment in range(1, segments):
            cows += _stretch_herd(np.random.default_rng([seed, segment]), patches, segment, FIRST_COW + len(cows))
        return cls(seed, windrow, tuple(cows), tuple(static), wobble, frame_count)

    def times(self) -> np.ndarray:
        """Seconds since the start of the run, one per frame."""
        return np.arange(self.frame_count) / FPS

    def world_from_camera(self, t: float) -> np.ndarray:
        """4×4 pose of the camera (x right, y down, z forward) at time ``t``: driving along +x with wobble."""
        a, p = self.wobble[:, 0], self.wobble[:, 1]
        roll = np.radians(0.5 * a[0] * np.sin(2 * np.pi * 1.3 * t + p[0]))
        pitch = np.radians(CAMERA_PITCH_DEG + 0.4 * a[1] * np.sin(2 * np.pi * 0.9 * t + p[1]))
        yaw = np.radians(0.6 * a[2] * np.sin(2 * np.pi * 0.4 * t + p[2]))
        x = SPEED * t + 0.02 * a[5] * np.sin(2 * np.pi * 0.3 * t + p[5])
        y = CAMERA_Y + 0.01 * a[3] * np.sin(2 * np.pi * 0.25 * t + p[3])
        z = CAMERA_Z + 0.004 * a[4] * np.sin(2 * np.pi * 2.1 * t + p[4])
        # level camera looking along +y: x_c = +x, y_c = -z, z_c = +y; then pitch down, roll, yaw
        level = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
        pose = np.eye(4)
        pose[:3, :3] = _rot_z(yaw) @ level @ _rot_x(-pitch) @ _rot_z(roll)
        pose[:3, 3] = (x, y, z)
        return pose

    def primitives(self, t: float) -> list[Primitive]:
        """Everything the camera can see at time ``t`` (cows within VIEW_REACH of it along the alley)."""
        return [*self.static, *(part for cow in self.cows_near(t) for part in cow.parts(t))]

    def cows_near(self, t: float) -> list[Cow]:
        x = self.world_from_camera(t)[0, 3]
        return [cow for cow in self.cows if abs(cow.origin(t)[0] - x) < VIEW_REACH]

    def shadowing(self, points: np.ndarray, t: float) -> np.ndarray:
        """Light factor (0.55..1) per world point (..., 3): the soft shadow each cow casts on the platform."""
        factor = np.ones(points.shape[:-1])
        on_platform = np.abs(points[..., 2] - PLATFORM_Z) < 0.02
        for cow in self.cows_near(t):
            origin, (c, s) = cow.origin(t), (np.cos(cow.heading), np.sin(cow.heading))
            dx, dy = points[..., 0] - origin[0], points[..., 1] - origin[1]
            along, across = (c * dx + s * dy) / 0.95, (c * dy - s * dx) / 0.45
            factor *= 1 - 0.45 * on_platform * np.exp(-(along * along + across * across) ** 2)
        return factor


def _herd(rng: np.random.Generator, patches: NoiseTile, travel: float) -> list[Cow]:
    """Two cows eating at the start, one walking against the robot's direction, one eating at the far end.

    The stretch in between is empty, so some frames show no cow at all.
    """
    def offset():
        return tuple(rng.uniform(0, 20, 2))

    eat_y = 1.05
    specs = [
        dict(x=-1.05 + rng.uniform(-0.1, 0.1), y=eat_y, heading=-np.pi / 2, coat="holstein", reach_period=5.0),
        dict(x=-0.35 + rng.uniform(-0.1, 0.1), y=eat_y + 0.05, heading=-np.pi / 2, coat="fleckvieh",
             reach_period=6.5),
        dict(x=3.4 + rng.uniform(-0.2, 0.2), y=1.9, heading=np.pi, coat="holstein", velocity=0.9),
        dict(x=travel + 2.2 + rng.uniform(-0.1, 0.1), y=eat_y, heading=-np.pi / 2, coat="fleckvieh",
             reach_period=4.0),
    ]
    return [Cow(FIRST_COW + i, patches=patches, patch_offset=offset(), phase=rng.uniform(0, 2 * np.pi), **spec)
            for i, spec in enumerate(specs)]


def _stretch_herd(rng: np.random.Generator, patches: NoiseTile, segment: int, first_label: int) -> list[Cow]:
    """The herd of stretch ``segment`` of a long alley: two cows eating, one walking against the robot's
    direction that passes the camera within the stretch (it starts three times as far out, walking at twice the
    robot's speed)."""
    x = segment * SEGMENT
    specs = [
        dict(x=x - 1.05 + rng.uniform(-0.3, 0.3), y=1.05, heading=-np.pi / 2, coat="holstein", reach_period=5.0),
        dict(x=x - 0.35 + rng.uniform(-0.3, 0.3), y=1.1, heading=-np.pi / 2, coat="fleckvieh", reach_period=6.5),
        dict(x=3 * (x + 1.13) + rng.uniform(-0.2, 0.2), y=1.9, heading=np.pi, coat="holstein", velocity=0.9),
    ]
    return [Cow(first_label + i, patches=patches, patch_offset=tuple(rng.uniform(0, 20, 2)),
                phase=rng.uniform(0, 2 * np.pi), **spec) for i, spec in enumerate(specs)]


def _concrete(grain: NoiseTile, stains: NoiseTile, base, contrast: float):
    base = np.array(base)

    def material(points, normals):
        u = points[:, 0]
        v = points[:, 1] + points[:, 2]
        shade = 1 + contrast * grain.sample(u, v) + 1.5 * contrast * stains.sample(u, v)
        return base * np.clip(shade, 0.3, 1.6)[:, None]

    return material


def _silage(fibres: NoiseTile, lumps: NoiseTile):
    green, brown = np.array([0.47, 0.42, 0.20]), np.array([0.36, 0.27, 0.13])

    def material(points, normals):
        u, v = points[:, 0] + 0.3 * points[:, 2], points[:, 1] + 0.8 * points[:, 2]
        mix = np.clip(0.5 + 0.35 * lumps.sample(u * 3, v * 3), 0, 1)[:, None]
        shade = np.clip(1 + 0.28 * fibres.sample(u, 2.5 * v) + 0.12 * fibres.sample(3 * v, u), 0.4, 1.6)[:, None]
        return (green * mix + brown * (1 - mix)) * shade

    return material


def _steel():
    def material(points, normals):
        return np.full((len(points), 3), 0.72) * (0.8 + 0.2 * normals[:, 2:3] ** 2)

    return material


def _rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
