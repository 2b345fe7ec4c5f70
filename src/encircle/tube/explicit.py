"""Exact explicit laws of the tube QP: the certified law cache.

The condensed tube QP of :class:`~encircle.tube.controller.SectorTube` (eq. (TMPCOp)) depends on the
state ``x`` only through the bounds of the error constraint ``x - z_0 in S``, and affinely.
It is a *multi-parametric* QP in the parameter ``x in R^2``: for a fixed active set ``a``
(the constraints that hold with equality at the optimum, each with the side it is active
on) the KKT conditions are linear,

    H y + f + G_a' lam_a = 0,      G_a y = b_a(x) = b0_a + E_a x,

so the optimum and the signed multipliers are affine in ``x`` on the set of states where
that active set is optimal (its *critical region*)::

    lam_a(x) = -S^{-1} (b_a(x) + G_a H^{-1} f),   S = G_a H^{-1} G_a',
    y(x)     = -H^{-1} (f + G_a' lam_a(x)).

:class:`LawCache` stores one such affine law ``y = Y [x; 1]`` per active set met so far,
with the **optimality certificate** of its region as rows ``C [x; 1] <= 0``:

* primal feasibility of every one-sided constraint not in the active set,
  ``s_i (g_i' y(x) - b_i(x)) <= PRIMAL_TOL`` (the tube's solver tolerance, 1e-10);
* the right sign of every active multiplier, ``s_i lam_i(x) >= -DUAL_TOL``.

Active constraints hold with equality by construction. A state that passes the certificate
of a cached law has that law's ``y(x)`` as its QP optimum (the QP is strictly convex, so
the KKT point is unique): the law is *exact*, not an approximation. A state that passes no
certificate is a **miss**, and a miss is never guessed: it is solved by DAQP, and the new
active set is cached (after checking that its law reproduces DAQP's solution at that state
to :data:`LAW_AGREE_TOL` and passes its own certificate there). Laws come from DAQP's
multipliers (``lam > 0``: upper bound active, ``lam < 0``: lower), whose active sets are
linearly independent, so ``S`` is invertible.

Pruned certificates
-------------------
Laws are used only on the box ``D = [-d, d]^2`` of states (``d`` = :data:`DOMAIN_STEPS`
pursuer steps); states outside are always solved by DAQP. A certificate has one row per
one-sided constraint (66 for the box norm at ``K = 10``, 198 for the disk), but a critical
region in the plane is a polygon with a handful of edges. When a law is cached, its
polygon ``{x in D : C [x; 1] <= 0}`` is computed by clipping, and only the rows that touch
it are kept: every other row is negative on the whole polygon by more than
:data:`PRUNE_RTOL` times its scale, far above the rounding of the clipping, so it is
implied by the kept rows on ``D``. States are certified with the kept rows (typically
2-5). A region whose polygon degenerates (fewer than three vertices), or whose row maxima
are not finite, keeps all its rows.

The clipping (:func:`touching_rows`) starts from the four corners of ``D`` and, while some
row exceeds ``1e-3 PRUNE_RTOL`` times its scale at a vertex, clips the polygon by the
first most exceeding row (Sutherland-Hodgman: a new vertex ``a + t (b - a)``, ``t = f_a /
(f_a - f_b)``, on an edge whose ends have values of opposite sign). Row ``i`` at a vertex
``(vx, vy)`` is evaluated as ``(C[i, 0] * vx + C[i, 1] * vy) + C[i, 2]``, in that order,
one rounding per operation (NumPy's elementwise multiplies and adds, not a matrix product,
whose summation order and fused multiply-adds are the BLAS's choice). The row's scale is
``|C[i, 2]| + (|C[i, 0]| + |C[i, 1]|) d``. Written out like this, the compiled kernel of
:mod:`encircle.kernels` keeps the same rows as the reference code, bit for bit.

Arithmetic
----------
``y(x)`` is evaluated elementwise as ``(Y[:, 0] * x0 + Y[:, 1] * x1) + Y[:, 2]``, in that
order, by both the single-state path (:meth:`LawCache.evaluate`, used by
:class:`~encircle.tube.controller.SectorTube`) and the batched path
(:class:`~encircle.tube.batch.TubeBatch`), so the two give the same bits for the same state and law.

A law is built (:meth:`_QPLaws.build`) by NumPy's matrix products and solve, in both
backends (so the laws are the BLAS's bits, the same in both); the elementwise rest (the
signs, the tolerances, the dual rows and the finiteness check) is one IEEE operation per
entry, and is compiled when kernels are enabled. The pruning is compiled whole (see
*Pruned certificates*).
"""

