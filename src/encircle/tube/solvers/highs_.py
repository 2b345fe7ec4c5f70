"""HiGHS's active-set QP solver (``highspy``), the tube's second, exact backend.

The second backend answers whenever DAQP returns anything but "optimal" (issue 11), so
what it must be is *right* on the QPs where DAQP is not, not fast. Measured on the 434
tube QPs of the 49 guardian episodes (cross configuration and paper scenario, both norms,
rotations in 1 degree steps, ``widest-gap`` and ``random`` evaders, the formulation of
eq. (TMPCOp) with ``x - z_0 in S``) that contain the 255 QPs on which DAQP wrongly reports
infeasibility (a vertex of two faces 1e-6 rad apart: :mod:`encircle.tube.solvers.scaling`);
errors are relative to the optimum of the same active set solved in extended precision,
times are CPU time per solve on a loaded 2-core machine:

=====================  ===========================  ===========  =========================
backend                the 255 DAQP misfires        error of y   CPU time per solve
=====================  ===========================  ===========  =========================
HiGHS, this module     255 optimal                  5.0e-13      2.9 ms (box), 5.2 ms (disk)
HiGHS, its defaults    255 optimal                  6.2e-11      same (KKT residual 2e-5)
quadprog               245 optimal, 10 infeasible   3.0e-11      0.6 ms
Clarabel, tol 1e-10    255 optimal                  8.6e-6       21 ms
DAQP, primal 1e-10     255 infeasible               5.8e-15      0.07-0.13 ms
=====================  ===========================  ===========  =========================

quadprog, a Goldfarb-Idnani dual active-set method like DAQP, fails the same way on 10 of
them; Clarabel, an interior-point method, stops ~1e-6 short of the active faces (and at
tolerances 1e-12 reports 60 of them only "almost solved"). HiGHS's primal active-set
method (``solver="qpasm"``) solved all, with multipliers that agree with the
extended-precision ones to 2e-11; it is actively maintained (MIT licence). It is slow for
a per-step solver, which it is not: it answers only DAQP's misses.

Settings, each chosen for exactness: no presolve (it would reformulate the rows whose
multipliers are returned), no Hessian regularisation (HiGHS adds 1e-7 by default, which
moves the optimum by ~1e-10 and leaves a stationarity residual of ~1e-5 in the
multipliers), feasibility tolerances at the backend's ``primal_tol`` (HiGHS accepts no
smaller value than 1e-10), one thread (a tiny QP gains nothing from a task pool, and its
start-up costs a few hundred microseconds). No hot
start: each solve starts from the same empty state, so an answer depends only on the QP
(bit for bit across copies and restarts). The workspace (``Highs`` object) keeps the model
between solves; only the bounds change. The pybind11 core class is used instead of
``highspy.Highs``, whose constructor prints a banner to standard output. Needs highspy
1.14 or newer (older versions lack ``solver="qpasm"`` or ``qp_regularization_value``; the
workspace then fails every solve rather than solve inexactly).
"""

from __future__ import annotations

from typing import Any

import highspy
import numpy as np
from numpy.typing import NDArray

from encircle.tube.solvers.base import QPBackend, QPResult, Status, violates_rows

__all__ = ["HiGHSBackend", "HIGHS_MIN_TOL"]

#: The smallest feasibility tolerance HiGHS accepts (its options' documented range).
HIGHS_MIN_TOL = 1e-10

#: Iteration cap of the active-set method: the tube QP has at most a few hundred rows, so
#: this is reached only by a solver that cycles; it then reports a failed solve.
_QP_ITERATION_LIMIT = 100_000


#: ``highspy.Highs`` prints a banner when constructed; its pybind11 base does not.
_HighsCore: Any = getattr(getattr(highspy, "_core", None), "_Highs", highspy.Highs)
_INF = float(highspy.kHighsInf)
_OPTIMAL = highspy.HighsModelStatus.kOptimal
_INFEASIBLE = highspy.HighsModelStatus.kInfeasible


