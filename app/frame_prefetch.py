"""Decoded frames of the open run: a small LRU cache, and the current frame's neighbours decoded in the background."""

from __future__ import annotations

import threading
from collections import OrderedDict

from PySide6.QtCore import QObject

from app.workers import Task, TaskRunner
from labeling.run import Frame, Run

DECODE_AROUND = (-1, 1, 2, 3)  # frames, relative to the current one, decoded in the background for A / D
FRAME_CACHE = 8  # decoded frames kept (least recently used dropped)


class FramePrefetcher(QObject):
    def __init__(self, parent: QObject | None = None):
        super().__init__(parent)
        self.runner = TaskRunner(1, self)
        self.run: Run | None = None  # frames of another run are not kept
        self._frames: OrderedDict[tuple[str, int], Frame] = OrderedDict()  # (run, frame) -> decoded frame
        self._lock = threading.Lock()

    def open(self, run: Run | None) -> None:
        """Forget the decoded frames: ``run`` is the run shown from now on."""
        with self._lock:
            self.run = run
            self._frames.clear()

    def get(self, run: Run, index: int) -> Frame:
        """Frame ``index`` of ``run``: prefetched if it was, else decoded now (on the calling thread)."""
        key = (run.name, index)
        with self._lock:
            frame = self._frames.get(key)
            if frame is not None:
                self._frames.move_to_end(key)
                return frame
        frame = run.load(index)
        with self._lock:
            if run is self.run:  # a frame of a run closed meanwhile is not kept
                self._frames[key] = frame
                while len(self._frames) > FRAME_CACHE:
                    self._frames.popitem(last=False)
        return frame

    def around(self, order: list[int], index: int | None) -> None:
        """Decode the neighbours of frame ``index`` in ``order`` in the background, so A / D show them at once."""
        self.runner.clear_queued()
        run = self.run
        if run is None or index not in order:
            return
        position = order.index(index)
        for offset in DECODE_AROUND:
            if 0 <= position + offset < len(order):
                neighbour = order[position + offset]
                with self._lock:
                    if (run.name, neighbour) in self._frames:
                        continue
                # a frame that fails to decode is reported when it is shown
                self.runner.start(Task(lambda _progress, i=neighbour: self.get(run, i), f"decoding frame {neighbour}"))

    def shutdown(self) -> None:
        self.runner.shutdown()