from __future__ import annotations

import math
import threading
import weakref
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from encircle import kernels
from encircle._lru import MISSING, LRUMemo
from encircle.errors import ValidationError
from encircle.tube.qp import ParametricQP

__all__ = [
    "PRIMAL_TOL",
    "DUAL_TOL",
    "LAW_AGREE_TOL",
    "DOMAIN_STEPS",
    "PRUNE_RTOL",
    "LawCache",
    "touching_rows",
]

#: Primal feasibility tolerance of the certificate: the same as DAQP's ``primal_tol`` in
#: the tube QP, so a certified law is exactly as feasible as a solver answer (far below
#: the tube margin, :data:`encircle.tube.TUBE_MARGIN` times ``u_e``).
PRIMAL_TOL = 1e-10

#: Tolerance on the sign of the active multipliers. A multiplier ``-1e-10`` off its sign
#: changes the optimum by ~1e-10 at most (the QP's Hessian is well conditioned); rounding of
#: the multiplier law at states of size 1e3 is ~1e-12.
DUAL_TOL = 1e-10

#: A new law is cached only if it reproduces the solver's optimum at the state it came from
#: to this tolerance (relative to ``1 + max|y|``); otherwise the active set is ill
#: conditioned and the state is left to the solver.
LAW_AGREE_TOL = 1e-10

#: Half-width of the box of states where laws are used, in pursuer steps (``u_p``). Inside
#: it (1000 steps, ten times the paper's distances) rounding in a law's evaluation is
#: ~1e-11, below :data:`PRIMAL_TOL`; far beyond it the absolute tolerances drown in the
#: rounding of the positions themselves, so states outside are always solved by DAQP.
DOMAIN_STEPS = 1e3

#: A certificate row is dropped only if it is below ``-PRUNE_RTOL * (|c_2| + (|c_0| +
#: |c_1|) d)`` on the whole clipped polygon. The clipping's rounding is ~1e-14 of that
#: scale, so a dropped row is implied by the kept ones with a margin 1e5 times its
#: rounding.
PRUNE_RTOL = 1e-9

_INT = np.intp
_FLOAT = np.dtype(np.float64)


def _floats(a: Any) -> NDArray[np.float64]:
    """``np.asarray(a, dtype=float)``, without the call for a float64 array (a kernel's input)."""
    if type(a) is np.ndarray and a.dtype == _FLOAT:
        return a
    return np.asarray(a, dtype=float)


def _readonly(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a.setflags(write=False)
    return a


def _clip(poly: list[tuple[float, float]], vals: list[float]) -> list[tuple[float, float]]:
    """Sutherland-Hodgman: the part of a convex polygon where an affine function is <= 0."""
    out: list[tuple[float, float]] = []
    nv = len(poly)
    for i in range(nv):
        a, fa = poly[i], vals[i]
        b, fb = poly[(i + 1) % nv], vals[(i + 1) % nv]
        if fa <= 0.0:
            out.append(a)
        if (fa <= 0.0) != (fb <= 0.0):
            t = fa / (fa - fb)
            out.append((a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])))
    return out


