"""Progress bars for the long-running commands, quiet off a terminal.

:func:`progress` wraps an iterable (or counts up to a total) and shows a bar on standard
error while the work runs:

* with `tqdm <https://tqdm.github.io>`_ installed (an optional dependency, in the
  ``experiments`` extra), a tqdm bar: count, rate, elapsed and remaining time;
* without tqdm, a one-line text bar (``desc: 42/285 (15%) 3.1 s``), rewritten in place at
  most every :data:`FALLBACK_INTERVAL` seconds and ended with a newline.

By default a bar is shown only when standard error is a terminal: when it is redirected to a
file or a pipe (CI logs, ``2> log``, ``| tee``), nothing at all is written, so logs and
captured output stay clean. ``enabled=False`` silences the bar everywhere and
``enabled=True`` shows it even off a terminal. The bar never touches standard output and
never changes what the wrapped loop computes.

Examples
--------
>>> from encircle.progress import progress
>>> total = 0
>>> for k in progress(range(5), desc="sum", enabled=False):
...     total += k
>>> total
10
>>> with progress(3, desc="steps", enabled=False) as bar:
...     for _ in range(3):
...         bar.update()
>>> bar.n, bar.total
(3, 3)
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable, Iterator, Sized
from types import TracebackType
from typing import IO, Any, Generic, TypeVar, overload

import numpy as np

from encircle.errors import UsageError, ValidationError

__all__ = ["FALLBACK_INTERVAL", "Progress", "progress", "stream_is_terminal"]

T = TypeVar("T")

#: Seconds between two redraws of the text bar used without tqdm (tqdm's own default
#: ``mininterval`` is 0.1 s; a slower rate keeps the fallback cheap on slow terminals).
FALLBACK_INTERVAL = 0.2


def stream_is_terminal(stream: Any) -> bool:
    """Whether ``stream`` is an open terminal (False for files, pipes, closed or None streams)."""
    isatty = getattr(stream, "isatty", None)
    if isatty is None:
        return False
    try:
        return bool(isatty())
    except (ValueError, OSError):  # a closed or detached stream
        return False


class _TextBar:
    """The bar without tqdm: one line on ``file``, redrawn in place (carriage return)."""

    def __init__(self, total: int | None, desc: str, file: IO[str]) -> None:
        self.total = total
        self.desc = desc
        self.file = file
        self.n = 0
        self.start = time.monotonic()
        self.last = -float("inf")
        self.width = 0
        self._show(force=True)

    def _show(self, *, force: bool = False, end: str = "") -> None:
        now = time.monotonic()
        if not force and now - self.last < FALLBACK_INTERVAL:
            return
        self.last = now
        elapsed = now - self.start
        if self.total:
            line = f"{self.desc}: {self.n}/{self.total} ({100 * self.n // self.total}%)"
        elif self.total == 0:
            line = f"{self.desc}: 0/0 (100%)"
        else:
            line = f"{self.desc}: {self.n}"
        line += f" {elapsed:.1f} s"
        pad = max(0, self.width - len(line))  # blank out the rest of a longer old line
        self.width = len(line)
        self.file.write("\r" + line + " " * pad + end)
        self.file.flush()

    def update(self, n: int) -> None:
        self.n += n
        self._show()

    def close(self) -> None:
        self._show(force=True, end="\n")


class Progress(Generic[T]):
    """A progress bar over an iterable, or a counter up to ``total``: see :func:`progress`.

    Iterating yields the wrapped items and advances the bar by one per item; the bar
    closes when the iteration ends. :meth:`update` advances it by hand; as a context
    manager it closes on exit.

    Attributes
    ----------
    total : int or None
        Number of items expected (None when the iterable has no length).
    desc : str
        The bar's label.
    enabled : bool
        Whether anything is shown.
    n : int
        Items counted so far.
    """

    def __init__(self, iterable: Iterable[T], total: int | None, desc: str, enabled: bool) -> None:
        self._iterable = iterable
        self.total = total
        self.desc = desc
        self.enabled = enabled
        self.n = 0
        self._closed = False
        self._iterating = False
        self._bar: Any = None
        if enabled:
            stream = sys.stderr
            try:
                from tqdm import tqdm
            except ImportError:
                self._bar = _TextBar(total, desc, stream)
            else:
                self._bar = tqdm(
                    total=total, desc=desc, file=stream, leave=True, dynamic_ncols=True
                )

    def __iter__(self) -> Iterator[T]:
        if self._iterating or self._closed:
            raise UsageError(f"progress bar {self.desc!r} can be iterated only once")
        self._iterating = True
        try:
            for item in self._iterable:
                yield item
                self.update(1)
        finally:
            self.close()

    def update(self, n: int = 1) -> None:
        """Advance the bar by ``n`` items (``n >= 0``)."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise ValidationError(f"n must be an int >= 0, got {n!r}")
        self.n += int(n)
        if self._bar is not None and not self._closed:
            self._bar.update(int(n))

    def close(self) -> None:
        """End the bar (idempotent); the text fallback ends its line."""
        if self._closed:
            return
        self._closed = True
        if self._bar is not None:
            self._bar.close()

    def __enter__(self) -> Progress[T]:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


@overload
def progress(
    iterable_or_total: int, *, desc: str, enabled: bool | None = None
) -> Progress[int]: ...


@overload
def progress(
    iterable_or_total: Iterable[T], *, desc: str, enabled: bool | None = None
) -> Progress[T]: ...


def progress(
    iterable_or_total: Iterable[Any] | int, *, desc: str, enabled: bool | None = None
) -> Progress[Any]:
    """A progress bar on standard error over ``iterable_or_total``, quiet off a terminal.

    Parameters
    ----------
    iterable_or_total : iterable or int
        The items to iterate over (the bar's total is their ``len()`` when they have one),
        or a number of items ``>= 0``: iterating then yields ``0, 1, ..., total - 1``, or
        the caller advances the bar with :meth:`Progress.update`.
    desc : str
        Label shown before the bar.
    enabled : bool or None
        None (default): show the bar only when standard error is a terminal
        (:func:`stream_is_terminal`); False: never; True: always (even redirected).

    Returns
    -------
    Progress
        Iterate over it, or call ``update``; use it as a context manager to close it.
        tqdm draws it when tqdm is importable, else a one-line text bar.

    Raises
    ------
    ValidationError
        A total that is not an int ``>= 0``, a ``desc`` that is not a string, or an
        ``enabled`` that is not None or a bool.
    """
    if not isinstance(desc, str):
        raise ValidationError(f"desc must be a str, got {desc!r}")
    if enabled is not None and not isinstance(enabled, bool):
        raise ValidationError(f"enabled must be None, True or False, got {enabled!r}")
    iterable: Iterable[Any]
    if isinstance(iterable_or_total, (int, np.integer)) and not isinstance(iterable_or_total, bool):
        if iterable_or_total < 0:
            raise ValidationError(f"total must be an int >= 0, got {iterable_or_total!r}")
        total: int | None = int(iterable_or_total)
        iterable = range(int(iterable_or_total))
    elif isinstance(iterable_or_total, Iterable):
        iterable = iterable_or_total
        total = len(iterable_or_total) if isinstance(iterable_or_total, Sized) else None
    else:
        raise ValidationError(
            f"iterable_or_total must be an iterable or an int >= 0, got {iterable_or_total!r}"
        )
    show = stream_is_terminal(sys.stderr) if enabled is None else enabled
    return Progress(iterable, total, desc, show)
