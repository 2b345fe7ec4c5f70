"""Compiled kernels: an optional backend for the hot loops, bit for bit with the reference code.

The library's reference code is plain Python and NumPy. A few inner loops that sweeps
spend their time in also exist as *kernels*: the same IEEE operations in the same order,
written in the subset of Python that `Numba <https://numba.readthedocs.io>`_ compiles.

Each kernel (in ``encircle._kernels``) and the reference code it replaces:

* ``voronoi.evader_cells``: the batched Voronoi cells (:mod:`encircle.batch.cells`);
* ``voronoi.cell_parts``: the same code for one cell, the scalar
  :func:`encircle.voronoi_cells.evader_cell` that :func:`encircle.simulate`'s Voronoi
  strategy and Voronoi evaders call at every step;
* ``voronoi.voronoi_inputs``: the batched Voronoi strategy's step, the cells and then
  each pursuer's input toward the midpoint of its shared edge
  (:meth:`encircle.batch.strategies._Voronoi.act`, :func:`encircle.batch.cells.voronoi_step`);
* ``metrics.hull_pass``: the batched hull margins of the states inside the hull
  (:mod:`encircle.batch.metrics`), and ``metrics.fold_margins``, the same pass folding
  those margins into the episodes' smallest margins (the batched loop's
  ``_margins``, :func:`encircle.batch.metrics.fold_inside`);
* ``step.pursuer_inputs_ok`` and ``step.advance``: the batched loop's input checks of the
  common case (finite, inside their sets), the moves of eq. (1) and the capture test
  (:mod:`encircle.batch.engine`: ``check_pursuer_inputs``, ``check_evader_inputs``,
  ``nearest_within``); any input they do not accept goes to the reference code, which
  projects or raises;
* ``capture.solve``: :func:`encircle.capture_bound.capture_time_bound_at`, the
  dominance evader's search at every step;
* ``laws.touching_rows`` and ``laws.certificate``: the pruning of a new explicit law's
  certificate and the end of its build (:mod:`encircle.tube.explicit`);
* ``laws.active_sides`` and ``laws.agrees``: the two loops of an explicit-law miss (the
  active set of the solver's multipliers, and the check that the law agrees with the
  solver's answer: :meth:`encircle.tube.explicit.LawCache.add`);
* ``egp.guardian_hits``: the batched egp-tmpc step's certified hits, the guardians whose
  current explicit law certifies their state (:mod:`encircle.batch.strategies`).

With Numba installed (the ``fast`` extra: ``pip install "encircle[fast]"``; the ``test``
extra includes it) they are compiled on first use and cached on disk; without it, or with
the ``python`` backend, the reference code runs. **Results do not depend on the
backend**: a kernel returns the same bits as the code it replaces. The tests check that
kernel by kernel on tens of thousands of inputs (degenerate ones included) and on whole
episodes, and the kernels' CPython ``math.hypot`` (``encircle._kernels.common.hypot``) is
checked against ``math.hypot`` itself.

Choosing the backend
--------------------
``"auto"`` (the default) runs the kernels inside batched runs (:func:`batch`: the batched
engine, :func:`encircle.batch.simulate_batch` and ``simulate_batch_table``, and so every
sweep) when Numba can be imported, and the reference code elsewhere. A single
:func:`encircle.simulate` call, ``encircle run`` or an environment step does not pay
Numba's import and cache load (one to two seconds per process) or, the first time on a
machine, its compilation (about a minute of CPU for all kernels). ``"numba"`` runs them
everywhere, e.g. for a loop of your own over ``simulate()``: there the compiled cell
makes a Voronoi episode of the paper scenario take about a third less time (``encircle
bench`` times the paper episodes under both backends). ``"python"`` never does (to read
or step through the reference code, or to time it).

Set it with :func:`set_backend`, for a block with :func:`use`, or for a whole process
with the environment variable ``ENCIRCLE_KERNELS``; on the command line, ``encircle
--kernels NAME COMMAND ...`` sets both (so a sweep's worker processes follow it). A
worker process reads the variable, not its parent's :func:`set_backend`; since results are
the same either way, only the speed can differ. An invalid value of the variable never
breaks ``import encircle``: the choice stays ``"auto"``, a warning names the variable and
the value at the first batched run, and :func:`check_environment` (which the command line
calls first, so there it is a one-line error) raises it.

Compilation and the cache
-------------------------
A kernel is compiled the first time it runs in a process, then loaded from Numba's disk
cache (``__pycache__`` next to the kernels, or a per-user directory when that is
read-only) in later processes. Numba keys a cached function by its own file only, so
:func:`load` keeps a stamp of all kernel sources in the cache directory and drops the
kernels' cached code when it changes (an edited or checked-out kernel file cannot leave a
stale callee behind). Kernels are compiled with Numba's IEEE defaults: no ``fastmath``, so
no reassociation and no contraction into fused multiply-adds (the one explicit ``fma``,
in the kernels' ``hypot``, computes the exact rounding error of a square: the same float
as the reference's Dekker product); ``math.hypot`` is never called inside a kernel
(CPython's differs from the C library's in the last bit for about 0.5% of inputs), its
algorithm is written out instead. Matrix products stay in NumPy on
both backends where a kernel would sum in another order (the law build).
"""

