"""Conditioning of the tube QP: row scaling, and the certificate behind "infeasible".

Row scaling
-----------
:func:`scale_rows` divides every row of the general constraints (and its bounds) by its
infinity or 2 norm; :class:`ScaledBackend` wraps any backend with it, so that its results
and multipliers are in the original scaling (``lam = lam_s / d``). The simple bounds are not
scaled (they are rows of the identity already, and must stay so to remain simple bounds).

Why DAQP calls feasible tube QPs infeasible, and what fixes it
--------------------------------------------------------------
On the cross configuration (pursuers at (+-100, 0), (0, +-100), evader at the origin, box
norm) the EGP puts a sector boundary ``delta = 1e-6`` rad from the x axis, so the sector's
face ``a . z_0 <= b`` and the face ``z_0[1] <= x[1] + r`` of the error box are 1e-6 rad
apart. Where the optimum is a vertex that has *both* active (all 255 misfires measured on
the cross configuration and the paper scenario rotated in 1 degree steps, both norms), the
pivot of the second of them in DAQP's factorisation is ``1 - cos^2 = 1e-12`` (the smallest
squared singular value of the active rows is 3.8e-14), below DAQP's singularity tolerance
``sing_tol = 3.7e-11``. DAQP then treats the constraint as linearly dependent on the
active set, finds no constraint to drop along the singular direction, and concludes
infeasibility, which is a valid conclusion only for *exactly* dependent rows. The feasible
set is a sliver, but not empty: its Chebyshev radius is 5e-8 (half the tube's margin
``eps = 1e-7``).

* **Not row scaling.** DAQP normalises the rows of ``M = G R^{-1}`` itself, and ``M`` does
  not change under any change of variables, so no diagonal (or other linear)
  preconditioning can change the pivots: DAQP behind :class:`ScaledBackend` fails on the
  same QPs (tested).
* **Not its tolerances.** ``primal_tol``, ``dual_tol``, ``zero_tol``, ``pivot_tol``,
  ``progress_tol``, ``cycle_tol``, ``iter_limit``, ``eps_prox``, ``refactor_tol``,
  ``eq_reduction`` and ``presolve`` change nothing on these QPs. ``sing_tol <= 1e-14`` lets
  DAQP factor the pair, but then it still calls 99 of the 255 infeasible and loses 7 digits
  of the optimum on the others (relative error 4.5e-8, i.e. 4.5e-6 at distances of 100,
  far above the tube's margin); ``sing_tol = 0`` returns NaN. DAQP's settings stay as
  they are.
* **Near-parallel rows are the cause**, and they are part of the problem (the angle between
  two faces in the metric of ``H`` is invariant), so the fix is at the level of the answer:
  :class:`CertifiedBackend` passes on an "infeasible" only when an LP confirms that no
  point satisfies every row to within ``primal_tol``; otherwise the answer becomes
  "failed" (keeping the solver's exit flag), and the tube's second backend answers.

The certificate (:class:`MarginLP`) computes the *margin* of the feasible set,

    t* = max { t <= 1 : a_i . y + t ||a_i|| <= bu_i,  a_i . y - t ||a_i|| >= bl_i },

the radius of the largest ball inside it (negative: the largest violation that no point
can avoid, in the same units), with HiGHS's simplex method where ``highspy`` imports and
with :func:`scipy.optimize.linprog` otherwise. The point it returns is checked: the answer
is "not empty" exactly when that point violates no row by more than ``primal_tol``.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle.errors import ValidationError
from encircle.tube.solvers.base import QPBackend, QPResult

__all__ = [
    "RowNorm",
    "scale_rows",
    "ScaledBackend",
    "MarginLP",
    "feasibility_margin",
    "CertifiedBackend",
]

#: The norm each row is divided by.
RowNorm = Literal["inf", "2"]

#: Cap of the margin LP's ``t`` (keeps the LP bounded; any margin above it is "wide").
MARGIN_CAP = 1.0

#: Feasibility tolerances of the margin LP: the smallest HiGHS accepts. At HiGHS's default
#: (1e-7) the simplex method stops at points whose margin is off by ~6e-8, which is the
#: size of the tube's margin itself (measured: -9.5e-9 reported for a true 5e-8).
_LP_TOL = 1e-10


def _as_matrix(A: ArrayLike) -> NDArray[np.float64]:
    try:
        a = np.array(A, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"A must be a 2-D array of numbers, got {type(A).__name__}") from exc
    if a.ndim != 2 or not np.all(np.isfinite(a)):
        raise ValidationError(f"A must be a finite 2-D array, got shape {a.shape}")
    return a


def _bounds_pair(
    bupper: ArrayLike, blower: ArrayLike, size: int | None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    bu = np.array(bupper, dtype=float)
    bl = np.array(blower, dtype=float)
    for name, b in (("bupper", bu), ("blower", bl)):
        if b.ndim != 1 or np.isnan(b).any():
            raise ValidationError(f"{name} must be a 1-D array without NaN, got shape {b.shape}")
    if bu.shape != bl.shape:
        raise ValidationError(f"bupper and blower differ in length: {bu.size} and {bl.size}")
    if size is not None and bu.size != size:
        raise ValidationError(f"bupper must have n_simple + m = {size} entries, got {bu.size}")
    return bu, bl


def scale_rows(
    A: ArrayLike, bupper: ArrayLike, blower: ArrayLike, *, norm: RowNorm = "inf"
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Divide every general constraint row, and its bounds, by the row's norm.

    The problem is in DAQP's form ``blower <= [y[:n_simple]; A y] <= bupper``, so the
    bounds have ``n_simple + m`` entries for ``m`` rows of ``A`` (``n_simple`` is read off
    the lengths). Simple bounds are left as they are (factor 1); so are all-zero rows.
    Infinite bounds stay infinite.

    Parameters
    ----------
    A : array_like, shape (m, n)
        The general constraint rows.
    bupper, blower : array_like, shape (n_simple + m,)
        Upper and lower bounds (infinite entries: absent sides).
    norm : {"inf", "2"}
        The row norm to divide by.

    Returns
    -------
    A_s : ndarray, shape (m, n)
        ``A`` with unit rows (in ``norm``).
    bu_s, bl_s : ndarray, shape (n_simple + m,)
        The bounds divided by the same factors.
    d : ndarray, shape (n_simple + m,)
        The factors (1 for the simple bounds): the scaled problem's multipliers map back as
        ``lam = lam_s / d``.

    Raises
    ------
    ValidationError
        If ``A`` is not a finite matrix, the bounds are not vectors of one length at least
        ``m``, or ``norm`` is not ``"inf"`` or ``"2"``.
    """
    a = _as_matrix(A)
    if norm not in ("inf", "2"):
        raise ValidationError(f"norm must be 'inf' or '2', got {norm!r}")
    bu, bl = _bounds_pair(bupper, blower, None)
    m = a.shape[0]
    if bu.size < m:
        raise ValidationError(f"bupper has {bu.size} entries, fewer than the m = {m} rows of A")
    ns = bu.size - m
    r = np.abs(a).max(axis=1, initial=0.0) if norm == "inf" else np.linalg.norm(a, axis=1)
    r = np.where(r > 0.0, r, 1.0)
    d = np.concatenate([np.ones(ns), r])
    return a / r[:, None], bu / d, bl / d, d


