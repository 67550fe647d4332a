"""A text progress bar on stderr, used as a ``labeling.progress.Progress`` callback."""

from __future__ import annotations

import sys
import time


class ProgressBar:
    """Redraws at most ten times a second; prints a final line when ``done == total``."""

    unfinished: "ProgressBar | None" = None  # the bar whose line the cursor is on

    def __init__(self, label: str, stream=None, width: int = 30):
        self.label = label
        self.stream = stream or sys.stderr
        self.width = width
        self._last = 0.0
        self._start = time.monotonic()

    def __call__(self, done: int, total: int, text: str = "") -> None:
        now = time.monotonic()
        finished = total > 0 and done >= total
        if not finished and now - self._last < 0.1:
            return
        self._last = now
        fraction = done / total if total else 0.0
        filled = int(self.width * fraction)
        bar = "#" * filled + "-" * (self.width - filled)
        line = f"\r{self.label} [{bar}] {done}/{total} {now - self._start:5.1f}s {text}"[:120]
        self.stream.write(line.ljust(80))
        if finished:
            self.stream.write("\n")
        ProgressBar.unfinished = None if finished else self
        self.stream.flush()


def end_line() -> None:
    """End an unfinished progress line, so that what is printed next starts on a line of its own."""
    bar = ProgressBar.unfinished
    if bar is not None:
        ProgressBar.unfinished = None
        bar.stream.write("\n")
        bar.stream.flush()


class RunsProgress:
    """One status line for many runs at once: runs finished of the total, then each running run's frames."""

    def __init__(self, label: str, stream=None):
        self.label = label
        self.stream = stream or sys.stderr
        self.finished, self.total = 0, 0
        self.running: dict[str, tuple[int, int]] = {}
        self._last = 0.0

    def overall(self, done: int, total: int, text: str = "") -> None:
        """``labeling.progress.Progress`` over runs; a finished run leaves the line."""
        self.finished, self.total = done, total
        self.running.pop(text.split(" ")[0], None)
        self._draw(force=True)

    def run(self, run: str, done: int, total: int, text: str = "") -> None:
        """Progress of one run (``reconstruction.batch.RunProgress``)."""
        if done >= total:
            self.running.pop(run, None)
        else:
            self.running[run] = (done, total)
        self._draw()

    def end(self) -> None:
        """Finish the status line."""
        self.stream.write("\n")
        self.stream.flush()

    def _draw(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last < 0.1:
            return
        self._last = now
        runs = " ".join(f"{name} {d}/{t}" for name, (d, t) in sorted(self.running.items()))
        self.stream.write(f"\r{self.label} {self.finished}/{self.total} runs | {runs}"[:120].ljust(80))
        self.stream.flush()
