"""Embedding cache: a small in-memory LRU in front of one .npz file per (model, run, frame) on disk."""

from __future__ import annotations

import io
import threading
from collections import OrderedDict
from pathlib import Path
from typing import Callable

import numpy as np

from labeling.atomic import atomic_file, write_bytes
from labeling.errors import WriteError
from labeling.run import Frame
from labeling.segmenters.base import Embedding, Segmenter


class EmbeddingCache:
    """``get`` returns a frame's embedding from memory, else from disk, else computes and stores it.

    Files live at ``cache_dir/embeddings/<model>/<run>/<frame>.npz`` (``<model>`` is the
    segmenter's ``cache_key``, so a changed model gets fresh files) and are written
    atomically (temporary file, then rename), so a cancelled or crashed process
    never leaves a half-written embedding. One lock guards memory and disk, so a
    background worker may fill the cache while another thread reads it, and a frame asked for by
    several threads at once is computed once: the others wait for it.

    A file that cannot be written (full disk, read-only project) raises
    :class:`~labeling.errors.WriteError`, unless ``on_write_error`` is given: then that callback gets
    the problem as one line and the embedding is kept in memory only.
    """

    def __init__(self, cache_dir: Path, segmenter: Segmenter, memory_items: int = 8,
                 on_write_error: Callable[[str], None] | None = None):
        self.on_write_error = on_write_error
        self.folder = Path(cache_dir) / "embeddings" / _safe(segmenter.cache_key)
        self.segmenter = segmenter
        self.memory_items = memory_items
        self._memory: OrderedDict[tuple[str, int], Embedding] = OrderedDict()
        self._lock = threading.RLock()
        self._frame_locks: dict[tuple[str, int], threading.Lock] = {}  # frames being looked up or computed

    def path(self, run_name: str, frame_index: int) -> Path:
        return self.folder / _safe(run_name) / f"{frame_index:06d}.npz"

    def has(self, run_name: str, frame_index: int) -> bool:
        with self._lock:
            return (run_name, frame_index) in self._memory or self.path(run_name, frame_index).is_file()

    def get(self, run_name: str, frame: Frame) -> Embedding:
        key = (run_name, frame.index)
        with self._lock:
            frame_lock = self._frame_locks.setdefault(key, threading.Lock())
        with frame_lock:
            try:
                return self._get(key, frame)
            finally:
                with self._lock:
                    if self._frame_locks.get(key) is frame_lock:
                        del self._frame_locks[key]

    def _get(self, key: tuple[str, int], frame: Frame) -> Embedding:
        with self._lock:
            if key in self._memory:
                self._memory.move_to_end(key)
                return self._memory[key]
            embedding = self._read(self.path(*key))
        if embedding is None:
            embedding = self.segmenter.embed(frame)
            with self._lock:
                self._write(self.path(*key), embedding)
        with self._lock:
            self._remember(key, embedding)
        return embedding

    def _remember(self, key: tuple[str, int], embedding: Embedding) -> None:
        self._memory[key] = embedding
        self._memory.move_to_end(key)
        while len(self._memory) > self.memory_items:
            self._memory.popitem(last=False)

    def _read(self, path: Path) -> Embedding | None:
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        except (OSError, ValueError, EOFError):  # unreadable file: recompute and overwrite it
            return None
        size = arrays.pop("_image_size", None)
        if size is None:
            return None
        return Embedding(self.segmenter.name, (int(size[0]), int(size[1])), arrays)

    def _write(self, path: Path, embedding: Embedding) -> None:
        encoded = io.BytesIO()
        np.savez(encoded, _image_size=np.array(embedding.image_size), **embedding.arrays)
        try:
            with atomic_file(path) as temporary:
                write_bytes(temporary, encoded.getvalue())
        except WriteError as exc:
            if self.on_write_error is None:
                raise
            self.on_write_error(f"embedding cache {exc}; it is computed again next time")


def _safe(name: str) -> str:
    """A name usable as one folder name."""
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name) or "_"
