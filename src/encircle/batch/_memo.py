"""A memo of reset strategies: the same start played again starts from a copy.

A sweep plays every initial state of a plan against every evader (common random numbers,
:mod:`encircle.experiments.plan`), and an ``egp-tmpc`` episode's reset (the EGP of
Algorithm 1, one :class:`~encircle.tube.SectorTube` per sector, their first QP solves and
explicit laws) reads nothing the evader decides: it is a pure function of the strategy's
name and options, the scenario, the first observation and the limits, and it draws
nothing from its generator. :class:`ResetMemo` keeps the pickled state of such a strategy
just after its reset, keyed by a digest of exactly those inputs, and hands a later
episode with the same inputs an unpickled copy: the same object state, bit for bit, as
its own reset would build (pickling round-trips floats and arrays exactly), at about a
tenth of the cost (about 1.3 ms against 10 ms on the paper family).

A start is pickled only when it is met a second time (the first sighting records its
digest alone), so a batch of distinct starts (a benchmark, a vector environment drawing
fresh starts) pays a digest per episode and nothing else. The memo is per process,
bounded by :data:`MEMO_BYTES` of pickles and :data:`MEMO_SIGHTINGS` digests, least
recently used out; a miss only costs time, never changes a result.
"""

from __future__ import annotations

import hashlib
import pickle
import threading
from collections import OrderedDict
from typing import Any

__all__ = ["MEMO_BYTES", "MEMO_SIGHTINGS", "ResetMemo", "RESETS"]

#: Largest total size of the pickled strategies a memo keeps (about 140 KB each for
#: ``egp-tmpc`` on the paper family at ``K = 10``: some 900 starts).
MEMO_BYTES = 128 * 2**20

#: Most digests of starts met once that a memo remembers.
MEMO_SIGHTINGS = 1 << 16


class ResetMemo:
    """Pickled reset strategies by a digest of their reset's inputs (thread-safe).

    Parameters
    ----------
    max_bytes : int
        Largest total size of the kept pickles.
    max_sightings : int
        Most digests of starts met once.
    """

    def __init__(self, max_bytes: int = MEMO_BYTES, max_sightings: int = MEMO_SIGHTINGS) -> None:
        self.max_bytes = max_bytes
        self.max_sightings = max_sightings
        self._blobs: OrderedDict[bytes, bytes] = OrderedDict()
        self._seen: OrderedDict[bytes, None] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()
        #: Copies handed out, strategies stored, and starts met for the first time.
        self.hits = 0
        self.stores = 0
        self.sightings = 0

    @staticmethod
    def key(*inputs: Any) -> bytes:
        """A digest of ``inputs`` (their pickle): equal digests mean equal inputs.

        Inputs that are equal but pickle differently (shared references, key order) only
        give different digests, i.e. a miss.
        """
        return hashlib.blake2b(pickle.dumps(inputs, protocol=5), digest_size=20).digest()

    def get(self, key: bytes) -> Any | None:
        """An unpickled copy of the strategy stored under ``key``, or None."""
        with self._lock:
            blob = self._blobs.get(key)
            if blob is None:
                return None
            self._blobs.move_to_end(key)
            self.hits += 1
        return pickle.loads(blob)

    def offer(self, key: bytes, strategy: Any) -> None:
        """Record a reset ``strategy`` of ``key``: remembered, or pickled if met before.

        Call it right after the reset, before the strategy plays a step.
        """
        with self._lock:
            if key in self._blobs:
                return
            if key not in self._seen:
                self._seen[key] = None
                self.sightings += 1
                if len(self._seen) > self.max_sightings:
                    self._seen.popitem(last=False)
                return
            del self._seen[key]
        blob = pickle.dumps(strategy, protocol=5)
        if len(blob) > self.max_bytes:
            return
        with self._lock:
            if key in self._blobs:
                return
            self._blobs[key] = blob
            self._bytes += len(blob)
            self.stores += 1
            while self._bytes > self.max_bytes:
                _, old = self._blobs.popitem(last=False)
                self._bytes -= len(old)

    def clear(self) -> None:
        """Forget every start (the counters stay)."""
        with self._lock:
            self._blobs.clear()
            self._seen.clear()
            self._bytes = 0

    def __len__(self) -> int:
        """Number of stored strategies."""
        return len(self._blobs)


#: The process's memo of reset ``egp-tmpc`` strategies (:class:`encircle.batch.strategies`).
RESETS = ResetMemo()
