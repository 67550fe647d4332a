"""Where ``barnlab batch`` runs its tasks: a local process pool (the default, no server) or a Ray cluster.

Both engines run :func:`run_task` on a worker and give the caller the same
three things: ``submit`` (a handle per task), ``wait`` (the finished handles and
the progress events sent meanwhile) and ``cancel``. A worker reports progress
and learns of a cancel through a channel (a multiprocessing queue and event on
the pool, a small actor on Ray); a cancelled task raises
:class:`labeling.errors.Cancelled` at its next progress report, so the single-run
code's atomic writes clean up and no half-written cache entry is left.
"""

from __future__ import annotations

import concurrent.futures as futures
import multiprocessing
import signal
import time
from dataclasses import dataclass

from labeling.errors import BarnlabError, Cancelled
from reconstruction.batch_tasks import BatchTask, execute

REPORT_INTERVAL = 0.25  # s between a worker's progress events (the last one always goes)


@dataclass(frozen=True)
class Outcome:
    """What one task did: ``summary`` when it worked, else ``error`` (one line); ``seconds`` of wall time."""

    task: BatchTask
    summary: str | None
    error: str | None
    seconds: float

    @property
    def ok(self) -> bool:
        return self.error is None


def run_task(task: BatchTask, channel) -> Outcome:
    """Execute ``task`` on a worker, sending ``(run, done, total, text)`` events to ``channel``."""
    start, last = time.monotonic(), [0.0]

    def progress(done: int, total: int, text: str = "") -> None:
        now = time.monotonic()
        if now - last[0] < REPORT_INTERVAL and done < total:
            return
        last[0] = now
        if channel.cancelled():
            raise Cancelled(f"{task.kind} {task.run}")
        channel.put((task.run, done, total, text))

    try:
        return Outcome(task, execute(task, progress), None, time.monotonic() - start)
    except Cancelled as exc:
        return Outcome(task, None, str(exc), time.monotonic() - start)
    except BarnlabError as exc:
        return Outcome(task, None, str(exc), time.monotonic() - start)
    except Exception as exc:  # a bug or a library failure in one run must not stop the others
        return Outcome(task, None, f"{type(exc).__name__}: {exc}", time.monotonic() - start)


class _QueueChannel:
    """The pool's channel on the worker side: a queue for events, an event for cancel."""

    def __init__(self, queue, cancel):
        self.queue, self.cancel = queue, cancel

    def put(self, event) -> None:
        self.queue.put(event)

    def cancelled(self) -> bool:
        return self.cancel.is_set()


_worker_channel: _QueueChannel | None = None


def _init_worker(queue, cancel) -> None:
    """Pool workers ignore Ctrl+C: the caller cancels them through the channel, so they clean up first."""
    global _worker_channel
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _worker_channel = _QueueChannel(queue, cancel)


def _pool_task(task: BatchTask) -> Outcome:
    return run_task(task, _worker_channel)


class ProcessPoolEngine:
    """Tasks on local worker processes (spawned, so no Open3D or Qt state is forked)."""

    name = "process pool"

    def __init__(self, workers: int | None = None):
        context = multiprocessing.get_context("spawn")
        self._queue, self._cancel = context.Queue(), context.Event()
        self.workers = workers or max(1, min(4, multiprocessing.cpu_count()))
        self._pool = futures.ProcessPoolExecutor(self.workers, context, _init_worker, (self._queue, self._cancel))

    def submit(self, task: BatchTask):
        return self._pool.submit(_pool_task, task)

    def wait(self, handles: list, timeout: float) -> tuple[list, list]:
        done, _ = futures.wait(handles, timeout, return_when=futures.FIRST_COMPLETED)
        return list(done), self._drain()

    def outcome(self, handle) -> Outcome:
        return handle.result()

    def cancel(self) -> None:
        self._cancel.set()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._queue.close()

    def _drain(self) -> list:
        events = []
        while True:
            try:
                events.append(self._queue.get_nowait())
            except Exception:  # queue.Empty
                return events


class RayEngine:
    """Tasks on a Ray cluster: ``address`` None starts a local one (``ray.init()``), else joins that cluster.

    A task that runs on CUDA asks Ray for one GPU. Every node must have barnlab
    installed and see the project folder at the same path.
    """

    name = "ray"

    def __init__(self, address: str | None = None):
        try:
            import ray
        except ImportError:
            raise BarnlabError("the ray engine needs Ray: install barnlab's cluster extra "
                               "(pip install 'barnlab[cluster]')") from None
        self._ray = ray
        self._started = not ray.is_initialized()
        if self._started:
            try:
                ray.init(address=address, log_to_driver=False, configure_logging=False)
            except (ConnectionError, ValueError, RuntimeError) as exc:
                raise BarnlabError(f"cannot reach the Ray cluster at {address or 'a new local cluster'}: {exc}") \
                    from None
        self._channel = ray.remote(num_cpus=0)(_RayChannel).remote()
        self._remote = ray.remote(max_retries=0)(run_task)

    def submit(self, task: BatchTask):
        return self._remote.options(num_cpus=1, num_gpus=1 if task.needs_gpu() else 0).remote(
            task, _RayWorkerChannel(self._channel))

    def wait(self, handles: list, timeout: float) -> tuple[list, list]:
        done, _ = self._ray.wait(handles, num_returns=1, timeout=timeout)
        return done, self._ray.get(self._channel.drain.remote())

    def outcome(self, handle) -> Outcome:
        return self._ray.get(handle)

    def cancel(self) -> None:
        self._ray.get(self._channel.set_cancelled.remote())

    def close(self) -> None:
        self._ray.kill(self._channel)
        if self._started:
            self._ray.shutdown()


class _RayChannel:
    """A Ray actor: workers put progress events and ask whether to stop; the caller drains and cancels."""

    def __init__(self):
        self._events, self._cancelled = [], False

    def put(self, event) -> None:
        self._events.append(event)

    def drain(self) -> list:
        events, self._events = self._events, []
        return events

    def cancelled(self) -> bool:
        return self._cancelled

    def set_cancelled(self) -> None:
        self._cancelled = True


class _RayWorkerChannel:
    """Worker side of :class:`_RayChannel`, through the actor's handle (events are sent without waiting)."""

    def __init__(self, actor):
        self.actor = actor

    def put(self, event) -> None:
        self.actor.put.remote(event)

    def cancelled(self) -> bool:
        import ray

        return ray.get(self.actor.cancelled.remote())
