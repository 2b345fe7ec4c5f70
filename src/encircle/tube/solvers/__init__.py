"""QP backends of the tube, behind one interface (the qpsolvers pattern).

One module per backend; :data:`SOLVERS` holds the backends whose library imports, so an
unknown or missing name gets an error that lists what *is* available. A third-party
backend subclasses :class:`~encircle.tube.solvers.base.QPBackend` and calls
``SOLVERS.register(name, factory)`` (a factory takes ``primal_tol``).

=========  ==================================================================================
name       backend
=========  ==================================================================================
``daqp``   DAQP (a core dependency, the default: the fast path), its "infeasible" answers
           certified by an LP (:class:`~encircle.tube.solvers.scaling.CertifiedBackend`):
           DAQP calls some feasible tube QPs infeasible (near-parallel faces, see
           :mod:`encircle.tube.solvers.scaling`); those answers become "failed"
``highs``  HiGHS's exact active-set QP solver (:mod:`encircle.tube.solvers.highs_`), where
           ``highspy`` imports: :data:`FALLBACK_SOLVER`, the second backend that answers when
           the first does not say "optimal"
=========  ==================================================================================
"""

from __future__ import annotations

from encircle.registry import Registry
from encircle.tube.solvers.base import QPBackend, QPResult, Status
from encircle.tube.solvers.daqp_ import DAQPBackend
from encircle.tube.solvers.scaling import CertifiedBackend, ScaledBackend, scale_rows

__all__ = [
    "SOLVERS",
    "DEFAULT_SOLVER",
    "FALLBACK_SOLVER",
    "CertifiedBackend",
    "QPBackend",
    "QPResult",
    "ScaledBackend",
    "Status",
    "make_backend",
    "scale_rows",
]


def _certified_daqp(primal_tol: float) -> QPBackend:
    """DAQP with its "infeasible" answers certified (the registered ``daqp``)."""
    return CertifiedBackend(DAQPBackend(primal_tol))


#: Registered QP backends (factories ``(primal_tol) -> QPBackend``).
SOLVERS: Registry[QPBackend] = Registry("QP solver")
SOLVERS.register(
    "daqp",
    _certified_daqp,
    summary="DAQP dual active-set solver, infeasibility certified (default)",
)

#: The backend used unless a tube is told otherwise.
DEFAULT_SOLVER = "daqp"

#: The second, exact backend (None where its library does not import).
FALLBACK_SOLVER: str | None = None

try:
    from encircle.tube.solvers.highs_ import HiGHSBackend
except ImportError:  # pragma: no cover - highspy is a dependency; the registry copes without
    pass
else:
    SOLVERS.register("highs", HiGHSBackend, summary="HiGHS active-set QP solver (exact fallback)")
    FALLBACK_SOLVER = "highs"


def make_backend(name: str, primal_tol: float) -> QPBackend:
    """A fresh workspace of the backend registered as ``name``.

    Raises
    ------
    RegistryError
        If no backend is registered as ``name`` (the message lists those that are).
    """
    return SOLVERS.get(name)(primal_tol)