from __future__ import annotations

import importlib.util
import os
import sys
import threading
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from types import ModuleType
from typing import Literal

from encircle.errors import EncircleError, UsageError, ValidationError

__all__ = [
    "BACKENDS",
    "ENV_VAR",
    "available",
    "backend",
    "batch",
    "check_environment",
    "choice",
    "describe",
    "disable",
    "enabled",
    "is_kernel_error",
    "load",
    "set_backend",
    "use",
]

#: The backends :func:`set_backend` accepts.
BACKENDS = ("auto", "python", "numba")

#: The environment variable read at import (one of :data:`BACKENDS`).
ENV_VAR = "ENCIRCLE_KERNELS"

Backend = Literal["auto", "python", "numba"]

_LOCK = threading.RLock()
_AVAILABLE: bool | None = None
_UNAVAILABLE_WHY = "Numba is not installed"
_CHOICE: str = "auto"
#: Depth of the open :func:`batch` blocks.
_BATCHES = 0
#: Whether kernels run: read on every call of a dispatching function, so a plain global.
_ENABLED = False


def available() -> bool:
    """Whether Numba can be imported (the ``fast`` extra is installed and works).

    Imports Numba on the first call (about half a second), so that an installed but
    broken Numba (e.g. built for another NumPy) counts as missing: ``"auto"`` then runs the
    reference code, and ``"numba"`` is an error that says why. Not called by ``import
    encircle`` itself.
    """
    global _AVAILABLE, _UNAVAILABLE_WHY
    if _AVAILABLE is None:
        if importlib.util.find_spec("numba") is None:
            _AVAILABLE, _UNAVAILABLE_WHY = False, "Numba is not installed"
        else:
            try:
                importlib.import_module("numba")
            except Exception as exc:  # any failure of a broken install
                _AVAILABLE = False
                _UNAVAILABLE_WHY = f"Numba cannot be imported ({type(exc).__name__}: {exc})"
            else:
                _AVAILABLE = True
    return _AVAILABLE


def _check(name: object, field: str) -> str:
    if not isinstance(name, str) or name not in BACKENDS:
        raise ValidationError(f"{field} must be one of {', '.join(BACKENDS)}; got {name!r}")
    if name == "numba" and not available():
        raise UsageError(
            f"{field} is 'numba' but {_UNAVAILABLE_WHY}: pip install \"encircle[fast]\""
        )
    return name


def _resolve() -> None:
    global _ENABLED
    if _CHOICE == "numba":  # checked available when chosen; False after disable()
        _ENABLED = bool(_AVAILABLE)
    else:
        _ENABLED = _CHOICE == "auto" and _BATCHES > 0 and available()


