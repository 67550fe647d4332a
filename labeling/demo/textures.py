"""Procedural textures for the demo scene: a seeded, periodic noise tile sampled at world coordinates."""

from __future__ import annotations

import numpy as np

TILE = 256


class NoiseTile:
    """Periodic 1/f noise (zero mean, unit std) on a TILE×TILE grid; ``cells_per_m`` sets the finest scale.

    ``cutoff`` (cycles per metre) removes the coarser structure, leaving blobs of about half that wavelength.
    """

    def __init__(self, rng: np.random.Generator, cells_per_m: float, falloff: float = 1.4, cutoff: float = 0.0):
        white = rng.standard_normal((TILE, TILE))
        fy = np.fft.fftfreq(TILE)[:, None]
        fx = np.fft.rfftfreq(TILE)[None, :]
        radius = np.hypot(fx, fy)
        radius[0, 0] = 1.0
        spectrum = np.fft.rfft2(white) / radius ** falloff
        spectrum[radius * cells_per_m < cutoff] = 0.0
        spectrum[0, 0] = 0.0
        tile = np.fft.irfft2(spectrum, s=(TILE, TILE))
        self.tile = ((tile - tile.mean()) / tile.std()).astype(np.float32)
        self.cells_per_m = cells_per_m

    def sample(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Bilinear sample at metric coordinates ``u``, ``v`` (any shape); wraps around the tile."""
        x = np.asarray(u, dtype=np.float64) * self.cells_per_m
        y = np.asarray(v, dtype=np.float64) * self.cells_per_m
        x0 = np.floor(x)
        y0 = np.floor(y)
        fx = (x - x0).astype(np.float32)
        fy = (y - y0).astype(np.float32)
        i0 = x0.astype(np.int64) % TILE
        j0 = y0.astype(np.int64) % TILE
        i1 = (i0 + 1) % TILE
        j1 = (j0 + 1) % TILE
        t = self.tile
        top = t[j0, i0] * (1 - fx) + t[j0, i1] * fx
        bottom = t[j1, i0] * (1 - fx) + t[j1, i1] * fx
        return top * (1 - fy) + bottom * fy
