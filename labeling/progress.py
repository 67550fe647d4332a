"""Progress reporting for long work, shared by the CLI bar and GUI workers.

A progress callback is ``progress(done, total, text)``. To cancel, the caller's
callback raises :class:`labeling.errors.Cancelled`; core functions let it
propagate after cleaning up, so nothing is half-written.
"""

from __future__ import annotations

from typing import Callable

Progress = Callable[[int, int, str], None]


def silent(done: int, total: int, text: str = "") -> None:
    """A progress callback that reports nothing."""