def set_backend(name: Backend) -> None:
    """Choose the kernels' backend for this process (see the module).

    Raises
    ------
    ValidationError
        ``name`` is not one of :data:`BACKENDS`.
    UsageError
        ``name`` is ``"numba"`` and Numba is not installed.
    """
    global _CHOICE
    with _LOCK:
        _CHOICE = _check(name, "backend")
        _resolve()


def choice() -> str:
    """The backend chosen: ``"auto"``, ``"python"`` or ``"numba"``."""
    return _CHOICE


def backend() -> str:
    """The backend in use right now: ``"numba"`` or ``"python"``.

    Under ``"auto"`` it is ``"numba"`` inside :func:`batch` (when Numba is installed) and
    ``"python"`` outside.
    """
    return "numba" if _ENABLED else "python"


def describe() -> str:
    """One line for logs and benchmark headers: the choice and what it resolves to."""
    if _CHOICE == "auto":
        inside = "numba" if available() else "python (numba not installed)"
        return f"auto ({inside} in batched runs, python elsewhere)"
    return _CHOICE


def enabled() -> bool:
    """Whether compiled kernels run right now (:func:`backend` is ``"numba"``)."""
    return _ENABLED


@contextmanager
def use(name: Backend) -> Iterator[None]:
    """Run a block with the backend ``name``, then restore the previous choice.

    The choice is process-wide, not per thread: do not switch backends while other
    threads run kernels (results are the same; timings would be mixed).
    """
    global _CHOICE
    with _LOCK:
        before = _CHOICE
        set_backend(name)
    try:
        yield
    finally:
        with _LOCK:
            # restored as it was chosen, without checking it again: a ``"numba"`` whose
            # kernels were switched off meanwhile (:func:`disable`) stays off, not an error
            _CHOICE = before
            _resolve()


@contextmanager
def batch() -> Iterator[None]:
    """Mark a block that plays many episodes: under ``"auto"``, kernels run inside it.

    The batched engine (:func:`encircle.batch.simulate_batch`, and so the sweeps) enters
    it; nesting is allowed. Like the choice, it is process-wide: another thread's code
    that runs meanwhile uses the kernels too (with the same results).
    """
    global _BATCHES, _ENV_WARNED
    if _ENV_PROBLEM is not None and not _ENV_WARNED:
        _ENV_WARNED = True
        warnings.warn(f"{_ENV_PROBLEM}; using 'auto'", UserWarning, stacklevel=3)
    with _LOCK:
        _BATCHES += 1
        _resolve()
    try:
        yield
    finally:
        with _LOCK:
            _BATCHES -= 1
            _resolve()


#: The problem with the environment variable found at import, if any (see
#: :func:`check_environment`).
_ENV_PROBLEM: EncircleError | None = None
#: Whether the warning about it was given (once, at the first :func:`batch`).
_ENV_WARNED = False


def check_environment() -> None:
    """Raise the error of an invalid ``ENCIRCLE_KERNELS`` found at import, if any.

    Importing encircle never fails because of the variable: an invalid value leaves the
    choice at ``"auto"`` and is reported by a warning at the first batched run (where the
    choice matters). The command line calls this first, so a
    bad value there is a one-line error (exit status 2).

    Raises
    ------
    ValidationError
        The variable is not one of :data:`BACKENDS`.
    UsageError
        The variable is ``numba`` and Numba is not installed.
    """
    if _ENV_PROBLEM is not None:
        raise _ENV_PROBLEM


def _from_environment() -> None:
    global _ENV_PROBLEM
    raw = os.environ.get(ENV_VAR, "").strip().lower()
    try:
        set_backend(_check(raw or "auto", f"environment variable {ENV_VAR}"))  # type: ignore[arg-type]
    except EncircleError as exc:
        _ENV_PROBLEM = exc  # warned about at the first batch(), raised by the CLI
        set_backend("auto")


