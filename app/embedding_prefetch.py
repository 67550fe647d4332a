"""Background embedding of the open run: every labeling frame, in the order the user labels, from the frame shown."""

from __future__ import annotations

import threading
from typing import Callable

from PySide6.QtCore import QObject, Signal

from app.workers import Task, TaskRunner
from labeling.errors import BarnlabError, Cancelled
from labeling.run import Frame, Run
from labeling.segmenters.cache import EmbeddingCache
from labeling.segmenters.throughput import Throughput


class EmbeddingPrefetcher(QObject):
    """One background task walks the run's labeling frames from the current one onwards (then wraps round),
    embedding each frame not cached yet; ``follow`` moves its start when the user moves.

    ``embed`` is the one way to a frame's embedding (the proposal worker uses it too): a lock per frame
    means no frame is ever computed twice.
    """

    progress = Signal(int, int, str)  # frames of the run with a cached embedding, labeling frames, rate text
    failed = Signal(object)  # an error embedding one frame (the others go on)

    def __init__(self, parent: QObject | None = None):
        super().__init__(parent)
        self.runner = TaskRunner(1, self)
        self._state = threading.Lock()  # guards the fields below, read by the worker
        self._cache: EmbeddingCache | None = None
        self._run: Run | None = None
        self._order: list[int] = []
        self._done: set[int] = set()  # embedded, or failed to embed
        self._position = 0
        self._rate = Throughput()
        self._task: Task | None = None
        self._generation = 0  # bumped by ``open``: a task of an earlier run stops after its frame
        self._locks: dict[tuple[str, int], threading.Lock] = {}

    # ----- called on the GUI thread ---------------------------------------

    def open(self, cache: EmbeddingCache | None, run: Run | None, order: list[int]) -> None:
        """Embed ``run``'s frames ``order`` (labeling order) into ``cache`` from now on.

        Earlier work stops after the frame it is embedding, without waiting for it here.
        """
        self.runner.cancel_all()
        self._task = None
        with self._state:
            self._generation += 1
            self._cache, self._run, self._order = cache, run, list(order)
            self._done = {i for i in order if cache.has(run.name, i)} if cache is not None and run else set()
            self._position, self._rate = 0, Throughput()
        self._report()

    def follow(self, index: int, decode: Callable[[Run, int], Frame]) -> None:
        """The user is on frame ``index``: embed from there on (decoding frames with ``decode``)."""
        with self._state:
            if index not in self._order or self._cache is None:
                return
            self._position = self._order.index(index)
            running = self._task is not None and not self._task.done.is_set()
            generation = self._generation
        if not running:
            self._task = Task(lambda progress: self._work(progress, decode, generation), "embedding the run")
            self._task.signals.progress.connect(self.progress)
            self._task.signals.failed.connect(self._stopped)
            self.runner.start(self._task)

    def embedded(self, run_name: str, index: int) -> None:
        """A proposal computed frame ``index``'s embedding."""
        with self._state:
            if self._run is None or self._run.name != run_name or index in self._done:
                return
            self._done.add(index)
        self._report()

    def busy(self) -> bool:
        return self.runner.busy()

    def stop(self) -> None:
        """Cancel the background work and wait for the frame being embedded."""
        self.runner.shutdown()
        self._task = None

    # ----- any thread ------------------------------------------------------

    def embed(self, cache: EmbeddingCache, run_name: str, frame: Frame):
        """The frame's embedding, from the cache or computed now."""
        with self._state:
            lock = self._locks.setdefault((run_name, frame.index), threading.Lock())
        with lock:
            return cache.get(run_name, frame)

    def _report(self) -> None:
        with self._state:
            done, total = len(self._done), len(self._order)
            text = self._rate.describe(total - done)
        self.progress.emit(done, total, text)

    def _stopped(self, exc: BaseException) -> None:
        if not isinstance(exc, Cancelled):
            self.failed.emit(exc)

    def _next(self, generation: int) -> int | None:
        with self._state:
            if generation != self._generation:
                return None
            ahead = self._order[self._position:] + self._order[:self._position]
            return next((i for i in ahead if i not in self._done), None)

    def _work(self, progress, decode: Callable[[Run, int], Frame], generation: int) -> None:
        with self._state:
            cache, run = self._cache, self._run
        while (index := self._next(generation)) is not None:
            with self._state:
                self._rate.start()
            try:
                self.embed(cache, run.name, decode(run, index))
            except BarnlabError as exc:  # e.g. an unreadable frame: report it, embed the rest
                self.failed.emit(exc)
            with self._state:
                if generation != self._generation:
                    return
                self._rate.done()
                self._done.add(index)
                done, total = len(self._done), len(self._order)
                text = self._rate.describe(total - done)
            progress(done, total, text)  # raises Cancelled when stopped