class ScaledBackend(QPBackend):
    """A backend solving the row-scaled QP (:func:`scale_rows`), answering in the original.

    The scaled rows are computed once at :meth:`setup`; each solve divides the bounds by
    the same factors and maps the multipliers back (``lam = lam_s / d``). ``y`` is the same
    problem's optimum. The inner backend's ``primal_tol`` applies to the scaled rows, i.e.
    to row ``i`` of the original with ``d_i`` times that tolerance.

    Parameters
    ----------
    inner : QPBackend
        The backend that solves the scaled problem.
    norm : {"inf", "2"}
        Row norm (default ``"inf"``).
    """

    def __init__(self, inner: QPBackend, norm: RowNorm = "inf") -> None:
        if not isinstance(inner, QPBackend):
            raise ValidationError(f"inner must be a QPBackend, got {type(inner).__name__}")
        if norm not in ("inf", "2"):
            raise ValidationError(f"norm must be 'inf' or '2', got {norm!r}")
        super().__init__(inner.primal_tol)
        self.inner = inner
        self.norm: RowNorm = norm
        self.name = f"scaled-{inner.name}"
        self._d: NDArray[np.float64] | None = None

    def setup(
        self,
        H: NDArray[np.float64],
        f: NDArray[np.float64],
        A: NDArray[np.float64],
        n_simple: int,
    ) -> None:
        """Scale ``A``'s rows once and set the inner backend up with them."""
        a = _as_matrix(A)
        ns = int(n_simple)
        ones = np.ones(ns + a.shape[0])
        A_s, _, _, d = scale_rows(a, ones, -ones, norm=self.norm)
        self._d = d
        super().setup(H, f, A, ns)
        self.inner.setup(H, f, A_s, ns)

    def invalidate(self) -> None:
        """Drop the inner backend's workspace."""
        self.inner.invalidate()

    def __getstate__(self) -> dict[str, Any]:
        """Everything; the inner backend's own pickling decides about its workspace."""
        return dict(self.__dict__)

    def solve(self, bupper: NDArray[np.float64], blower: NDArray[np.float64]) -> QPResult:
        """Solve the scaled problem; ``y`` and the multipliers in the original scaling."""
        d = self._d
        if d is None or np.shape(bupper) != d.shape or np.shape(blower) != d.shape:
            return QPResult("failed", None, None, -101, self.name)
        if np.isnan(bupper).any() or np.isnan(blower).any():
            return QPResult("failed", None, None, -102, self.name)
        res = self.inner.solve(np.asarray(bupper, dtype=float) / d, np.asarray(blower) / d)
        lam = None if res.lam is None else res.lam / d
        return QPResult(res.status, res.y, lam, res.exitflag, res.backend)


