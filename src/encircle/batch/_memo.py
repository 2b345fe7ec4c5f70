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

What never changes is not copied: a stored strategy keeps references to its immutable
parts instead of their pickles (:func:`_shared`: the tube QPs, :class:`~encircle.tube.qp.
ParametricQP`, the explicit laws, and arrays that are read-only down to their memory), and
every copy refers to those same objects. So a copy is cheaper to make, and the laws the
episodes of one start build (by QP object, :func:`encircle.tube.explicit._memo_law`) serve
every later episode of that start, whichever evader it meets. Read-only is this library's
mark of data that is shared and never written (its caches hand out read-only arrays the
same way); an array that merely has its write flag off but whose memory something else
can write (a read-only view of a writable array) is copied.
"""

from __future__ import annotations

import hashlib
import io
import pickle
import threading
from collections import OrderedDict
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from encircle.tube.explicit import _Law
from encircle.tube.qp import ParametricQP

__all__ = [
    "MEMO_BYTES",
    "MEMO_SIGHTINGS",
    "MEMO_STRATEGIES",
    "ResetMemo",
    "RESETS",
    "reset_key",
    "offer_reset",
]

#: Largest total size of what a memo keeps: the pickles and the objects they refer to.
#: Measured for ``egp-tmpc`` on the paper family at ``K = 10``: 64 KB of pickle and 69 KB
#: of shared objects per start, so some 980 starts. (The laws its QPs gather live in the
#: bounded law memo, :data:`encircle.tube.explicit.LAW_MEMO_SIZE`, not here.)
MEMO_BYTES = 128 * 2**20

#: Most digests of starts met once that a memo remembers.
MEMO_SIGHTINGS = 1 << 16


def _immutable_array(a: np.ndarray[Any, Any]) -> bool:
    """Whether ``a`` and every array it views are read-only, down to bytes (or its own data)."""
    base: Any = a
    while isinstance(base, np.ndarray):
        if base.flags.writeable:
            return False
        base = base.base
    return base is None or isinstance(base, bytes)


def _shared(obj: Any) -> bool:
    """Whether a stored strategy refers to ``obj`` instead of copying it (it never changes).

    A :class:`~encircle.tube.qp.ParametricQP` (frozen, read-only arrays), an explicit law
    (read-only arrays, lists that are never modified), and a NumPy array that no one can
    write: read-only, as is every array it is a view of, down to its own memory or bytes.
    """
    if isinstance(obj, np.ndarray):
        return _immutable_array(obj)
    return type(obj) is ParametricQP or type(obj) is _Law


class _SharingPickler(pickle.Pickler):
    """A pickler that refers to the objects of :func:`_shared` by their index in ``shared``.

    The reference is a reduction, ``_shared_ref(index)`` (:meth:`reducer_override`, which
    the pickler consults only for objects that are not atoms or built-in containers: a
    stored strategy holds thousands of floats, tuples and lists, which a ``persistent_id``
    would be asked about one by one, at half the cost of the whole pickling). The pickle
    memoises the reduction's result, so an object referred to twice is one object in a copy.
    """

    def __init__(self, file: io.BytesIO) -> None:
        super().__init__(file, protocol=5)
        self.shared: list[Any] = []
        self._index: dict[int, int] = {}

    def reducer_override(self, obj: Any) -> Any:
        if not _shared(obj):
            return NotImplemented
        i = self._index.get(id(obj))
        if i is None:
            i = self._index[id(obj)] = len(self.shared)
            self.shared.append(obj)
        return _shared_ref, (i,)


#: The objects the pickle being loaded in this thread refers to (:func:`_load`).
_LOADING = threading.local()


def _shared_ref(index: int) -> Any:
    """The object of index ``index`` of the pickle being loaded (see :class:`_SharingPickler`)."""
    return _LOADING.shared[index]


def _load(blob: bytes, shared: tuple[Any, ...]) -> Any:
    """Unpickle a :class:`_SharingPickler` pickle whose references resolve to ``shared``."""
    before = getattr(_LOADING, "shared", ())
    _LOADING.shared = shared
    try:
        return pickle.loads(blob)
    finally:
        _LOADING.shared = before


def _shared_bytes(shared: tuple[Any, ...]) -> int:
    """The memory a stored strategy keeps alive: shared arrays, its laws' and QPs' arrays.

    (A law's float lists besides, about as large again, are not counted.)
    """
    total = 0
    for obj in shared:
        if isinstance(obj, np.ndarray):
            total += obj.nbytes
        else:
            names = vars(obj) if isinstance(obj, ParametricQP) else obj.__slots__
            for name in names:
                value = getattr(obj, name)
                if isinstance(value, np.ndarray):
                    total += value.nbytes
    return total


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
        #: key -> (pickle, the objects it refers to, the bytes counted for both)
        self._blobs: OrderedDict[bytes, tuple[bytes, tuple[Any, ...], int]] = OrderedDict()
        self._seen: OrderedDict[bytes, None] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()
        self._eager = threading.local()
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
            entry = self._blobs.get(key)
            if entry is None:
                return None
            self._blobs.move_to_end(key)
            self.hits += 1
        return _load(entry[0], entry[1])

    def offer(self, key: bytes, strategy: Any) -> None:
        """Record a reset ``strategy`` of ``key``: remembered, or pickled if met before.

        Call it right after the reset, before the strategy plays a step.
        """
        with self._lock:
            if key in self._blobs:
                return
            if key not in self._seen and not getattr(self._eager, "on", False):
                self._seen[key] = None
                self.sightings += 1
                if len(self._seen) > self.max_sightings:
                    self._seen.popitem(last=False)
                return
            self._seen.pop(key, None)
        out = io.BytesIO()
        pickler = _SharingPickler(out)
        pickler.dump(strategy)
        blob = out.getvalue()
        shared = tuple(pickler.shared)
        size = len(blob) + _shared_bytes(shared)
        if size > self.max_bytes:
            return
        with self._lock:
            if key in self._blobs:
                return
            self._blobs[key] = (blob, shared, size)
            self._bytes += size
            self.stores += 1
            while self._bytes > self.max_bytes:
                _, (_, _, old) = self._blobs.popitem(last=False)
                self._bytes -= old

    @contextmanager
    def eager(self) -> Iterator[None]:
        """Store a start at its first sighting, in this thread, for the block.

        For a caller that knows its starts will be played again: a sweep plays every
        start of its plan against every evader (:func:`encircle.experiments.executors.
        run_chunk`), so its second episode of a start is already a copy. (Otherwise a
        start is stored at its second sighting: a batch of fresh starts pays nothing.)
        """
        before = getattr(self._eager, "on", False)
        self._eager.on = True
        try:
            yield
        finally:
            self._eager.on = before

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


#: The registered strategies whose resets the memo keeps (the batched engine's egp-tmpc
#: player): their reset reads the name, the options, the scenario, the first observation
#: and the limits alone, and draws nothing from its generator (module docstring).
MEMO_STRATEGIES: tuple[str, ...] = ("egp-tmpc", "egp-tmpc-paper")


def reset_key(
    name: str, options: dict[str, Any], scenario: Any, obs: Any, limits: Any
) -> bytes | None:
    """The :data:`RESETS` digest of a reset's inputs, or None: no memo for this reset.

    The inputs are the strategy's registered name and its registration
    (:meth:`~encircle.registry.Registry.serial`: a name registered again, to another
    factory, is another strategy), its options, the scenario, the observation (step,
    positions, velocities) and the limits. None when the inputs do not pickle (an option
    holding a function, say) or the name is not registered: the memo is only ever a
    shortcut, so nothing about it may stop a game.
    """
    from encircle.strategies import STRATEGIES

    try:
        return RESETS.key(
            name,
            STRATEGIES.serial(name),
            tuple(sorted(options.items())),
            scenario,
            obs.t,
            obs.evader,
            obs.pursuers,
            obs.pursuer_velocities,
            limits,
        )
    except Exception:  # any failure only means: no memo for this reset
        return None


def offer_reset(key: bytes, strategy: Any) -> None:
    """Offer a just-reset strategy to :data:`RESETS` (skipped if it does not pickle).

    Whatever its pickling raises (a user's ``__getstate__`` may raise anything), the
    strategy is simply not stored: the memo is only ever a shortcut.
    """
    try:
        RESETS.offer(key, strategy)
    except Exception:  # not stored; the game goes on
        return