def touching_rows(C: NDArray[np.float64], d: float) -> NDArray[np.intp] | None:
    """Rows of a certificate that touch its polygon on ``[-d, d]^2`` (see the module).

    Parameters
    ----------
    C : ndarray, shape (m, 3)
        The certificate ``C [x; 1] <= 0``.
    d : float
        Half-width of the domain box.

    Returns
    -------
    ndarray of int or None
        Indices of the rows to keep, or None when the polygon is degenerate (then every
        row must be kept).

    Notes
    -----
    With compiled kernels enabled (:mod:`encircle.kernels`) this runs
    ``encircle._kernels.laws.touching_rows``, the same operations as
    :func:`_touching_rows_reference` in the same order (the same rows, and None in the
    same cases).
    """
    if kernels.enabled() and C.shape[0] > 0:
        ok, keep = kernels.load("laws").touching_rows(
            np.ascontiguousarray(C, dtype=np.float64), float(d), PRUNE_RTOL
        )
        return keep if ok else None
    return _touching_rows_reference(C, d)


def _touching_rows_reference(C: NDArray[np.float64], d: float) -> NDArray[np.intp] | None:
    """:func:`touching_rows` in NumPy: the reference code of the kernel.

    Every value is one IEEE operation on two doubles, in an order written out here (see
    the module's *Pruned certificates*): row ``i`` at vertex ``(vx, vy)`` is
    ``(C[i, 0] * vx + C[i, 1] * vy) + C[i, 2]``, by elementwise multiplies and adds (no
    matrix product, whose summation order and fused multiply-adds are the BLAS's).
    """
    C0, C1, c = np.asarray(C, dtype=np.float64).T.copy()
    m = c.size
    # |c_0| + |c_1| (one rounding), then the scale
    scale = np.abs(c) + (np.abs(C0) + np.abs(C1)) * d
    drop_below = -PRUNE_RTOL * scale
    # a row violated by less than this at a vertex is left unclipped (and kept)
    cut_above = 1e-3 * PRUNE_RTOL * scale
    poly = [(-d, -d), (d, -d), (d, d), (-d, d)]
    maximum = np.maximum.reduce
    # vals[k, i]: row i at vertex k, the rows of C along the contiguous axis: the row maxima
    # (exact, whatever the order) are then a reduction over the few vertices. Two buffers,
    # grown as the polygon gains vertices (at most one per clip).
    buf = np.empty((8, m))
    tmp = np.empty((8, m))
    for _ in range(m + 1):
        nv = len(poly)
        if nv > buf.shape[0]:
            buf = np.empty((2 * nv, m))
            tmp = np.empty((2 * nv, m))
        V = np.array(poly)
        vals = np.multiply(V[:, :1], C0, out=buf[:nv])  # C[i, 0] * vx
        np.add(vals, np.multiply(V[:, 1:], C1, out=tmp[:nv]), out=vals)  # + C[i, 1] * vy
        np.add(vals, c, out=vals)  # + C[i, 2]
        worst = maximum(vals)
        excess = worst - cut_above
        j = int(excess.argmax())
        if not excess.item(j) > 0.0:
            # nothing left to clip: `worst` holds the row maxima on the final polygon
            break
        poly = _clip(poly, vals[:, j].tolist())
        if len(poly) < 3:
            return None
    else:  # pragma: no cover - each clip satisfies one more row; cannot loop m+1 times
        return None
    if not np.isfinite(worst).all():
        return None
    keep: NDArray[np.intp] = np.flatnonzero(worst >= drop_below)
    return keep


class _Law:
    """One cached active set: its affine optimum and its certificate."""

    __slots__ = ("C", "P", "Y0", "Y1", "Y2", "head", "head_rows", "rows")

    def __init__(
        self, C: NDArray[np.float64], Y: NDArray[np.float64], keep: NDArray[np.intp] | None
    ) -> None:
        self.C = _readonly(C)
        # the columns of Y, contiguous: rows of one read-only transposed copy
        self.Y0, self.Y1, self.Y2 = _readonly(Y.T.copy())
        #: the first rows of Y (the tube's z_0 and v_0), as an array (the batched path)
        self.head_rows: NDArray[np.float64] = _readonly(Y[:4].copy())
        #: the same rows as float triples, for the scalar path
        self.head: list[tuple[float, float, float]] = [tuple(r) for r in self.head_rows.tolist()]
        #: the pruned certificate rows (None: check all rows)
        self.P: NDArray[np.float64] | None = (
            None if keep is None else _readonly(np.ascontiguousarray(C[keep]))
        )
        self.rows: list[tuple[float, float, float]] | None = (
            None if self.P is None else [tuple(r) for r in self.P.tolist()]
        )

    @property
    def Y_rows(self) -> list[tuple[float, float, float]]:
        """The rows of ``Y`` as float triples (the reference agreement test of LawCache.add)."""
        return list(zip(self.Y0.tolist(), self.Y1.tolist(), self.Y2.tolist(), strict=True))


