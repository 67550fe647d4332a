"""Background work on a QThreadPool: a task runs a function with a progress callback that can cancel.

Results, progress and errors come back to the GUI thread as queued signals.
"""

from __future__ import annotations

import threading
from typing import Any, Callable

from PySide6.QtCore import QObject, QRunnable, QThreadPool, Signal

from labeling.errors import Cancelled


class TaskSignals(QObject):
    progress = Signal(int, int, str)
    finished = Signal(object)
    failed = Signal(object)  # the exception (Cancelled when cancelled)


class Task(QRunnable):
    """Runs ``function(progress)`` off the GUI thread; :meth:`cancel` makes the next progress call raise."""

    def __init__(self, function: Callable[[Callable[[int, int, str], None]], Any], what: str = "task"):
        super().__init__()
        self.setAutoDelete(False)
        self.function = function
        self.what = what
        self.signals = TaskSignals()
        self._cancel = threading.Event()
        self.done = threading.Event()

    def cancel(self) -> None:
        self._cancel.set()

    def _progress(self, done: int, total: int, text: str = "") -> None:
        if self._cancel.is_set():
            raise Cancelled(self.what)
        self.signals.progress.emit(done, total, text)

    def run(self) -> None:
        try:
            if self._cancel.is_set():
                raise Cancelled(self.what)
            result = self.function(self._progress)
        except BaseException as exc:  # noqa: BLE001 - every failure goes back to the GUI thread
            self.signals.failed.emit(exc)
        else:
            self.signals.finished.emit(result)
        finally:
            self.done.set()


class TaskRunner(QObject):
    """Owns a thread pool and the tasks on it, so the window can cancel and wait for all of them."""

    def __init__(self, threads: int = 1, parent: QObject | None = None):
        super().__init__(parent)
        self.pool = QThreadPool(self)
        self.pool.setMaxThreadCount(threads)
        self.pool.setExpiryTimeout(0)  # a fresh thread per task: Open3D (pybind11) crashes on a reused Qt thread
        self._tasks: set[Task] = set()

    def start(self, task: Task, priority: int = 0) -> Task:
        self._tasks.add(task)
        task.signals.finished.connect(lambda _result, t=task: self._tasks.discard(t))
        task.signals.failed.connect(lambda _exc, t=task: self._tasks.discard(t))
        self.pool.start(task, priority)
        return task

    def busy(self) -> bool:
        return any(not t.done.is_set() for t in self._tasks)

    def clear_queued(self) -> None:
        """Drop the tasks that have not started yet; each reports Cancelled through its ``failed`` signal."""
        for task in list(self._tasks):
            if self.pool.tryTake(task):
                self._tasks.discard(task)
                task.done.set()
                task.signals.failed.emit(Cancelled(task.what))

    def cancel_all(self) -> None:
        """Ask running tasks to stop at their next progress report and drop the queued ones."""
        for task in list(self._tasks):
            task.cancel()
        self.clear_queued()

    def shutdown(self, timeout_ms: int = 30000) -> bool:
        """Cancel queued and running tasks and wait for them; True when all stopped in time."""
        self.cancel_all()
        return self.pool.waitForDone(timeout_ms)