class MarginLP:
    """The margin of ``{y : blower <= [y[:n_simple]; A y] <= bupper}`` (module docstring).

    A workspace like a backend's: the rows are fixed at construction, each call passes the
    bounds. Rows with zero norm are checked directly (``blower <= 0 <= bupper``).

    Parameters
    ----------
    A : array_like, shape (m, n)
        General constraint rows.
    n_simple : int
        Number of simple bounds (rows of the identity before ``A``).
    engine : {"auto", "highs", "scipy"}
        ``"highs"``: a persistent ``highspy`` LP (about 0.3 ms a call); ``"scipy"``:
        :func:`scipy.optimize.linprog` (several ms); ``"auto"``: the first where it imports.

    Raises
    ------
    ValidationError
        For a non-finite ``A``, ``n_simple`` outside ``[0, n]`` or an unknown ``engine``.
    """

    def __init__(self, A: ArrayLike, n_simple: int, engine: str = "auto") -> None:
        a = _as_matrix(A)
        n = a.shape[1]
        if isinstance(n_simple, bool) or not 0 <= int(n_simple) <= n:
            raise ValidationError(f"n_simple must be in [0, {n}], got {n_simple!r}")
        if engine not in ("auto", "highs", "scipy"):
            raise ValidationError(f"engine must be 'auto', 'highs' or 'scipy', got {engine!r}")
        ns = int(n_simple)
        G = np.vstack([np.eye(ns, n), a])
        # row norms without overflow for rows of entries near the float limit: scale each row
        # by its largest entry first (exact for the zero rows, which stay zero)
        peak = np.abs(G).max(axis=1)
        safe = np.where(peak > 0.0, peak, 1.0)
        norms = peak * np.linalg.norm(G / safe[:, None], axis=1)
        self._zero = np.flatnonzero(norms == 0.0)
        keep = np.flatnonzero(norms > 0.0)
        self._keep = keep
        self._norms = norms[keep]
        self._G = G[keep] / self._norms[:, None]
        self.n = n
        self.size = G.shape[0]
        if engine == "auto":
            try:
                import highspy  # noqa: F401

                engine = "highs"
            except ImportError:
                engine = "scipy"
        self.engine = engine
        self._highs: Any = None

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_highs"] = None
        return state

    def margin(
        self, bupper: ArrayLike, blower: ArrayLike
    ) -> tuple[float, NDArray[np.float64] | None]:
        """``(t, y)``: the margin and a point that attains it.

        ``t`` is the margin of ``y`` *as computed here* from the rows (a lower bound on the
        true margin, which the LP's optimum attains to its accuracy), capped at
        :data:`MARGIN_CAP`; NaN (and ``y`` None) if the LP fails: nothing is certified.

        Raises
        ------
        ValidationError
            If the bounds do not have ``n_simple + m`` entries or contain NaN.
        """
        bu, bl = _bounds_pair(bupper, blower, self.size)
        k = self._keep
        up, lo = bu[k] / self._norms, bl[k] / self._norms
        y = self._solve_lp(up, lo)
        if y is None:
            return math.nan, None
        g = self._G @ y
        with np.errstate(invalid="ignore"):  # inf - inf cannot occur: y is finite
            t = min(
                float(np.min(up - g, initial=MARGIN_CAP)), float(np.min(g - lo, initial=MARGIN_CAP))
            )
        z = self._zero
        if z.size:  # a zero row is satisfied by every point or by none
            violation = max(float(np.max(bl[z])), -float(np.min(bu[z])))
            if violation > 0.0:
                t = min(t, -violation)
        return min(t, MARGIN_CAP), y

    def _solve_lp(
        self, up: NDArray[np.float64], lo: NDArray[np.float64]
    ) -> NDArray[np.float64] | None:
        try:
            if self.engine == "highs":
                return self._solve_highs(up, lo)
            return self._solve_scipy(up, lo)
        except Exception:  # a failed LP certifies nothing
            self._highs = None
            return None

    def _solve_scipy(
        self, up: NDArray[np.float64], lo: NDArray[np.float64]
    ) -> NDArray[np.float64] | None:
        from scipy.optimize import linprog

        G, n = self._G, self.n
        fu, fl = np.isfinite(up), np.isfinite(lo)
        A_ub = np.vstack(
            [
                np.hstack([G[fu], np.ones((fu.sum(), 1))]),
                np.hstack([-G[fl], np.ones((fl.sum(), 1))]),
            ]
        )
        b_ub = np.concatenate([up[fu], -lo[fl]])
        c = np.zeros(n + 1)
        c[-1] = -1.0
        bounds = [(None, None)] * n + [(None, MARGIN_CAP)]
        options = {"primal_feasibility_tolerance": _LP_TOL, "dual_feasibility_tolerance": _LP_TOL}
        res = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs", options=options)
        if res.status != 0 or res.x is None:
            return None
        return np.asarray(res.x[:n], dtype=float)

    def _solve_highs(
        self, up: NDArray[np.float64], lo: NDArray[np.float64]
    ) -> NDArray[np.float64] | None:
        import highspy

        inf = float(highspy.kHighsInf)
        h = self._highs
        m, n = self._G.shape
        if h is None:
            core: Any = getattr(getattr(highspy, "_core", None), "_Highs", highspy.Highs)
            h = core()
            for key, value in (
                ("output_flag", False),
                ("threads", 1),
                ("presolve", "off"),
                ("primal_feasibility_tolerance", _LP_TOL),
                ("dual_feasibility_tolerance", _LP_TOL),
            ):
                if h.setOptionValue(key, value) != highspy.HighsStatus.kOk:
                    raise RuntimeError(f"HiGHS rejects option {key}={value!r}")
            # rows [G  1] y <= up and [G -1] y >= lo; columns y (free) and t <= MARGIN_CAP
            M = np.vstack(
                [np.hstack([self._G, np.ones((m, 1))]), np.hstack([self._G, -np.ones((m, 1))])]
            )
            nz = M != 0.0
            lp = highspy.HighsLp()
            lp.num_col_, lp.num_row_ = n + 1, 2 * m
            lp.col_cost_ = np.concatenate([np.zeros(n), [-1.0]])
            lp.col_lower_ = np.full(n + 1, -inf)
            lp.col_upper_ = np.concatenate([np.full(n, inf), [MARGIN_CAP]])
            lp.row_lower_, lp.row_upper_ = np.full(2 * m, -inf), np.full(2 * m, inf)
            lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
            lp.a_matrix_.start_ = np.concatenate([[0], np.cumsum(nz.sum(axis=0))]).astype(np.int32)
            lp.a_matrix_.index_ = np.nonzero(nz.T)[1].astype(np.int32)
            lp.a_matrix_.value_ = M.T[nz.T]
            h.passModel(lp)
            self._rows = np.arange(2 * m, dtype=np.int32)
            self._highs = h
        rl = np.concatenate([np.full(m, -inf), np.where(np.isfinite(lo), lo, -inf)])
        ru = np.concatenate([np.where(np.isfinite(up), up, inf), np.full(m, inf)])
        h.changeRowsBounds(2 * m, self._rows, rl, ru)
        h.run()
        if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            self._highs = None
            return None
        return np.array(h.getSolution().col_value, dtype=float)[:n]


