"""How fast frames are embedded and how long the rest will take: the text the CLI and the app show."""

from __future__ import annotations

import time


class Throughput:
    """Counts frames computed (cached ones do not count) against the time spent on them."""

    def __init__(self, clock=time.monotonic):
        self._clock = clock
        self.frames = 0
        self.seconds = 0.0
        self._started: float | None = None

    def start(self) -> None:
        """A frame's computation begins."""
        self._started = self._clock()

    def done(self) -> None:
        """The frame begun with ``start`` is computed."""
        if self._started is not None:
            self.seconds += self._clock() - self._started
            self.frames += 1
            self._started = None

    @property
    def per_minute(self) -> float | None:
        return 60.0 * self.frames / self.seconds if self.frames and self.seconds > 0 else None

    def describe(self, remaining: int) -> str:
        """E.g. "3.1 frames/min, about 12 min left" ("" until a frame is computed)."""
        rate = self.per_minute
        if rate is None:
            return ""
        if remaining <= 0:
            return f"{rate:.1f} frames/min"
        minutes = remaining / rate
        left = f"{minutes:.0f} min" if minutes >= 1.5 else f"{minutes * 60:.0f} s"
        return f"{rate:.1f} frames/min, about {left} left"
