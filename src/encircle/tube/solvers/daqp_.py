"""DAQP (Arnström, Bemporad, Axehill, 2022), the tube's default backend.

A dual active-set solver for small dense QPs: the tube QP has at most a few dozen
variables, and DAQP's warm start from the previous active set makes a step's solve a few
microseconds. The workspace (``daqp.Model``) is set up once and updated in place with the
new bounds; it keeps views of the bound buffers it is given, so they are persistent.

A copy (``pickle``, ``copy.deepcopy``) cannot take the native workspace along, and a
warm-started workspace's answers depend, at rounding level, on the solves since its
set-up. The backend therefore records the bounds of those solves (up to
:data:`REPLAY_LIMIT`), and a copy replays them on a fresh workspace before its first own
solve: it then answers bit for bit as the original does, and the original keeps its
workspace. Past the limit (a tube solved at every step), copying drops the original's
workspace as well, and both continue from the same cold start (the rule of
:meth:`~encircle.tube.solvers.base.QPBackend.__getstate__`).
"""

from __future__ import annotations

from typing import Any

import daqp
import numpy as np
from numpy.typing import NDArray

from encircle.tube.solvers.base import QPBackend, QPResult, Status

__all__ = ["DAQPBackend", "REPLAY_LIMIT"]

#: Most solves since a workspace's set-up that a copy replays (see the module docstring);
#: explicit-law tubes solve only at a new active set, a few times an episode.
REPLAY_LIMIT = 64

_Bounds = tuple[NDArray[np.float64], NDArray[np.float64]]


class DAQPBackend(QPBackend):
    """The DAQP workspace of one tube QP (``primal_tol`` set explicitly)."""

    name = "daqp"

    def __init__(self, primal_tol: float) -> None:
        super().__init__(primal_tol)
        self._model: Any = None
        self._bu: NDArray[np.float64] | None = None
        self._bl: NDArray[np.float64] | None = None
        #: the bounds of the solves since the model's set-up (None: past REPLAY_LIMIT)
        self._history: list[_Bounds] | None = []
        #: solves a copy re-runs on a fresh model before its first own solve
        self._replay: list[_Bounds] = []

    def invalidate(self) -> None:
        """Drop the DAQP model; the next solve sets it up again."""
        self._model = None
        self._history = []
        self._replay = []

    def _drop_unpicklable(self, state: dict[str, Any]) -> None:
        state["_model"] = None

    def __getstate__(self) -> dict[str, Any]:
        """A copy that replays the solves since set-up (module docstring), else cold."""
        if self._replay:  # a copy that has not solved yet: its copies replay the same
            state = dict(self.__dict__)
            state["_model"] = None
            state["_replay"] = list(self._replay)
            return state
        history = self._history
        if self._model is None or history is None:
            return super().__getstate__()
        state = dict(self.__dict__)
        state["_model"] = None
        state["_replay"] = list(history)
        state["_history"] = list(history)
        return state

    def solve(self, bupper: NDArray[np.float64], blower: NDArray[np.float64]) -> QPResult:
        """Solve with these bounds, warm-started from the previous active set."""
        if self._replay:
            replay, self._replay = self._replay, []
            for bu, bl in replay:  # the original's solves, on a fresh model: its state
                self._solve(bu, bl)
        return self._solve(bupper, blower)

    def _solve(self, bupper: NDArray[np.float64], blower: NDArray[np.float64]) -> QPResult:
        if self._data is None:
            return QPResult("failed", None, None, -100, self.name)
        history = self._history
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
                history = self._history = []
            else:
                assert self._bu is not None and self._bl is not None
                self._bu[:] = bupper
                self._bl[:] = blower
                model.update(bupper=self._bu, blower=self._bl)
            if history is not None:
                if len(history) < REPLAY_LIMIT:
                    history.append((self._bu.copy(), self._bl.copy()))
                else:
                    self._history = None
            y, _, exitflag, info = model.solve()
            y = np.asarray(y, dtype=float)
            finite = y.shape == (self._data[0].shape[0],) and bool(np.isfinite(y).all())
        except Exception:  # a solver error of any kind is a failed solve
            self._model = None
            return QPResult("failed", None, None, -100, self.name)
        exitflag = int(exitflag)
        if exitflag >= 1 and finite:
            # (the answer is checked against the rows where it becomes a move, for every
            # backend: encircle.tube.controller._ask)
            return QPResult("optimal", y, np.asarray(info["lam"], dtype=float), exitflag, self.name)
        self._model = None  # a failed solve can leave the workspace in a bad state
        status: Status = "infeasible" if exitflag == -1 else "failed"
        return QPResult(status, None, None, exitflag, self.name)
