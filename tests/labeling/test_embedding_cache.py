import threading

import numpy as np

from labeling.run import Frame
from labeling.segmenters.base import Embedding, Segmenter
from labeling.segmenters.cache import EmbeddingCache


class CountingSegmenter(Segmenter):
    """Test double: an 'embedding' that is the frame's mean colour, counting how often it is computed."""

    name = "counting/double"
    cache_key = "counting/double-v1"

    def __init__(self):
        self.calls = 0

    def embed(self, frame):
        self.calls += 1
        return Embedding(self.name, frame.color.shape[:2], {"mean": frame.color.mean(axis=(0, 1))})

    def propose(self, embedding, prompts, previous=None):
        raise NotImplementedError


def _frame(index, value):
    return Frame(index, float(index), np.full((6, 9, 3), value, np.uint8), None)


def test_memory_hit_disk_hit_and_miss(tmp_path):
    segmenter = CountingSegmenter()
    cache = EmbeddingCache(tmp_path, segmenter, memory_items=2)
    assert not cache.has("run a", 0)
    first = cache.get("run a", _frame(0, 10))
    assert segmenter.calls == 1 and cache.has("run a", 0)
    assert cache.get("run a", _frame(0, 10)) is first
    path = cache.path("run a", 0)
    assert path.is_file() and path.parent.parent.name == "counting_double-v1"
    assert not list(path.parent.glob("*.tmp"))
    cache.get("run a", _frame(1, 20))
    cache.get("run a", _frame(2, 30))  # evicts frame 0 from memory
    again = cache.get("run a", _frame(0, 10))
    assert segmenter.calls == 3 and again is not first
    assert again.image_size == (6, 9) and np.allclose(again.arrays["mean"], 10)


def test_disk_persists_across_caches_and_corrupt_files_are_recomputed(tmp_path):
    EmbeddingCache(tmp_path, CountingSegmenter()).get("r", _frame(5, 7))
    fresh = CountingSegmenter()
    cache = EmbeddingCache(tmp_path, fresh)
    assert cache.has("r", 5) and not cache.has("r", 6)
    assert np.allclose(cache.get("r", _frame(5, 7)).arrays["mean"], 7) and fresh.calls == 0
    cache.path("r", 6).parent.mkdir(parents=True, exist_ok=True)
    cache.path("r", 6).write_bytes(b"not an npz")
    assert np.allclose(cache.get("r", _frame(6, 9)).arrays["mean"], 9) and fresh.calls == 1


def test_concurrent_readers_and_writer(tmp_path):
    cache = EmbeddingCache(tmp_path, CountingSegmenter(), memory_items=3)
    errors = []

    def work(offset):
        try:
            for i in range(20):
                index = (i + offset) % 10
                assert np.allclose(cache.get("r", _frame(index, index)).arrays["mean"], index)
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert all(cache.has("r", i) for i in range(10))


class SlowCountingSegmenter(CountingSegmenter):
    """Test double: embeds slowly, so that threads asking for the same frame overlap."""

    def embed(self, frame):
        threading.Event().wait(0.05)
        return super().embed(frame)


def test_a_frame_asked_for_by_many_threads_at_once_is_computed_once(tmp_path):
    segmenter = SlowCountingSegmenter()
    cache = EmbeddingCache(tmp_path, segmenter)
    start = threading.Barrier(6)
    results = []

    def ask(index):
        start.wait()
        results.append(float(cache.get("r", _frame(index, index)).arrays["mean"][0]))

    threads = [threading.Thread(target=ask, args=(k % 2,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(results) == [0.0] * 3 + [1.0] * 3
    assert segmenter.calls == 2  # one computation per frame, not one per thread
    assert not cache._frame_locks  # nothing left behind for frames no longer asked for
