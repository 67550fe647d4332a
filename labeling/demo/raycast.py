"""A small vectorised ray caster for analytic primitives (boxes, cylinders, ellipsoids, a height field).

Rays are given per pixel as world directions scaled so that their component
along the camera's optical axis is 1; the ray parameter ``t`` of a hit is
therefore the pinhole depth (camera z) of that hit. Every primitive knows its
world bounding box, so it is only intersected with the pixels its box projects to.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from labeling.projection import transform_points

NEAR = 0.05
FAR = 1e3  # stands in for infinite box bounds when projecting them
# material(points, normals) -> RGB albedo in [0, 1], both (M, 3)
Material = Callable[[np.ndarray, np.ndarray], np.ndarray]


def rotate(vectors: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """``vectors @ matrix.T`` for (..., 3) arrays, written out so that no multi-threaded BLAS call is made
    (which is slow for tall thin products on a busy machine)."""
    return vectors[..., 0:1] * matrix[:, 0] + vectors[..., 1:2] * matrix[:, 1] + vectors[..., 2:3] * matrix[:, 2]


@dataclass
class Primitive:
    """Base: ``label`` is the value written to the label image (0 background, 1 silage, 2+ cow instances)."""

    material: Material
    label: int = 0

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def intersect(self, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """Nearest hit ``t > NEAR`` per ray (``dirs`` is (N, 3)); ``inf`` where the ray misses."""
        raise NotImplementedError

    def normals(self, points: np.ndarray) -> np.ndarray:
        raise NotImplementedError


@dataclass
class Box(Primitive):
    """Axis-aligned box from corner ``lo`` to corner ``hi``."""

    lo: np.ndarray = field(default_factory=lambda: np.zeros(3))
    hi: np.ndarray = field(default_factory=lambda: np.ones(3))

    def bounds(self):
        return np.asarray(self.lo, float), np.asarray(self.hi, float)

    def intersect(self, origin, dirs):
        tmin, tmax = _slabs(self.lo, self.hi, origin, dirs)
        hit = (tmax >= tmin) & (tmin > NEAR)
        return np.where(hit, tmin, np.inf)

    def normals(self, points):
        lo, hi = self.bounds()
        axes = np.flatnonzero(np.isfinite(lo) | np.isfinite(hi))  # a point never lies on an infinite face
        distances = np.concatenate([np.abs(points[:, axes] - lo[axes]), np.abs(points[:, axes] - hi[axes])], axis=1)
        face = np.argmin(distances, axis=1)
        n = np.zeros_like(points)
        n[np.arange(len(points)), axes[face % len(axes)]] = np.where(face < len(axes), -1.0, 1.0)
        return n


@dataclass
class Cylinder(Primitive):
    """Open cylinder of ``radius`` along world axis ``axis`` (0=x, 2=z) through ``center``, spanning ``extent``."""

    center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    radius: float = 0.05
    axis: int = 2
    extent: tuple[float, float] = (0.0, 1.0)

    def _others(self) -> list[int]:
        return [i for i in range(3) if i != self.axis]

    def bounds(self):
        lo = np.asarray(self.center, float) - self.radius
        hi = np.asarray(self.center, float) + self.radius
        lo[self.axis], hi[self.axis] = self.extent
        return lo, hi

    def intersect(self, origin, dirs):
        a_i, b_i = self._others()
        c = np.asarray(self.center, float)
        ox, oy = origin[a_i] - c[a_i], origin[b_i] - c[b_i]
        dx, dy = dirs[:, a_i], dirs[:, b_i]
        a = dx * dx + dy * dy
        b = 2 * (ox * dx + oy * dy)
        cc = ox * ox + oy * oy - self.radius ** 2
        disc = b * b - 4 * a * cc
        with np.errstate(invalid="ignore", divide="ignore"):
            t = (-b - np.sqrt(disc)) / (2 * a)
        along = origin[self.axis] + t * dirs[:, self.axis]
        hit = (disc >= 0) & (t > NEAR) & (along >= self.extent[0]) & (along <= self.extent[1])
        return np.where(hit, t, np.inf)

    def normals(self, points):
        n = points - np.asarray(self.center, float)
        n[:, self.axis] = 0.0
        return n / np.linalg.norm(n, axis=1, keepdims=True)


@dataclass
class Ellipsoid(Primitive):
    """Ellipsoid with semi-axes ``semi`` along the columns of rotation ``rotation``, centred at ``center``."""

    center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    semi: np.ndarray = field(default_factory=lambda: np.ones(3))
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    def bounds(self):
        half = np.sqrt(((self.rotation * self.semi) ** 2).sum(axis=1))
        return self.center - half, self.center + half

    def intersect(self, origin, dirs):
        to_unit = (self.rotation / self.semi).T  # S^-1 R^T
        o = to_unit @ (origin - self.center)
        d = rotate(dirs, to_unit)
        a = np.einsum("ij,ij->i", d, d)
        b = 2 * (d * o).sum(axis=1)
        c = o @ o - 1.0
        disc = b * b - 4 * a * c
        with np.errstate(invalid="ignore"):
            t = (-b - np.sqrt(disc)) / (2 * a)
        return np.where((disc >= 0) & (t > NEAR), t, np.inf)

    def normals(self, points):
        local = rotate(points - self.center, self.rotation.T)
        n = rotate(local / self.semi ** 2, self.rotation)
        return n / np.linalg.norm(n, axis=1, keepdims=True)


@dataclass
class HeightField(Primitive):
    """Surface ``z = height(x, y)`` in the box ``lo``..``hi`` (0 outside), found by ray marching and regula falsi.

    ``envelope(origin, dirs) -> (t_enter, t_exit)``, when given, bounds the stretch of each ray that can be
    under the surface more tightly than the box, so the march samples it more densely.
    """

    height: Callable[[np.ndarray, np.ndarray], np.ndarray] = lambda x, y: np.zeros_like(x)
    lo: np.ndarray = field(default_factory=lambda: np.zeros(3))
    hi: np.ndarray = field(default_factory=lambda: np.ones(3))
    envelope: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None
    steps: int = 10
    refine: int = 4

    def bounds(self):
        return np.asarray(self.lo, float), np.asarray(self.hi, float)

    def intersect(self, origin, dirs):
        t_in, t_out = _slabs(self.lo, self.hi, origin, dirs)
        t_in = np.maximum(t_in, NEAR)
        if self.envelope is not None:
            t_enter, t_exit = self.envelope(origin, dirs)
            t_in, t_out = np.maximum(t_in, t_enter), np.minimum(t_out, t_exit)
        result = np.full(len(dirs), np.inf)
        rays = np.flatnonzero(t_out > t_in)
        if rays.size == 0:
            return result
        d = dirs[rays]
        ts = t_in[rays, None] + (t_out[rays] - t_in[rays])[:, None] * np.linspace(0.0, 1.0, self.steps + 1)
        gap = self._gap(origin, d, ts)  # > 0 above the surface
        first = np.argmax(gap <= 0, axis=1)
        rows = np.arange(len(rays))
        found = (gap[rows, first] <= 0) & (first > 0)
        rays, d, rows, first = rays[found], d[found], rows[found], first[found]
        a, b = ts[rows, first - 1], ts[rows, first]
        fa, fb = gap[rows, first - 1], gap[rows, first]
        for _ in range(self.refine):  # regula falsi on the bracketing samples
            c = a - fa * (b - a) / (fb - fa)
            fc = self._gap(origin, d, c[:, None])[:, 0]
            above = fc > 0
            a, fa = np.where(above, c, a), np.where(above, fc, fa)
            b, fb = np.where(above, b, c), np.where(above, fb, fc)
        result[rays] = np.where(fa < -fb, a, b)
        return result

    def _gap(self, origin: np.ndarray, dirs: np.ndarray, ts: np.ndarray) -> np.ndarray:
        """Height of the ray points ``origin + ts * dirs`` (ts is (N, K)) above the surface."""
        x = origin[0] + ts * dirs[:, 0:1]
        y = origin[1] + ts * dirs[:, 1:2]
        return origin[2] + ts * dirs[:, 2:3] - self.height(x, y)

    def normals(self, points):
        eps = 1e-3
        x, y = points[:, 0], points[:, 1]
        gx = (self.height(x + eps, y) - self.height(x - eps, y)) / (2 * eps)
        gy = (self.height(x, y + eps) - self.height(x, y - eps)) / (2 * eps)
        n = np.stack([-gx, -gy, np.ones_like(gx)], axis=1)
        return n / np.linalg.norm(n, axis=1, keepdims=True)


def _slabs(lo, hi, origin, dirs) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit ``t`` of each ray through the axis-aligned box ``lo``..``hi`` (entry > exit: a miss)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    axes = np.flatnonzero(np.isfinite(lo) | np.isfinite(hi))  # unbounded axes never limit a ray
    d = dirs[:, axes]
    inv = 1.0 / np.where(d == 0.0, 1e-12, d)
    t1 = (lo[axes] - origin[axes]) * inv
    t2 = (hi[axes] - origin[axes]) * inv
    near, far = np.minimum(t1, t2), np.maximum(t1, t2)
    return near.max(axis=1), far.min(axis=1)


@dataclass
class Hits:
    """Per-pixel result of a cast: depth (camera z, inf = no hit), world ray, point, normal, albedo, label."""

    depth: np.ndarray
    rays: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    albedo: np.ndarray
    labels: np.ndarray


def cast(primitives: list[Primitive], world_from_camera: np.ndarray, rays_camera: np.ndarray) -> Hits:
    """Cast the H×W×3 camera rays (z = 1) from the camera pose into ``primitives``; nearest hit wins."""
    h, w, _ = rays_camera.shape
    rotation, origin = world_from_camera[:3, :3], world_from_camera[:3, 3]
    dirs = rotate(rays_camera, rotation)
    depth = np.full((h, w), np.inf)
    owner = np.full((h, w), -1, dtype=np.int32)
    camera_from_world = np.linalg.inv(world_from_camera)
    windows = {}
    for index, primitive in enumerate(primitives):
        window = _screen_window(primitive.bounds(), camera_from_world, rays_camera)
        if window is None:
            continue
        windows[index] = rows, cols = window
        sub_dirs = dirs[rows, cols]
        t = primitive.intersect(origin, sub_dirs.reshape(-1, 3)).reshape(sub_dirs.shape[:2])
        closer = t < depth[rows, cols]
        depth[rows, cols][closer] = t[closer]
        owner[rows, cols][closer] = index
    points = origin + depth[..., None] * dirs
    normals = np.zeros((h, w, 3))
    albedo = np.zeros((h, w, 3))
    labels = np.zeros((h, w), dtype=np.uint16)
    for index, (rows, cols) in windows.items():
        where = owner[rows, cols] == index
        if not where.any():
            continue
        primitive = primitives[index]
        p = points[rows, cols][where]
        n = primitive.normals(p)
        normals[rows, cols][where] = n
        albedo[rows, cols][where] = primitive.material(p, n)
        labels[rows, cols][where] = primitive.label
    return Hits(depth, dirs, points, normals, albedo, labels)


def _screen_window(bounds, camera_from_world, rays_camera) -> tuple[slice, slice] | None:
    """Pixel rows/cols the box ``bounds`` can cover, or None when it is entirely behind the camera or off-image."""
    lo, hi = np.maximum(bounds[0], -FAR), np.minimum(bounds[1], FAR)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    cam = transform_points(camera_from_world, corners)
    h, w, _ = rays_camera.shape
    if np.all(cam[:, 2] <= NEAR):
        return None
    if np.any(cam[:, 2] <= NEAR):
        return slice(0, h), slice(0, w)
    # rays_camera[v, u] = ((u - cx) / fx, (v - cy) / fy, 1): invert that affine map
    x0, y0 = rays_camera[0, 0, 0], rays_camera[0, 0, 1]
    sx = rays_camera[0, 1, 0] - x0
    sy = rays_camera[1, 0, 1] - y0
    u = (cam[:, 0] / cam[:, 2] - x0) / sx
    v = (cam[:, 1] / cam[:, 2] - y0) / sy
    u0, u1 = max(int(np.floor(u.min())), 0), min(int(np.ceil(u.max())) + 1, w)
    v0, v1 = max(int(np.floor(v.min())), 0), min(int(np.ceil(v.max())) + 1, h)
    if u0 >= u1 or v0 >= v1:
        return None
    return slice(v0, v1), slice(u0, u1)