#: ``(H bytes, f bytes) -> (Hinv, Hinv f)``: the inverse depends on the Hessian alone, which
#: every sector of a scenario shares (:func:`encircle.tube.qp.build_condensed_qp`), so it is
#: computed once per (horizon, weights, sets). Bounded, least recently used out.
_HINV_MEMO_SIZE = 32
_HINV_MEMO: LRUMemo[tuple[bytes, bytes], tuple[NDArray[np.float64], NDArray[np.float64]]] = LRUMemo(
    _HINV_MEMO_SIZE
)


def _hessian_inverse(
    H: NDArray[np.float64], f: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(Hinv, Hinv @ f)`` with ``Hinv`` the symmetrised inverse of ``H`` (read-only).

    Cached by the exact bytes of ``H`` and ``f`` (with their shapes): a pure function of
    them, computed by the same operations for every caller.
    """
    key = (np.ascontiguousarray(H).tobytes() + repr(H.shape).encode(), f.tobytes())
    hit = _HINV_MEMO.get(key)
    if hit is not MISSING:
        return hit  # type: ignore[return-value]
    Hinv = np.linalg.inv(H)
    Hinv = 0.5 * (Hinv + Hinv.T)
    out = (_readonly(Hinv), _readonly(Hinv @ f))
    _HINV_MEMO.put(key, out)
    return out


_SidePattern = tuple[
    NDArray[np.intp],
    NDArray[np.intp],
    NDArray[np.intp],
    NDArray[np.float64],
    NDArray[np.intp],
    NDArray[np.intp],
    list[int],
    list[int],
]


@lru_cache(maxsize=64)
def _side_pattern(up_finite: bytes, lo_finite: bytes) -> _SidePattern:
    """The one-sided constraints of a QP from which of its bounds are finite (read-only).

    ``up_finite``/``lo_finite`` are the bytes of the boolean arrays ``isfinite(bu0)`` and
    ``isfinite(bl0)``. Returns ``(up, lo, side_row, side_sign, up_side, lo_side, up_list,
    lo_list)``: the rows with a finite upper (lower) bound, the row of each side (uppers
    first), its sign (+1 upper, -1 lower), the side of each row's upper (lower) bound (-1:
    none), and the last two as lists. A pure function of the pattern, which every sector
    of a scenario shares; the lists are shared too and must not be modified.
    """
    fu = np.frombuffer(up_finite, dtype=bool)
    fl = np.frombuffer(lo_finite, dtype=bool)
    m = fu.size
    up = np.flatnonzero(fu)
    lo = np.flatnonzero(fl)
    side_row = np.concatenate([up, lo]).astype(_INT)
    side_sign = np.concatenate([np.ones(up.size), -np.ones(lo.size)])
    up_side = np.full(m, -1, dtype=_INT)
    lo_side = np.full(m, -1, dtype=_INT)
    up_side[up] = np.arange(up.size)
    lo_side[lo] = np.arange(up.size, up.size + lo.size)
    up_list: list[int] = up_side.tolist()
    lo_list: list[int] = lo_side.tolist()
    for a in (up, lo, side_row, side_sign, up_side, lo_side):
        a.setflags(write=False)
    return up, lo, side_row, side_sign, up_side, lo_side, up_list, lo_list


class _QPLaws:
    """What every law of one :class:`ParametricQP` needs, computed once per QP and shared."""

    def __init__(self, qp: ParametricQP) -> None:
        self.Hinv, self.Hinv_f = _hessian_inverse(qp.H, qp.f)
        # one-sided constraints ("sides"): row index, sign (+1 upper, -1 lower), b(x) data
        up, lo, side_row, self.side_sign, self.up_side, self.lo_side, self.up_list, self.lo_list = (
            _side_pattern(np.isfinite(qp.bu0).tobytes(), np.isfinite(qp.bl0).tobytes())
        )
        E = np.concatenate([qp.Eu[up], qp.El[lo]])
        b0 = np.concatenate([qp.bu0[up], qp.bl0[lo]])
        self.side_B = np.column_stack([E, b0])  # b_side(x) = B [x; 1]
        self.side_G = qp.G[side_row]
        self.n_sides = int(side_row.size)
        self.n_vars = qp.n_vars

    def build(
        self, sides: NDArray[np.intp]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """``(C, Y)`` of the active set ``sides``, or None if it is singular."""
        Ga = self.side_G[sides]
        HG = self.Hinv @ Ga.T
        rhs = self.side_B[sides]  # a new array (fancy indexing copies)
        rhs[:, 2] += Ga @ self.Hinv_f
        try:
            lam = -np.linalg.solve(Ga @ HG, rhs) if sides.size else np.zeros((0, 3))
        except np.linalg.LinAlgError:
            return None
        # lam: signed multipliers of the active rows, affine in [x; 1]
        Y = -(HG @ lam)
        Y[:, 2] -= self.Hinv_f
        C = _certificate(self.side_G @ Y, self.side_B, self.side_sign, sides, lam, Y)
        return None if C is None else (C, Y)


def _certificate(
    GY: NDArray[np.float64],
    B: NDArray[np.float64],
    sign: NDArray[np.float64],
    sides: NDArray[np.intp],
    lam: NDArray[np.float64],
    Y: NDArray[np.float64],
) -> NDArray[np.float64] | None:
    """The certificate ``C`` of a law from its products, or None if ``C`` or ``Y`` is not finite.

    ``GY = side_G @ Y`` and the multipliers ``lam`` come from the matrix products of
    :meth:`_QPLaws.build`, which stay with NumPy (the BLAS) in both backends; the
    elementwise rest runs here, compiled when kernels are enabled
    (``encircle._kernels.laws.certificate``, the same operations in the same order).
    """
    if kernels.enabled():
        ok, C = kernels.load("laws").certificate(GY, B, sign, sides, lam, Y, PRIMAL_TOL, DUAL_TOL)
        return C if ok else None
    return _certificate_reference(GY, B, sign, sides, lam, Y)


def _certificate_reference(
    GY: NDArray[np.float64],
    B: NDArray[np.float64],
    sign: NDArray[np.float64],
    sides: NDArray[np.intp],
    lam: NDArray[np.float64],
    Y: NDArray[np.float64],
) -> NDArray[np.float64] | None:
    """:func:`_certificate` in NumPy: the reference code of the kernel."""
    # primal rows: s (g'y(x) - b(x)) - PRIMAL_TOL
    C: NDArray[np.float64] = sign[:, None] * (GY - B)
    C[:, 2] -= PRIMAL_TOL
    # the dual rows, their tolerance subtracted before they are stored (the same values
    # as storing them and subtracting in place: sides are distinct)
    dual = -sign[sides][:, None] * lam
    dual[:, 2] -= DUAL_TOL
    C[sides] = dual
    if not (np.isfinite(C).all() and np.isfinite(Y).all()):
        return None
    return C


#: The shared law data of every live QP, by the QP object (a QP is hashed by identity, and
#: tubes of identical data share one QP object: :func:`encircle.tube.qp.build_condensed_qp`
#: caches them, and a copy made by :mod:`encircle.batch._memo` refers to the original's).
#: Weak: the data lives as long as its QP (or a law of it in :data:`_LAW_MEMO`).
_QP_LAWS: weakref.WeakKeyDictionary[ParametricQP, _QPLaws] = weakref.WeakKeyDictionary()
_QP_LAWS_LOCK = threading.Lock()


def _qp_laws(qp: ParametricQP) -> _QPLaws:
    """The shared law data of ``qp``, computed once per QP object (see :data:`_QP_LAWS`)."""
    with _QP_LAWS_LOCK:
        data = _QP_LAWS.get(qp)
    if data is None:
        built = _QPLaws(qp)
        with _QP_LAWS_LOCK:
            data = _QP_LAWS.setdefault(qp, built)
    return data


#: Laws already built, by (QP law data, active set, domain): a law is a pure function of
#: these, so sharing them between caches (and episodes) changes no result, only the time
#: to build it. The data is one object per QP object (:func:`_qp_laws`), so the episodes
#: that share a QP (one start against every evader, through :mod:`encircle.batch._memo`)
#: share its laws. Bounded, least recently used out: :data:`LAW_MEMO_SIZE` laws, each
#: about 6 KB in the box norm at ``K = 10`` (9 KB in the disk's), so at most some 50 to
#: 75 MB; a sweep's worker meets a few thousand between two episodes of one start.
LAW_MEMO_SIZE = 8192
_LAW_MEMO: LRUMemo[tuple[_QPLaws, bytes, float], _Law | None] = LRUMemo(LAW_MEMO_SIZE)


def clear_law_memo() -> None:
    """Forget every law built so far (they are rebuilt when met; no result changes)."""
    _LAW_MEMO.clear()


def _memo_law(data: _QPLaws, sides: NDArray[np.intp], domain: float) -> _Law | None:
    """The law of active set ``sides`` of ``data``'s QP on ``[-domain, domain]^2``, built once."""
    key = (data, sides.tobytes(), domain)
    known = _LAW_MEMO.get(key)
    if known is not MISSING:
        return known  # type: ignore[return-value]
    built = data.build(sides)
    law = None if built is None else _Law(built[0], built[1], touching_rows(built[0], domain))
    _LAW_MEMO.put(key, law)
    return law


