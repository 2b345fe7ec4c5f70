"""The interface every QP backend of the tube implements (one module per backend).

The tube QP of a sector keeps its Hessian and constraint matrix for a whole episode; only
the bounds change from step to step. A backend therefore owns a *workspace*: it is set
up once with the full problem, then updated with new bounds and solved, warm-started
where the solver can. The problem is in DAQP's form,

    minimise 0.5 y'Hy + f'y   subject to   blower <= [y[:n_simple]; A y] <= bupper,

with infinite entries for absent sides. The answer carries the *signed* multipliers of
all ``n_simple + m`` rows (positive: the upper side is active, negative: the lower side),
which the explicit-law cache (:mod:`encircle.tube.explicit`) turns into active sets.

A backend never raises on a failed solve: whatever goes wrong (an error status, a
non-finite answer, an exception inside the solver) is a :class:`QPResult` whose
``status`` is not ``"optimal"``, and the workspace is rebuilt at the next solve. Answers
are checked, not trusted: :class:`~encircle.tube.SectorTube` refuses an "optimal" answer
that violates the rows (:func:`violates_rows`), whichever backend gave it (the HiGHS
backend also checks its own).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

__all__ = ["QPResult", "QPBackend", "Status", "CHECK_FACTOR", "violates_rows"]

#: An answer violating a row by more than this many primal tolerances (relative to the
#: row's value, at least 1) is not an optimum (:func:`violates_rows`). The solvers'
#: measured violations on the tube QPs are about 1e-13, far below.
CHECK_FACTOR = 10.0


def violates_rows(
    y: NDArray[np.float64],
    A: NDArray[np.float64],
    bupper: NDArray[np.float64],
    blower: NDArray[np.float64],
    primal_tol: float,
) -> bool:
    """Whether ``y`` violates ``blower <= [y[:n_simple]; A y] <= bupper`` beyond tolerance.

    ``n_simple = bupper.size - A.shape[0]`` (DAQP's convention). A row counts as violated
    when it is off by more than ``CHECK_FACTOR * primal_tol * max(1, |row value|)``; a
    NaN anywhere is a violation. A solver that claims an optimum it does not have would
    otherwise become a wrong move that no failure count sees.
    """
    ns = bupper.size - A.shape[0]
    g = np.concatenate([y[:ns], A @ y])
    tol = CHECK_FACTOR * primal_tol
    with np.errstate(invalid="ignore"):
        over = np.maximum(g - bupper, blower - g) - tol * np.maximum(1.0, np.abs(g))
    return not bool(np.all(over <= 0.0))


#: ``"optimal"``: ``y`` is the optimum; ``"infeasible"``: the solver reports an empty
#: feasible set; ``"failed"``: anything else (error status, NaN, exception).
Status = Literal["optimal", "infeasible", "failed"]


@dataclass(frozen=True, eq=False)
class QPResult:
    """The answer of one solve.

    Attributes
    ----------
    status : {"optimal", "infeasible", "failed"}
    y : ndarray or None
        The optimum (``status == "optimal"`` only).
    lam : ndarray or None
        Signed multipliers of the ``n_simple + m`` rows, or None where the backend gives
        none (the explicit-law cache then learns nothing from this solve).
    exitflag : int
        The solver's own code (for messages and counts).
    backend : str
        Name of the backend that answered.
    """

    status: Status
    y: NDArray[np.float64] | None
    lam: NDArray[np.float64] | None
    exitflag: int
    backend: str

    @property
    def optimal(self) -> bool:
        """Whether ``y`` is the QP's optimum."""
        return self.status == "optimal"


class QPBackend(ABC):
    """A solver workspace for one parametric QP (see the module docstring)."""

    #: Registered name of the backend.
    name: str = "backend"

    def __init__(self, primal_tol: float) -> None:
        self.primal_tol = float(primal_tol)
        self._data: tuple[NDArray[np.float64], ...] | None = None
        self._n_simple = 0

    def setup(
        self,
        H: NDArray[np.float64],
        f: NDArray[np.float64],
        A: NDArray[np.float64],
        n_simple: int,
    ) -> None:
        """Store the constant data (the workspace itself is built at the first solve)."""
        self._data = (H, f, A)
        self._n_simple = int(n_simple)
        self.invalidate()

    @abstractmethod
    def solve(self, bupper: NDArray[np.float64], blower: NDArray[np.float64]) -> QPResult:
        """Solve with these bounds (never raises for a failed solve)."""

    @abstractmethod
    def invalidate(self) -> None:
        """Drop the solver's workspace (rebuilt at the next solve)."""

    def __getstate__(self) -> dict[str, Any]:
        """State for ``copy.deepcopy`` and ``pickle``: everything but the native workspace.

        Workspaces of compiled solvers do not pickle, so a copy rebuilds its workspace at
        its next solve. A warm-started workspace's answer depends (at rounding level) on
        the solves since its set-up, so by default the *original's* workspace is dropped
        too: both then continue from the same cold start and give the same bits, as a
        planner that copies an environment expects. A backend that can rebuild its warm
        state exactly overrides this and leaves the original alone
        (:class:`~encircle.tube.solvers.daqp_.DAQPBackend` replays its solves); a wrapper
        around another backend leaves the choice to it.
        """
        self.invalidate()
        state = dict(self.__dict__)
        self._drop_unpicklable(state)
        return state

    def _drop_unpicklable(self, state: dict[str, Any]) -> None:  # noqa: B027 (optional hook)
        """Remove the solver's native objects from a copy of ``__dict__`` (default: none)."""
