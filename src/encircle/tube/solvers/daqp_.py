"""DAQP (Arnström, Bemporad, Axehill, 2022), the tube's default backend.

A dual active-set solver for small dense QPs: the tube QP has at most a few dozen
variables, and DAQP's warm start from the previous active set makes a step's solve a few
microseconds. The workspace (``daqp.Model``) is set up once and updated in place with the
new bounds; it keeps views of the bound buffers it is given, so they are persistent.
"""

from __future__ import annotations

from typing import Any

import daqp
import numpy as np
from numpy.typing import NDArray

from encircle.tube.solvers.base import QPBackend, QPResult, Status

__all__ = ["DAQPBackend"]


class DAQPBackend(QPBackend):
    """The DAQP workspace of one tube QP (``primal_tol`` set explicitly)."""

    name = "daqp"

    def __init__(self, primal_tol: float) -> None:
        super().__init__(primal_tol)
        self._model: Any = None
        self._bu: NDArray[np.float64] | None = None
        self._bl: NDArray[np.float64] | None = None

    def invalidate(self) -> None:
        """Drop the DAQP model; the next solve sets it up again."""
        self._model = None

    def _drop_unpicklable(self, state: dict[str, Any]) -> None:
        state["_model"] = None

    def solve(self, bupper: NDArray[np.float64], blower: NDArray[np.float64]) -> QPResult:
        """Solve with these bounds, warm-started from the previous active set."""
        if self._data is None:
            return QPResult("failed", None, None, -100, self.name)
        try:
            model = self._model
            if model is None:
                H, f, A = self._data
                # persistent bound buffers: DAQP keeps views of its inputs
                self._bu, self._bl = np.array(bupper, dtype=float), np.array(blower, dtype=float)
                model = daqp.Model()
                model.setup(H, f, A, self._bu, self._bl, np.zeros(self._bu.size, dtype=np.int32))
                model.settings = {"primal_tol": self.primal_tol}
                self._model = model
            else:
                assert self._bu is not None and self._bl is not None
                self._bu[:] = bupper
                self._bl[:] = blower
                model.update(bupper=self._bu, blower=self._bl)
            y, _, exitflag, info = model.solve()
            y = np.asarray(y, dtype=float)
            finite = y.shape == (self._data[0].shape[0],) and bool(np.isfinite(y).all())
        except Exception:  # a solver error of any kind is a failed solve
            self._model = None
            return QPResult("failed", None, None, -100, self.name)
        exitflag = int(exitflag)
        if exitflag >= 1 and finite:
            return QPResult("optimal", y, np.asarray(info["lam"], dtype=float), exitflag, self.name)
        self._model = None  # a failed solve can leave the workspace in a bad state
        status: Status = "infeasible" if exitflag == -1 else "failed"
        return QPResult(status, None, None, exitflag, self.name)
