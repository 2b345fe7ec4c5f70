"""The tube QP of one sector solved for many states per call (the batched evaluator).

Every answer is a certified explicit law of :mod:`encircle.tube.explicit` or the QP
backend's solution (:mod:`encircle.tube.solvers`); see :class:`TubeBatch`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle.errors import SolverError, ValidationError
from encircle.tube.controller import SectorTube
from encircle.tube.explicit import PRIMAL_TOL, LawCache
from encircle.tube.solvers import make_backend

__all__ = ["BatchSolution", "TubeBatch"]

_INT = np.intp


@dataclass(frozen=True, eq=False)
class BatchSolution:
    """Solutions of many tube QPs of one sector.

    Attributes
    ----------
    u : ndarray, shape (B, 2)
        The inputs ``u = v_0 + z_0 - x`` (eq. rtmpc_ctrl_law), projected onto ``U`` (a
        change of rounding size only, as in :meth:`encircle.tube.SectorTube.control`).
    y : ndarray, shape (B, n)
        The condensed QP optima ``(z_0, v_0, ..., v_{K-1})`` (slack mode) or ``z_0``.
    region : ndarray of int, shape (B,)
        Index of the law that answered (or of the law cached from the solver's answer),
        -1 where none. Pass it back as ``hint`` at the next step.
    solver : ndarray of bool, shape (B,)
        Where DAQP was called (a miss of the cache); its answer is used there.
    feasible : ndarray of bool, shape (B,)
        False where the QP is infeasible (``u`` and ``y`` are NaN there).
    """

    u: NDArray[np.float64]
    y: NDArray[np.float64]
    region: NDArray[np.intp]
    solver: NDArray[np.bool_]
    feasible: NDArray[np.bool_]

    @property
    def hit_rate(self) -> float:
        """Fraction of the QPs answered by a cached law."""
        return float(1.0 - self.solver.mean()) if self.solver.size else 1.0


class TubeBatch:
    """The tube QP of one sector solved for many states per call, exactly.

    Every answer is either a cached explicit law whose optimality certificate holds at
    that state, or DAQP's solution (a miss, whose active set is then cached). Nothing is
    interpolated or guessed.

    Parameters
    ----------
    tube : SectorTube
        The sector's controller; its QP data (built once) are shared, not its state.
    max_regions : int
        Capacity of the law cache.

    Notes
    -----
    A call certifies the hinted laws first (one vectorised pass per distinct hint), then
    tries the cached laws on the remaining states, most used first; each law costs a few
    vector operations per pruned certificate row over the states still open. Misses are
    solved one at a time, and each new law is tried at once on every open state, so a cold
    batch costs one solve per *region* met, not per state. Infeasible states are always
    misses (DAQP decides them).
    """

    def __init__(self, tube: SectorTube, max_regions: int = 4096) -> None:
        self.tube = tube
        self.qp = qp = tube.parametric_qp
        self.cache = LawCache(qp, max_regions=max_regions, domain=tube.law_domain)
        self._uses = np.zeros(0, dtype=np.int64)
        # writable copies for the backend (DAQP's setup takes writable buffers)
        self._H, self._f = qp.H.copy(), qp.f.copy()
        self._A = qp.G[qp.n_simple :].copy()
        self._bu, self._bl = qp.bu0.copy(), qp.bl0.copy()
        self._backend = make_backend(tube.solver, PRIMAL_TOL)
        self._backend.setup(self._H, self._f, self._A, qp.n_simple)
        self._slack = tube.mode == "slack"
        self._disk = tube.U.norm == "2"
        self._r = float(tube.U.radius)

    # -- the exact fallback ------------------------------------------------------------
    def _solve_one(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64] | None, int]:
        """The QP backend at ``x``: ``(y or None if infeasible, law index or -1)``."""
        bu, bl = self._bu, self._bl
        bu[:], bl[:] = self.qp.bounds(x)
        res = self._backend.solve(bu, bl)
        self.cache.misses += 1
        if not res.optimal:
            if res.status == "infeasible":  # infeasible: a result, not an error
                return None, -1
            raise SolverError(
                f"{res.backend} failed on the tube QP at x={x.tolist()} (exit {res.exitflag})"
            )
        y = res.y
        assert y is not None and res.lam is not None
        return np.array(y, dtype=float), self.cache.add(res.lam, x, y)

    # -- batched evaluation ------------------------------------------------------------
    def solve(self, states: ArrayLike, hint: ArrayLike | None = None) -> BatchSolution:
        """Solve the sector's tube QP at every state.

        Parameters
        ----------
        states : array_like, shape (B, 2)
            Relative states ``x = p - e``.
        hint : array_like of int, shape (B,), optional
            A law index per state to try first (e.g. ``region`` of the previous step);
            -1 for none.

        Returns
        -------
        BatchSolution

        Raises
        ------
        ValidationError
            Bad shapes or non-finite states, or a hint out of range.
        SolverError
            DAQP failed for a reason other than infeasibility.
        """
        X = np.asarray(states, dtype=float)
        if X.ndim != 2 or X.shape[1] != 2:
            raise ValidationError(f"states must have shape (B, 2), got shape {X.shape}")
        if not np.all(np.isfinite(X)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(X), axis=1))[0])
            raise ValidationError(f"states must be finite, got states[{bad}] = {X[bad].tolist()}")
        B = X.shape[0]
        cache = self.cache
        X0 = np.ascontiguousarray(X[:, 0])
        X1 = np.ascontiguousarray(X[:, 1])
        region = np.full(B, -1, dtype=_INT)
        if hint is not None:
            h = np.asarray(hint)
            if h.shape != (B,) or not (h.size == 0 or np.issubdtype(h.dtype, np.integer)):
                raise ValidationError(
                    f"hint must be {B} integers (one per state), got shape {h.shape}, "
                    f"dtype {h.dtype}"
                )
            if np.any((h < -1) | (h >= cache.n_regions)):
                raise ValidationError(
                    f"hint entries must be in [-1, {cache.n_regions}), got "
                    f"min {int(h.min())}, max {int(h.max())}"
                )
            for r, idx in _groups(h.astype(_INT)):
                ok = cache.certify_many(r, X0[idx], X1[idx])
                region[idx[ok]] = r
        self._grow_uses()
        todo = np.flatnonzero(region < 0)
        for r in np.argsort(-self._uses, kind="stable").tolist():
            if todo.size == 0:
                break
            ok = cache.certify_many(r, X0[todo], X1[todo])
            region[todo[ok]] = r
            todo = todo[~ok]
        Y = np.empty((B, cache.n_vars))
        solver = np.zeros(B, dtype=bool)
        feasible = np.ones(B, dtype=bool)
        todo = np.flatnonzero(region < 0)
        while todo.size:
            j = int(todo[0])
            solver[j] = True
            y, r = self._solve_one(X[j])
            rest = todo[1:]
            if y is None:
                feasible[j] = False
                Y[j] = np.nan
            else:
                Y[j] = y
                region[j] = r
                if r >= 0 and rest.size:
                    ok = cache.certify_many(r, X0[rest], X1[rest])
                    region[rest[ok]] = r
                    rest = rest[~ok]
            todo = rest
        self._grow_uses()
        law_rows = np.flatnonzero((region >= 0) & ~solver)
        if law_rows.size:
            # laws evaluated group by group into one contiguous block, scattered once
            order = law_rows[np.argsort(region[law_rows], kind="stable")]
            Xs0, Xs1 = X0[order], X1[order]
            Ys = np.empty((order.size, cache.n_vars))
            labs, starts = np.unique(region[order], return_index=True)
            ends = [*starts[1:].tolist(), order.size]
            for r, a, b in zip(labs.tolist(), starts.tolist(), ends, strict=True):
                cache.evaluate_into(r, Xs0[a:b], Xs1[a:b], Ys[a:b])
                self._uses[r] += b - a
            Y[order] = Ys
        cache.hits += int(law_rows.size)
        return BatchSolution(self._inputs(X, Y), Y, region, solver, feasible)

    def _grow_uses(self) -> None:
        R = self.cache.n_regions
        if self._uses.size < R:
            self._uses = np.concatenate([self._uses, np.zeros(R - self._uses.size, np.int64)])

    def _inputs(self, X: NDArray[np.float64], Y: NDArray[np.float64]) -> NDArray[np.float64]:
        """``u = v_0 + z_0 - x`` projected onto ``U`` (rounding only), row-wise.

        The same operations, in the same order, as :meth:`encircle.tube.SectorTube.control`.
        """
        if self._slack:
            u0 = (Y[:, 2] + Y[:, 0]) - X[:, 0]
            u1 = (Y[:, 3] + Y[:, 1]) - X[:, 1]
        else:
            u0 = (0.0 + Y[:, 0]) - X[:, 0]
            u1 = (0.0 + Y[:, 1]) - X[:, 1]
        r = self._r
        if self._disk:
            n2 = u0 * u0 + u1 * u1
            with np.errstate(invalid="ignore"):
                out = np.flatnonzero(n2 > r * r)
            f = r / np.sqrt(n2[out])
            u0[out] *= f
            u1[out] *= f
        else:
            u0 = np.where(u0 > r, r, np.where(u0 < -r, -r, u0))
            u1 = np.where(u1 > r, r, np.where(u1 < -r, -r, u1))
        return np.column_stack([u0, u1])

    def __repr__(self) -> str:
        return (
            f"TubeBatch(mode={self.tube.mode!r}, K={self.tube.K}, "
            f"regions={self.cache.n_regions}, hits={self.cache.hits}, "
            f"misses={self.cache.misses})"
        )


def _groups(
    labels: NDArray[np.intp], subset: NDArray[np.intp] | None = None
) -> list[tuple[int, NDArray[np.intp]]]:
    """``(label, indices)`` for each label >= 0 among ``labels[subset]`` (all by default)."""
    idx = np.flatnonzero(labels >= 0) if subset is None else subset[labels[subset] >= 0]
    if idx.size == 0:
        return []
    order = idx[np.argsort(labels[idx], kind="stable")]
    labs, starts = np.unique(labels[order], return_index=True)
    ends = [*starts[1:].tolist(), order.size]
    return [(int(g), order[a:b]) for g, a, b in zip(labs, starts.tolist(), ends, strict=True)]
