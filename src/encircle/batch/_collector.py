"""Keep Python's cyclic garbage collector off a batch's long-lived objects.

A batch holds many objects for its whole run: ``B`` episodes' strategies, their tubes,
QP workspaces and laws (some 300,000 objects tracked by the collector at ``B = 512`` with
``egp-tmpc``). CPython's collector examines all of them at every full collection, and a
batch's allocations trigger several (each about 0.2 s there, measured: 1.3 ms of an
11 ms episode). None of them can be garbage while the batch runs.

:class:`SettledCollector` moves every object alive at its entry, and again whenever
:meth:`~SettledCollector.settle` is called (after each reset and each step), to the
collector's permanent generation (:func:`gc.freeze`, which is constant time), and back at
its exit (:func:`gc.unfreeze`), so collections during the batch examine only what the
current step allocated. A reference cycle that becomes garbage during the batch is
collected after it (its memory is held until then: the batch's own objects). It does
nothing if the collector is disabled or if someone else has frozen objects (the
application, for a ``fork``, say) when the batch starts: their objects are not unfrozen
here. (Objects another thread freezes *while* a batch runs are unfrozen with the batch's
at its end: :func:`gc.unfreeze` cannot tell them apart. Only collection times change.)
Results do not depend on it; only the time spent in the collector does.
"""

from __future__ import annotations

import gc
from types import TracebackType

__all__ = ["SettledCollector"]


class SettledCollector:
    """A context in which the collector leaves the objects alive at a settle point alone."""

    def __init__(self) -> None:
        self._active = False

    def __enter__(self) -> SettledCollector:
        self._active = gc.isenabled() and gc.get_freeze_count() == 0
        if self._active:
            gc.freeze()
        return self

    def settle(self) -> None:
        """Exempt every object alive now from collections until the context ends."""
        if self._active:
            gc.freeze()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._active:
            self._active = False
            gc.unfreeze()