class LawCache:
    """Explicit affine laws of a :class:`ParametricQP`, one per active set, certified.

    Parameters
    ----------
    qp : ParametricQP
    max_regions : int
        At most this many laws are kept (later active sets are left to the solver).
    domain : float
        Half-width ``d`` of the box ``[-d, d]^2`` of states on which laws are used.

    Notes
    -----
    Each law's full certificate has the same number of rows (``n_sides``): every finite
    one-sided constraint contributes one row, primal if inactive, dual if active. The
    checked (pruned) rows of all laws are also stacked, for checking all laws at one state
    at once. Which laws a cache holds depends only on the states it was given (and the
    solver's answers there), never on other caches: the coefficients of a law are computed
    once per QP object and shared (:func:`_memo_law`), being a pure function of the QP and
    the active set, by every cache of that QP (the tubes of one start, in every episode
    that shares the QP).

    A pickled copy leaves the shared law data out and finds it again from its QP.
    """

    def __init__(self, qp: ParametricQP, max_regions: int = 256, domain: float = 1e4) -> None:
        if isinstance(max_regions, bool) or not isinstance(max_regions, int) or max_regions < 0:
            raise ValidationError(f"max_regions must be an int >= 0, got {max_regions!r}")
        if not (isinstance(domain, (int, float)) and 0.0 < float(domain) < np.inf):
            raise ValidationError(f"domain must be a finite number > 0, got {domain!r}")
        self.qp = qp
        self.max_regions = max_regions
        self.domain = float(domain)
        self._data = data = _qp_laws(qp)
        self.n_sides = data.n_sides
        self.n_vars = data.n_vars
        # every law's checked rows (pruned, or all when unpruned), stacked, and where each
        # law's rows start: one product checks all laws at one state
        self._rows = np.zeros((0, 3))
        self._starts = np.zeros(0, dtype=_INT)
        self._laws: list[_Law] = []
        #: The first rows of each law's ``Y`` as float triples (see :meth:`head`).
        self.heads: list[list[tuple[float, float, float]]] = []
        self._keys: dict[bytes, int] = {}
        self._xa = np.ones(3)
        self._last = -1
        #: Certified evaluations, solver calls, and active sets not cached (ill conditioned).
        self.hits = 0
        self.misses = 0
        self.rejected = 0

    def __getstate__(self) -> dict[str, Any]:
        """The cache without its QP's shared law data, which a copy finds from its QP."""
        state = dict(self.__dict__)
        state.pop("_data", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._data = _qp_laws(self.qp)

    # -- building laws ----------------------------------------------------------------
    @property
    def n_regions(self) -> int:
        """Number of cached laws."""
        return len(self._laws)

    def pruned_rows(self, index: int) -> int:
        """Rows of law ``index``'s certificate checked inside the domain."""
        P = self._laws[index].P
        return self.n_sides if P is None else int(P.shape[0])

    def certificate(self, index: int) -> NDArray[np.float64]:
        """The full certificate ``C`` of law ``index`` (read-only).

        It holds at ``x`` iff ``max(C [x; 1]) <= 0``.
        """
        return self._laws[index].C

    def active_sides(self, lam: NDArray[np.float64]) -> NDArray[np.intp] | None:
        """Sides active in a DAQP multiplier vector (``lam > 0`` upper, ``< 0`` lower)."""
        d = self._data
        if kernels.enabled():
            lam_arr = _floats(lam)
            if lam_arr.ndim == 1 and lam_arr.size == d.up_side.size:
                ok, found = kernels.load("laws").active_sides(lam_arr, d.up_side, d.lo_side)
                return found if ok else None
        up, lo = d.up_list, d.lo_list
        # on floats (a few dozen multipliers): np.flatnonzero, np.where(lam > 0, up, lo)
        lam_list = np.asarray(lam, dtype=float).ravel().tolist()
        sides = [up[i] if v > 0 else lo[i] for i, v in enumerate(lam_list) if v != 0.0]
        if sides and min(sides) < 0:
            return None  # a multiplier on an absent side: not a usable active set
        sides.sort()
        return np.array(sides, dtype=_INT)

    def law(
        self, sides: NDArray[np.intp]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """``(C, Y)`` of the active set ``sides`` (full certificate, law), or None if singular."""
        return self._data.build(np.asarray(sides, dtype=_INT))

    def add(self, lam: NDArray[np.float64], x: NDArray[np.float64], y: NDArray[np.float64]) -> int:
        """Cache the law of the active set in ``lam`` (the solver's answer ``y`` at ``x``).

        Returns the law's index, or -1 if it was not cached (cache full, singular or
        ill-conditioned active set). A known active set returns its existing index.
        """
        sides = self.active_sides(lam)
        if sides is None:
            self.rejected += 1
            return -1
        key = sides.tobytes()
        known = self._keys.get(key)
        if known is not None:
            return known
        if self.n_regions >= self.max_regions:
            return -1
        law = _memo_law(self._data, sides, self.domain)
        if law is None:
            self.rejected += 1
            return -1
        x0, x1 = float(x[0]), float(x[1])
        # max |y_law - y| <= tol * (1 + max |y|) with y_law = evaluate(x), on floats: the
        # same elementwise operations as the arrays (a NaN in y rejects, as its NaN maximum
        # would; a NaN difference fails the test, as it fails against the NaN maximum)
        if kernels.enabled():
            yv = _floats(y).ravel()
            agree = kernels.load("laws").agrees(law.Y0, law.Y1, law.Y2, yv, x0, x1, LAW_AGREE_TOL)
        else:
            y_list = np.asarray(y, dtype=float).ravel().tolist()
            # (a y of another length than the law's is not its answer: rejected, as the
            # kernel does)
            y_rows = law.Y_rows
            agree = len(y_list) == len(y_rows) and not any(map(math.isnan, y_list))
            if agree:
                bound = LAW_AGREE_TOL * (1.0 + max(map(abs, y_list)))
                for (a, b, c), v in zip(y_rows, y_list, strict=True):
                    if not abs((a * x0 + b * x1) + c - v) <= bound:
                        agree = False
                        break
        if agree:
            # the certificate at x: max(C [x; 1]) <= 0, as locate computes it (the buffer
            # [x0, x1, 1]; argmax + item is the maximum, NaN if there is one, which fails)
            xa = self._xa
            xa[0] = x0
            xa[1] = x1
            r_c = law.C.dot(xa)
            agree = r_c.item(r_c.argmax()) <= 0.0
        if not agree:
            self.rejected += 1
            return -1
        r = self.n_regions
        checked = law.C if law.P is None else law.P
        self._starts = np.array([*self._starts.tolist(), self._rows.shape[0]], dtype=_INT)
        self._rows = np.concatenate((self._rows, checked))
        self._laws.append(law)
        self.heads.append(law.head)
        self._keys[key] = r
        self._last = r
        return r

    # -- one state ----------------------------------------------------------------------
    def locate(self, x0: float, x1: float) -> int:
        """Index of a law whose certificate holds at ``x = (x0, x1)``, or -1.

        The last law found is tried first (a warm start from the previous active set);
        then all cached laws at once. Among several certified laws (a state on a region
        boundary, where they agree) the one with the largest slack is returned. States
        outside the domain always give -1 (they are left to the solver).
        """
        d = self.domain
        if not (-d <= x0 <= d and -d <= x1 <= d):
            return -1
        last = self._last
        if last >= 0:
            law = self._laws[last]
            rows = law.rows
            if rows is not None:
                for c0, c1, c2 in rows:
                    if not c0 * x0 + c1 * x1 + c2 <= 0.0:
                        break
                else:
                    return last
            else:
                xa = self._xa
                xa[0] = x0
                xa[1] = x1
                r = law.C.dot(xa)
                # argmax + item: a third of the cost of ndarray.max() on arrays this small
                if r.item(r.argmax()) <= 0.0:
                    return last
        R = len(self._laws)
        if R > 1 or (R == 1 and last < 0):
            xa = self._xa
            xa[0] = x0
            xa[1] = x1
            worst = np.maximum.reduceat(self._rows.dot(xa), self._starts)
            j = int(worst.argmin())
            if worst[j] <= 0.0:
                self._last = j
                return j
        return -1

    def head(self, index: int, x0: float, x1: float) -> list[float]:
        """The first (up to 4) entries of ``y(x)`` of law ``index``, as floats.

        ``a * x0 + b * x1 + c`` per entry: the same operations, in the same order, as
        :meth:`evaluate`, so the head equals the start of the evaluated ``y``.
        """
        return [a * x0 + b * x1 + c for a, b, c in self.heads[index]]

    def evaluate(self, index: int, x0: float, x1: float) -> NDArray[np.float64]:
        """``y(x)`` of law ``index`` (a new array)."""
        law = self._laws[index]
        y: NDArray[np.float64] = (law.Y0 * x0 + law.Y1 * x1) + law.Y2
        return y

    # -- many states ----------------------------------------------------------------------
    def certify_many(
        self, index: int, X0: NDArray[np.float64], X1: NDArray[np.float64]
    ) -> NDArray[np.bool_]:
        """Certificate of law ``index`` at each state ``(X0[i], X1[i])`` (False outside D)."""
        law = self._laws[index]
        d = self.domain
        ok = (np.abs(X0) <= d) & (np.abs(X1) <= d)
        rows = law.rows if law.rows is not None else law.C.tolist()
        for c0, c1, c2 in rows:
            ok &= (X0 * c0 + X1 * c1) + c2 <= 0.0
        return ok

    def evaluate_many(
        self, index: int, X0: NDArray[np.float64], X1: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """``y`` of law ``index`` at each state, shape ``(B, n)`` (same bits as evaluate)."""
        out = np.empty((X0.size, self.n_vars))
        self.evaluate_into(index, X0, X1, out)
        return out

    def evaluate_into(
        self,
        index: int,
        X0: NDArray[np.float64],
        X1: NDArray[np.float64],
        out: NDArray[np.float64],
    ) -> None:
        """:meth:`evaluate_many` into ``out`` (shape ``(B, n)``), without temporaries.

        ``(Y0 * x0 + Y1 * x1) + Y2`` elementwise, as :meth:`evaluate` does.
        """
        law = self._laws[index]
        np.multiply(X0[:, None], law.Y0, out=out)
        out += X1[:, None] * law.Y1
        out += law.Y2