def is_kernel_error(exc: BaseException) -> bool:
    """Whether ``exc`` is one of Numba's own errors (a kernel that cannot compile or run)."""
    return any(c.__module__.split(".")[0] == "numba" for c in type(exc).__mro__)


def disable(reason: BaseException | str) -> None:
    """Switch the kernels off for this process: the reference code runs from now on.

    Called by the batched engine when a kernel fails inside Numba (see
    :func:`is_kernel_error`); warns with the reason. A later ``set_backend("numba")`` is
    an error naming it.
    """
    global _AVAILABLE, _UNAVAILABLE_WHY
    why = reason if isinstance(reason, str) else f"{type(reason).__name__}: {reason}"
    with _LOCK:
        _AVAILABLE = False
        _UNAVAILABLE_WHY = f"a compiled kernel failed ({' '.join(why.split())[:300]})"
        warnings.warn(
            f"encircle: {_UNAVAILABLE_WHY}; the reference code runs instead (the same results)",
            UserWarning,
            stacklevel=3,
        )
        _resolve()


def load(name: str) -> ModuleType:
    """The compiled-kernel module ``encircle._kernels.<name>`` (imports Numba).

    For call sites that have checked :func:`enabled`; the module is imported once and then
    found in ``sys.modules``. The first load in a process also drops Numba's cached
    machine code of the kernels when any kernel source changed since it was written (see
    :func:`_fresh_cache`).
    """
    module = sys.modules.get(f"encircle._kernels.{name}")  # (the common case: loaded)
    if module is None or getattr(getattr(module, "__spec__", None), "_initializing", False):
        # not loaded, or another thread is still importing it (a partly initialised module
        # is in sys.modules already): the import system's lock waits for it
        module = importlib.import_module(f"encircle._kernels.{name}")
    if not _CHECKED:  # (once per process; the lock only on that first load)
        with _LOCK:
            if not _CHECKED:
                _fresh_cache(module)
                _CHECKED.append(True)
    return module


_CHECKED: list[bool] = []
_STAMP = "encircle-kernels.stamp"


def _fresh_cache(module: ModuleType) -> None:
    """Delete the kernels' cache files if the stamp of their sources changed.

    Numba keys a cached function by its own file and bytecode only: a kernel that calls a
    kernel of another file (every one calls ``common.hypot``) would keep the old callee's
    machine code after that file changed (an edit, a ``git checkout``). So the cache
    directory holds a stamp, the SHA-256 of every ``encircle/_kernels/*.py`` and Numba's
    version; when it differs, the kernels' ``.nbi``/``.nbc`` files there are deleted (only
    theirs: files named after the kernel modules) before anything is loaded from them.
    Best effort: a cache that cannot be read or written is left to Numba.
    """
    import hashlib
    from pathlib import Path

    import numba

    here = Path(module.__file__ or "").parent
    digest = hashlib.sha256(numba.__version__.encode())
    sources = sorted(here.glob("*.py"))
    for path in sources:
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    stamp = digest.hexdigest()
    cache_dirs: set[Path] = set()
    for value in vars(module).values():
        cache = getattr(value, "_cache", None)
        cache_path = getattr(cache, "_cache_path", None)
        if cache_path:
            cache_dirs.add(Path(cache_path))
    stems = tuple(f"{p.stem}." for p in sources)
    for directory in cache_dirs:
        try:
            marker = directory / _STAMP
            if marker.is_file() and marker.read_text().strip() == stamp:
                continue
            for f in directory.iterdir():
                if f.suffix in (".nbi", ".nbc") and f.name.startswith(stems):
                    f.unlink(missing_ok=True)
            directory.mkdir(parents=True, exist_ok=True)
            marker.write_text(stamp + "\n")
        except OSError:  # pragma: no cover - a read-only or vanished cache: Numba's business
            continue


_from_environment()
