"""Cows built from ellipsoids: body, hindquarters, neck, head, ears and four swinging legs, with a patchy coat.

A cow stands on the platform behind the curb. An eating cow faces the alley and
lowers its head under the neck rail onto the feed (``reach`` 1) or lifts it
(``reach`` 0); a walking cow moves along the alley with swinging legs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labeling.demo.raycast import Ellipsoid, rotate
from labeling.demo.textures import NoiseTile

PLATFORM_Z = 0.2
COATS = {
    "holstein": ((0.07, 0.07, 0.08), (0.90, 0.90, 0.88)),
    "fleckvieh": ((0.50, 0.30, 0.17), (0.92, 0.89, 0.83)),
}
MUZZLE = (0.42, 0.33, 0.32)
_HEAD_UP = (np.array([1.0, 0.0, 1.3]), np.array([0.6, 0.0, -0.8]))
_HEAD_DOWN = (np.array([1.5, 0.0, 0.18]), np.array([0.45, 0.0, -0.89]))


@dataclass(frozen=True)
class Cow:
    """One cow. ``x, y`` is its position at time 0 (metres), ``heading`` the direction it faces (radians)."""

    label: int
    x: float
    y: float
    heading: float
    coat: str
    patches: NoiseTile
    patch_offset: tuple[float, float]
    velocity: float = 0.0  # along its heading, m/s; 0 for an eating cow
    reach_period: float = 0.0  # s; 0 for a cow that does not eat
    phase: float = 0.0

    def origin(self, t: float) -> np.ndarray:
        forward = np.array([np.cos(self.heading), np.sin(self.heading)])
        x, y = np.array([self.x, self.y]) + forward * self.velocity * t
        return np.array([x, y, PLATFORM_Z])

    def rotation(self) -> np.ndarray:
        c, s = np.cos(self.heading), np.sin(self.heading)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def reach(self, t: float) -> float:
        """0 (head up) .. 1 (muzzle in the feed)."""
        if self.reach_period == 0.0:
            return 0.15
        return float(np.clip(0.9 + 0.5 * np.sin(2 * np.pi * t / self.reach_period + self.phase), 0.0, 1.0))

    def parts(self, t: float) -> list[Ellipsoid]:
        """The cow's ellipsoids at time ``t`` in world coordinates."""
        rotation, origin = self.rotation(), self.origin(t)
        r = self.reach(t)
        head = (1 - r) * _HEAD_UP[0] + r * _HEAD_DOWN[0]
        head = head + np.array([0.0, 0.06 * np.sin(1.7 * t + self.phase), 0.0])
        head_dir = _unit((1 - r) * _HEAD_UP[1] + r * _HEAD_DOWN[1])
        neck_start = np.array([0.6, 0.0, 1.12])
        neck_end = head - 0.16 * head_dir
        local = [
            (np.array([0.0, 0.0, 1.0]), (0.78, 0.32, 0.34), np.eye(3)),
            (np.array([-0.52, 0.0, 1.07]), (0.32, 0.30, 0.30), np.eye(3)),
            ((neck_start + neck_end) / 2, (np.linalg.norm(neck_end - neck_start) / 2 + 0.1, 0.13, 0.16),
             _frame(neck_end - neck_start)),
            (head, (0.25, 0.11, 0.12), _frame(head_dir)),
        ]
        for side in (1.0, -1.0):  # ears, sticking out sideways behind the eyes
            ear = head - 0.13 * head_dir + np.array([0.0, 0.15 * side, 0.0]) + 0.05 * _frame(head_dir)[:, 2]
            local.append((ear, (0.05, 0.09, 0.02), _frame(head_dir)))
        swing = 0.32 if self.velocity else 0.0
        gait = 2 * np.pi * 1.1 * t + self.phase
        for i, (u, v) in enumerate(((0.5, 0.19), (0.5, -0.19), (-0.52, 0.19), (-0.52, -0.19))):
            angle = swing * np.sin(gait + (np.pi if i in (1, 2) else 0.0))
            down = np.array([np.sin(angle), 0.0, -np.cos(angle)])
            local.append((np.array([u, v, 0.76]) + 0.38 * down, (0.075, 0.075, 0.41), _frame(down, up=False)))
        material = self._material(rotation, origin, head, head_dir)
        return [Ellipsoid(material, self.label, origin + rotation @ center, np.array(semi), rotation @ frame)
                for center, semi, frame in local]

    def _material(self, rotation: np.ndarray, origin: np.ndarray, head: np.ndarray, head_dir: np.ndarray):
        dark, light = (np.array(c) for c in COATS[self.coat])
        ou, ow = self.patch_offset

        def material(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
            local = rotate(points - origin, rotation.T)
            u, v, w = local[:, 0], local[:, 1], local[:, 2]
            field = self.patches.sample(u + v + ou, w + 0.8 * v - 0.5 * u + ow)
            dark_share = np.clip((field - 0.1) * 3.0, 0.0, 1.0)
            dark_share = np.where(w < 0.25, dark_share * 0.3, dark_share)  # pale lower legs
            coat = light * (1 - dark_share[:, None]) + dark * dark_share[:, None]
            from_head = local - head
            near_head = np.einsum("ij,ij->i", from_head, from_head) < 0.09
            muzzle = near_head & ((from_head * head_dir).sum(axis=1) > 0.15)
            coat[muzzle] = MUZZLE
            return coat

        return material


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _frame(axis: np.ndarray, up: bool = True) -> np.ndarray:
    """Rotation whose first column (or third, for ``up=False``) is ``axis``; for parts in the cow's u-w plane."""
    a = _unit(axis)
    side = np.array([0.0, 1.0, 0.0])
    if up:
        return np.column_stack([a, side, np.cross(a, side)])
    return np.column_stack([np.cross(side, a), side, a])