def feasibility_margin(
    A: ArrayLike, bupper: ArrayLike, blower: ArrayLike, n_simple: int, engine: str = "auto"
) -> float:
    """The margin of one QP's feasible set (:meth:`MarginLP.margin`, one call).

    Parameters
    ----------
    A : array_like, shape (m, n)
    bupper, blower : array_like, shape (n_simple + m,)
    n_simple : int
    engine : {"auto", "highs", "scipy"}

    Returns
    -------
    float
        The radius of the largest ball in the feasible set (capped at :data:`MARGIN_CAP`),
        negative when the set is empty.
    """
    return MarginLP(A, n_simple, engine).margin(bupper, blower)[0]


class CertifiedBackend(QPBackend):
    """A backend whose "infeasible" answers are confirmed by an LP (module docstring).

    When the inner backend reports ``"infeasible"``, the margin LP (:class:`MarginLP`,
    built once at :meth:`setup`) looks for a point that violates no row by more than
    ``tol``. If it finds one, the inner backend was wrong and the answer becomes
    ``"failed"`` (same exit flag; the caller's second backend then answers); otherwise
    ``"infeasible"`` stands, now meaning: *no point satisfies the rows to within* ``tol``.
    If the LP itself fails, nothing is certified and the answer is ``"failed"`` too. Every
    other answer passes unchanged, at no cost.

    Parameters
    ----------
    inner : QPBackend
        The backend whose answers are certified.
    tol : float, optional
        Row violation (in distance units) up to which a point counts as feasible; default
        the inner backend's ``primal_tol``.
    engine : {"auto", "highs", "scipy"}
        The LP engine (:class:`MarginLP`).
    """

    def __init__(self, inner: QPBackend, tol: float | None = None, engine: str = "auto") -> None:
        if not isinstance(inner, QPBackend):
            raise ValidationError(f"inner must be a QPBackend, got {type(inner).__name__}")
        t = inner.primal_tol if tol is None else float(tol)
        if not (math.isfinite(t) and t >= 0.0):
            raise ValidationError(f"tol must be a finite number >= 0, got {tol!r}")
        super().__init__(inner.primal_tol)
        self.inner = inner
        self.name = inner.name
        self.tol = t
        self.engine = engine
        self._lp: MarginLP | None = None
        self._lp_rows: tuple[NDArray[np.float64], int] | None = None
        #: Count of "infeasible" answers of the inner backend overturned since setup.
        self.overturned = 0

    def setup(
        self,
        H: NDArray[np.float64],
        f: NDArray[np.float64],
        A: NDArray[np.float64],
        n_simple: int,
    ) -> None:
        """Set the inner backend up, and build the margin LP's rows."""
        super().setup(H, f, A, n_simple)
        self.inner.setup(H, f, A, n_simple)
        # the margin LP is built at the first "infeasible" answer (most workspaces never
        # see one): its rows are these, so building it late gives the same LP
        self._lp = None
        self._lp_rows = (np.array(A, dtype=float), n_simple)
        self.overturned = 0

    def _margin_lp(self) -> MarginLP | None:
        """The margin LP of the rows given to :meth:`setup` (built on first use)."""
        if self._lp is None and self._lp_rows is not None:
            A, n_simple = self._lp_rows
            self._lp = MarginLP(A, n_simple, self.engine)
        return self._lp

    def invalidate(self) -> None:
        """Drop the inner backend's workspace."""
        self.inner.invalidate()

    def __getstate__(self) -> dict[str, Any]:
        """Everything; the inner backend's own pickling decides about its workspace.

        (The margin LP, built at the first "infeasible" answer, pickles without its
        HiGHS object: :meth:`MarginLP.__getstate__`.)
        """
        return dict(self.__dict__)

    def solve(self, bupper: NDArray[np.float64], blower: NDArray[np.float64]) -> QPResult:
        """The inner backend's answer, with its "infeasible" checked (NaN bounds: failed)."""
        if np.isnan(bupper).any() or np.isnan(blower).any():
            return QPResult("failed", None, None, -102, self.name)
        res = self.inner.solve(bupper, blower)
        if res.status != "infeasible":
            return res
        lp = self._margin_lp()
        if lp is None:
            return res
        try:
            t, _ = lp.margin(bupper, blower)
        except ValidationError:
            return QPResult("failed", None, None, res.exitflag, res.backend)
        if t < -self.tol:  # certified: no point within tol of every row
            return res
        if t == t:  # a point within tol of every row: the inner backend was wrong
            self.overturned += 1
        return QPResult("failed", None, None, res.exitflag, res.backend)
