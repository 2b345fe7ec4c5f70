"""QP backends of the tube, behind one interface (the qpsolvers pattern).

One module per backend; :data:`SOLVERS` holds the backends whose library imports, so an
unknown or missing name gets an error that lists what *is* available. The default is
``"daqp"`` (a core dependency). A third-party backend subclasses
:class:`~encircle.tube.solvers.base.QPBackend` and calls ``SOLVERS.register(name, cls)``.
"""

from __future__ import annotations

from encircle.registry import Registry
from encircle.tube.solvers.base import QPBackend, QPResult, Status
from encircle.tube.solvers.daqp_ import DAQPBackend

__all__ = ["SOLVERS", "DEFAULT_SOLVER", "QPBackend", "QPResult", "Status", "make_backend"]

#: Registered QP backends (factories ``(primal_tol) -> QPBackend``).
SOLVERS: Registry[QPBackend] = Registry("QP solver")
SOLVERS.register("daqp", DAQPBackend, summary="DAQP dual active-set solver (default)")

#: The backend used unless a tube is told otherwise.
DEFAULT_SOLVER = "daqp"


def make_backend(name: str, primal_tol: float) -> QPBackend:
    """A fresh workspace of the backend registered as ``name``."""
    return SOLVERS.get(name)(primal_tol)
