"""A small thread-safe memo, least recently used out: the one the library's caches share."""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Generic, TypeVar

__all__ = ["LRUMemo", "MISSING"]

K = TypeVar("K")
V = TypeVar("V")

#: What :meth:`LRUMemo.get` returns for a key it does not hold (a stored value may be None).
MISSING: object = object()


class LRUMemo(Generic[K, V]):
    """At most ``maxsize`` values by key; the least recently used goes first.

    A miss costs only time, so what a memo holds never changes a result. ``maxsize`` may
    be changed at any time (the next :meth:`put` trims to it).
    """

    def __init__(self, maxsize: int) -> None:
        self.maxsize = maxsize
        self._data: OrderedDict[K, V] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: K) -> V | object:
        """The value of ``key`` (now the most recently used), or :data:`MISSING`."""
        with self._lock:
            if key not in self._data:
                return MISSING
            self._data.move_to_end(key)
            return self._data[key]

    def put(self, key: K, value: V) -> None:
        """Keep ``value`` under ``key``, then forget the oldest beyond ``maxsize``."""
        with self._lock:
            self._data[key] = value
            self._data.move_to_end(key)
            while len(self._data) > self.maxsize:
                self._data.popitem(last=False)

    def clear(self) -> None:
        """Forget every value."""
        with self._lock:
            self._data.clear()

    def __len__(self) -> int:
        return len(self._data)
