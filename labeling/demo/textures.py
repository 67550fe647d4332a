"""Procedural textures for the demo scene: a seeded, periodic noise tile sampled at world coordinates."""

from __future__ import annotations

import numpy as np

TILE = 256  # a power of two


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
        self._flat = self.tile.ravel()
        self.cells_per_m = cells_per_m

    def sample(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Bilinear sample at metric coordinates ``u``, ``v`` (any shape); wraps around the tile."""
        x = np.asarray(u, dtype=np.float64) * self.cells_per_m
        y = np.asarray(v, dtype=np.float64) * self.cells_per_m
        x0 = np.floor(x)
        y0 = np.floor(y)
        fx = (x - x0).astype(np.float32)
        fy = (y - y0).astype(np.float32)
        mask = TILE - 1  # TILE is a power of two: & wraps negative indices too
        i0 = x0.astype(np.intp) & mask
        i1 = (i0 + 1) & mask
        row0 = (y0.astype(np.intp) & mask) * TILE
        row1 = (row0 + TILE) & (TILE * TILE - 1)
        t = self._flat
        top = t[row0 + i0] * (1 - fx) + t[row0 + i1] * fx
        bottom = t[row1 + i0] * (1 - fx) + t[row1 + i1] * fx
        return top * (1 - fy) + bottom * fy