class HiGHSBackend(QPBackend):
    """The HiGHS workspace of one tube QP (see the module docstring).

    Parameters
    ----------
    primal_tol : float
        Primal and dual feasibility tolerance (raised to :data:`HIGHS_MIN_TOL` if below).
    """

    name = "highs"

    def __init__(self, primal_tol: float) -> None:
        super().__init__(primal_tol)
        self._highs: Any = None
        self._n = 0

    def invalidate(self) -> None:
        """Drop the HiGHS object; the next solve builds it again."""
        self._highs = None

    def _drop_unpicklable(self, state: dict[str, Any]) -> None:
        state["_highs"] = None

    def _build(self) -> Any:
        """A HiGHS object holding the QP with every bound absent."""
        assert self._data is not None
        H, f, A = self._data
        n, m = H.shape[0], A.shape[0]
        tol = max(self.primal_tol, HIGHS_MIN_TOL)
        h = _HighsCore()
        for key, value in (
            ("output_flag", False),
            ("threads", 1),
            ("presolve", "off"),
            ("solver", "qpasm"),
            ("qp_regularization_value", 0.0),
            ("primal_feasibility_tolerance", tol),
            ("dual_feasibility_tolerance", tol),
            ("qp_iteration_limit", _QP_ITERATION_LIMIT),
        ):
            if h.setOptionValue(key, value) != highspy.HighsStatus.kOk:
                # an older HiGHS (before 1.14) lacks the option: solving without it would
                # not be exact, so every solve of this workspace fails instead
                raise RuntimeError(f"HiGHS rejects option {key}={value!r}")
        lp = highspy.HighsLp()
        lp.num_col_, lp.num_row_ = n, m
        lp.col_cost_ = np.array(f, dtype=float)
        lp.col_lower_, lp.col_upper_ = np.full(n, -_INF), np.full(n, _INF)
        lp.row_lower_, lp.row_upper_ = np.full(m, -_INF), np.full(m, _INF)
        # column-wise (CSC) constraint matrix, dense columns: the rows are few and short
        Ad = np.asarray(A, dtype=float)
        nz = Ad != 0.0
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = np.concatenate([[0], np.cumsum(nz.sum(axis=0))]).astype(np.int32)
        lp.a_matrix_.index_ = np.nonzero(nz.T)[1].astype(np.int32)
        lp.a_matrix_.value_ = Ad.T[nz.T]
        # the lower triangle of H, column-wise
        L = np.tril(np.asarray(H, dtype=float))
        lnz = L != 0.0
        hess = highspy.HighsHessian()
        hess.dim_ = n
        hess.format_ = highspy.HessianFormat.kTriangular
        hess.start_ = np.concatenate([[0], np.cumsum(lnz.sum(axis=0))]).astype(np.int32)
        hess.index_ = np.nonzero(lnz.T)[1].astype(np.int32)
        hess.value_ = L.T[lnz.T]
        model = highspy.HighsModel()
        model.lp_ = lp
        model.hessian_ = hess
        h.passModel(model)
        self._n = n
        self._cols = np.arange(self._n_simple, dtype=np.int32)
        self._rows = np.arange(m, dtype=np.int32)
        return h

    def solve(self, bupper: NDArray[np.float64], blower: NDArray[np.float64]) -> QPResult:
        """Solve with these bounds, from HiGHS's cold start.

        Exit flags: HiGHS's model status (7 optimal, 8 infeasible, ...), or -100 (an
        exception), -101 (bounds of the wrong length), -102 (NaN bounds), -103 (an optimum
        that violates a row by more than ten tolerances).
        """
        if self._data is None:
            return QPResult("failed", None, None, -100, self.name)
        ns = self._n_simple
        try:
            h = self._highs
            if h is None:
                h = self._highs = self._build()
            bu = np.asarray(bupper, dtype=float)
            bl = np.asarray(blower, dtype=float)
            m = self._rows.size
            if bu.shape != (ns + m,) or bl.shape != (ns + m,):
                return QPResult("failed", None, None, -101, self.name)
            if np.isnan(bu).any() or np.isnan(bl).any():  # HiGHS would read NaN as absent
                return QPResult("failed", None, None, -102, self.name)
            bu = np.where(bu >= _INF, _INF, bu)
            bl = np.where(bl <= -_INF, -_INF, bl)
            if ns:
                h.changeColsBounds(ns, self._cols, bl[:ns], bu[:ns])
            if m:
                h.changeRowsBounds(m, self._rows, bl[ns:], bu[ns:])
            h.run()
            status = h.getModelStatus()
            if status != _OPTIMAL:
                self._highs = None
                kind: Status = "infeasible" if status == _INFEASIBLE else "failed"
                return QPResult(kind, None, None, int(status), self.name)
            sol = h.getSolution()
            y = np.array(sol.col_value, dtype=float)
            # HiGHS's duals are the gradient's components along the rows (c + Hy = A'lam_H
            # + z): the opposite of the signed multipliers of QPResult (H y + f + G'lam = 0)
            lam = -np.concatenate([np.asarray(sol.col_dual, dtype=float)[:ns], sol.row_dual])
        except Exception:  # a solver error of any kind is a failed solve
            self._highs = None
            return QPResult("failed", None, None, -100, self.name)
        if y.shape != (self._n,) or not (np.isfinite(y).all() and np.isfinite(lam).all()):
            self._highs = None
            return QPResult("failed", None, None, int(status), self.name)
        # the answer is checked, not trusted: every row within CHECK_FACTOR tolerances
        _, _, A = self._data
        if violates_rows(y, A, bu, bl, max(self.primal_tol, HIGHS_MIN_TOL)):
            self._highs = None
            return QPResult("failed", None, None, -103, self.name)
        return QPResult("optimal", y, lam, int(status), self.name)
