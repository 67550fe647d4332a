"""The silage windrow: a height field with an exactly integrable shape.

World frame of the demo: x along the alley, y across it towards the cows, z up,
alley floor at z = 0, front face of the curb at y = 0. The windrow lies on the
floor against the curb: its height is ``H(x) * P(y)`` with a parabolic cross
section ``P(y) = 1 - ((y - center) / half_width)^2`` (cut off by the curb at
y = 0) and a sine series along the alley ``H(x) = h0 * sum_k c_k sin(k pi s)``,
``s = (x - x0) / length``, which is zero at both ends of the windrow.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BUMP_TERMS = 30  # the sine series' length: terms beyond 5 are lumps down to ~0.4 m along the alley


@dataclass(frozen=True)
class Windrow:
    x0: float
    length: float
    center: float  # y of the cross-section's apex (< 0, in front of the curb)
    half_width: float
    h0: float
    coefficients: tuple[float, ...]  # c_1, c_2, ... of the sine series

    @classmethod
    def random(cls, rng: np.random.Generator, x0: float, length: float, stretches: int = 1) -> "Windrow":
        """A windrow with a flat-ish, slightly uneven top (square-wave harmonics plus seeded bumps).

        A windrow ``stretches`` times the bundled one's length has that many times the terms, so its ends
        rise and its lumps vary as they do on the bundled one.
        """
        while True:  # term k of a longer windrow has the wavelength and roughness of term k / stretches
            coefficients = [1 / k if k % 2 and k <= 5 * stretches else 0.0
                            for k in range(1, BUMP_TERMS * stretches + 1)]
            coefficients = [c + rng.uniform(-0.06, 0.06) * (5 / max(k / stretches, 5)) ** 0.5 / stretches ** 0.5
                            for k, c in enumerate(coefficients, start=1)]
            windrow = cls(x0, length, center=-0.28 + rng.uniform(-0.03, 0.03),
                          half_width=0.46 + rng.uniform(-0.03, 0.03), h0=0.27 + rng.uniform(-0.02, 0.02),
                          coefficients=tuple(coefficients))
            s = np.linspace(0.0, 1.0, 2001)[1:-1]
            if np.all(windrow.along(s) > 0):
                return windrow

    def __post_init__(self):
        # the ridge sampled every ~0.2 mm for fast rendering; a sample is within 0.1 mm of the exact height
        # (the sine series at N + 1 even samples is the imaginary part of an inverse FFT of length 2N)
        n = 32768 * -(-len(self.coefficients) // BUMP_TERMS)
        spectrum = np.zeros(2 * n, complex)
        spectrum[1:len(self.coefficients) + 1] = self.coefficients
        object.__setattr__(self, "_ridge", self.h0 * 2 * n * np.fft.ifft(spectrum).imag[:n + 1])
        object.__setattr__(self, "_max_height", float(self._ridge.max()))

    @property
    def x1(self) -> float:
        return self.x0 + self.length

    @property
    def y_front(self) -> float:
        return self.center - self.half_width

    def along(self, s: np.ndarray) -> np.ndarray:
        """Height of the ridge at normalised position ``s`` in [0, 1] (metres)."""
        k = np.arange(1, len(self.coefficients) + 1)
        return self.h0 * (np.sin(np.pi * np.multiply.outer(s, k)) @ np.asarray(self.coefficients))

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Feed height above the floor at world (x, y); 0 off the windrow and behind the curb face."""
        s = (np.asarray(x) - self.x0) / self.length
        inside = (s > 0) & (s < 1) & (y <= 0.0)
        profile = np.clip(1.0 - ((y - self.center) / self.half_width) ** 2, 0.0, None)
        ridge = self._ridge[np.rint(np.clip(s, 0.0, 1.0) * (len(self._ridge) - 1)).astype(np.intp)]
        return np.where(inside, ridge * profile, 0.0)

    def envelope(self, origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ray parameters between which each ray is inside ``z <= max_height * P(y)``, a parabolic cylinder
        that holds the whole windrow (enter > exit where the ray misses it)."""
        hb, w2 = self.max_height(), self.half_width ** 2
        oy = origin[1] - self.center
        dy, dz = dirs[:, 1], dirs[:, 2]
        a = hb * dy * dy / w2
        b = 2 * hb * oy * dy / w2 + dz
        c = hb * oy * oy / w2 + origin[2] - hb
        disc = b * b - 4 * a * c
        root = np.sqrt(np.maximum(disc, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            enter, leave = (-b - root) / (2 * a), (-b + root) / (2 * a)
        inside = (disc >= 0) & (a > 0)
        return np.where(inside, enter, np.inf), np.where(inside, leave, -np.inf)

    def max_height(self) -> float:
        return self._max_height

    def cross_section_area(self) -> float:
        """Integral of the unit-height profile P(y) over y up to the curb face (square metres)."""
        u = min(-self.center / self.half_width, 1.0)
        return self.half_width * (u - u ** 3 / 3 + 2 / 3)

    def volume(self, x_from: float | None = None, x_to: float | None = None) -> float:
        """Exact feed volume in m^3 between world ``x_from`` and ``x_to`` (default: the whole windrow):
        cross-section area times the integral of the sine series H(x)."""
        s0 = np.clip(((self.x0 if x_from is None else x_from) - self.x0) / self.length, 0.0, 1.0)
        s1 = np.clip(((self.x1 if x_to is None else x_to) - self.x0) / self.length, 0.0, 1.0)
        k = np.arange(1, len(self.coefficients) + 1)
        terms = np.asarray(self.coefficients) * (np.cos(k * np.pi * s0) - np.cos(k * np.pi * s1)) / (k * np.pi)
        return self.cross_section_area() * self.length * self.h0 * float(terms.sum())
