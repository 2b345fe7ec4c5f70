"""The evader's Voronoi cell in many episodes at once, bit for bit :func:`evader_cell`.

:func:`evader_cells` computes, for ``n`` states, what :func:`encircle.voronoi_cells.
evader_cell` computes for one: the box of half-side ``b`` centred on the evader, clipped
by each pursuer's bisector half-plane in pursuer order (Sutherland-Hodgman with the same
tolerances), the edge owners and each pursuer's shared edge. The polygons of all states
are padded arrays ``(n, K)``; each clip is evaluated for all states at once with the
scalar code's operations in its order (``s = a0 x + a1 y - b``, ``t = s_k / (s_k -
s_{k+1})``, ``x_k + t (x_{k+1} - x_k)``), and the emitted vertices are compacted in
order. The distances the scalar code measures with :func:`math.hypot` are computed with
the same bits by :func:`encircle.batch._pyhypot.py_hypot`. (For speed only: a vertex's
successor is a rotation of the columns by one (:func:`_successor`), a value at the
successor (the clip's ``s_{k+1}``, the shared edges' tangent coordinate) is the value
computed there, the emitted vertices are placed by flat indices (a slot's rank is its
position among the row's emitted slots), the crossing points (``t`` and the point) are
computed only at the entries and exits the clip emits, the arrays have room for the
vertices the clips add and every pass works on the columns in use, a pursuer with one
shared edge (the common case) compares its two ends only, and maxima and boolean
reductions over the short vertex axis run on a transposed copy or column by column;
gathers copy values, a value computed again from the same numbers by the same operations
has the same bits, and those reductions are exact in any order, so none of it changes a
bit.)

The one sequential part of the scalar clip, merging vertices closer than the tolerance
(``_dedupe``), changes nothing unless two consecutive emitted vertices (or the last and
the first) are within the tolerance (:func:`_dedupe_flat` finds them: only pairs whose
coordinates both differ by at most the tolerance can be); the few states where that
happens are clipped again by a line-by-line replica of the scalar code on Python floats.

Fewer than :data:`SCALAR_BELOW` states (the last steps of a batch, when only its longest
games still run) are computed state by state by the scalar code itself
(:func:`encircle.voronoi_cells._cell_parts`), which is cheaper there than the few hundred
numpy calls of the vectorised pass; both store the same numbers.

The Voronoi strategy and a Voronoi evader playing against it ask for the cells of the same
state (the engine gives both the same arrays): :func:`evader_cells` keeps its last result
and returns it again for the very same arrays holding the same bytes (and box sizes of the
same bytes), the cells of the same numbers. The small-batch path builds its arrays from
flat Python lists, one array each.

With compiled kernels enabled (:func:`encircle.kernels.enabled`), every call (any number
of states) is computed by :mod:`encircle._kernels.voronoi` instead: the scalar cell's code
state by state, compiled, the same bits (``tests/batch/test_cells_kernel.py`` compares the
two backends array by array and on whole episodes).

:class:`BatchCells` gives what the Voronoi strategy and the Voronoi evaders read:
neighbours, shared-edge midpoints, whether the virtual box cuts the cell, centroids and
farthest vertices (the vertices in the scalar cell's canonical order, from the smallest
angle seen from the evader).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from encircle import kernels
from encircle.batch._pyhypot import py_hypot
from encircle.geometry import GEOM_RTOL, TWO_PI
from encircle.voronoi_cells import BOUNDARY, ON_EVADER_TOLS, SUBTRACTION_ULPS, _cell_parts

# the scalar cell's clip and merge, for the rare states (the same operations, so the same bits)
from encircle.voronoi_cells import _clip as _clip_row

__all__ = ["SCALAR_BELOW", "BatchCells", "evader_cells"]

F64 = NDArray[np.float64]
I64 = NDArray[np.intp]

_EPS = float(np.finfo(float).eps)

_Vertex = tuple[float, float, int]


# -- the batched clip --------------------------------------------------------------------
#: A relative margin on the bound ``hypot(dx, dy) <= |dx| + |dy|`` (the sum is rounded).
_SUM_MARGIN = 1e-12


def _above(dx: F64, dy: F64, tol: F64) -> NDArray[np.bool_]:
    """``math.hypot(dx, dy) > tol`` elementwise, with ``math.hypot`` only where needed.

    ``max(|dx|, |dy|) <= hypot(dx, dy) <= |dx| + |dy|`` (a correctly or faithfully rounded
    hypot never falls below the larger coordinate, a float), so the comparison is decided
    without it unless ``tol`` lies between the two bounds.
    """
    ax, ay = np.abs(dx), np.abs(dy)
    tol_b = np.broadcast_to(tol, ax.shape)
    out = np.maximum(ax, ay) > tol_b
    unsure = np.flatnonzero(~out & ((ax + ay) * (1.0 + _SUM_MARGIN) > tol_b))
    if unsure.size:
        exact = py_hypot(dx.ravel()[unsure], dy.ravel()[unsure])
        out.ravel()[unsure] = exact > tol_b.ravel()[unsure]
    return out


def _dedupe_flat(vx: F64, vy: F64, first: I64, cnt: I64, tol: F64) -> NDArray[np.bool_]:
    """The polygons whose ``_dedupe`` would change something (see :func:`_clip_row`).

    That is: two consecutive vertices, or the last and the first of more than three, at
    most ``tol`` apart by :func:`math.hypot`. The polygons are stored one after the
    other: row ``r``'s vertices are ``vx[first[r] : first[r] + cnt[r]]`` (and ``vy``),
    the rows in order. ``hypot(dx, dy) >= max(|dx|, |dy|)`` (a float, and the rounded
    hypot never falls below it), so only the pairs with both differences within ``tol``
    can be that close; :func:`~encircle.batch._pyhypot.py_hypot` decides those few. The
    differences of consecutive vertices are taken along the flat arrays (one contiguous
    pass each; the pairs that straddle two rows are dropped), screened against the largest
    tolerance first, then against their own row's.
    """
    n = cnt.size
    rare = np.zeros(n, dtype=bool)
    if n == 0:
        return rare
    if vx.size >= 2:
        dX = vx[1:] - vx[:-1]
        dY = vy[1:] - vy[:-1]
        # pair p joins vertices p and p + 1: only pairs with both differences within the
        # largest tolerance can be candidates
        # (x first, then y of those: the same pairs as both at once)
        tmax = float(tol.max())
        near = np.flatnonzero(np.abs(dX) <= tmax)
        if near.size:
            near = near[np.abs(dY[near]) <= tmax]
        if near.size:
            row = np.searchsorted(first, near + 1, side="right") - 1
            dx, dy = dX[near], dY[near]
            same = (near + 1 - first[row]) >= 1  # p + 1 is not its row's first vertex
            cand = same & (np.maximum(np.abs(dx), np.abs(dy)) <= tol[row])
            if cand.any():
                rr = row[cand]
                close = py_hypot(dx[cand], dy[cand]) <= tol[rr]
                rare[rr[close]] = True
    big = np.flatnonzero(cnt > 3)
    if big.size:
        f = first[big]
        wX = vx[f + cnt[big] - 1] - vx[f]
        wY = vy[f + cnt[big] - 1] - vy[f]
        wrap = np.flatnonzero(np.maximum(np.abs(wX), np.abs(wY)) <= tol[big])
        if wrap.size:
            rare[big[wrap[py_hypot(wX[wrap], wY[wrap]) <= tol[big[wrap]]]]] = True
    return rare


def _first_extreme(a: F64, b: F64, sign: int) -> I64:
    """``argmin`` (``sign = 1``) or ``argmax`` (-1) over the last axis of ``[a, b]``.

    The first index of the extreme of the concatenation: in ``a`` when ``a``'s extreme is
    at least as extreme as ``b``'s (ties go to the first half), else ``K`` plus its index
    in ``b``. Inputs are never NaN (masked with infinities).
    """
    K = a.shape[-1]
    if sign > 0:
        ia, ib = np.argmin(a, axis=-1), np.argmin(b, axis=-1)
        va = np.take_along_axis(a, ia[..., None], axis=-1)[..., 0]
        vb = np.take_along_axis(b, ib[..., None], axis=-1)[..., 0]
        first = va <= vb
    else:
        ia, ib = np.argmax(a, axis=-1), np.argmax(b, axis=-1)
        va = np.take_along_axis(a, ia[..., None], axis=-1)[..., 0]
        vb = np.take_along_axis(b, ib[..., None], axis=-1)[..., 0]
        first = va >= vb
    out: I64 = np.where(first, ia, K + ib)
    return out


def _count_last(a: NDArray[np.bool_]) -> I64:
    """``a.sum(axis=-1)`` of a boolean array with a short last axis, as integers."""
    K = a.shape[-1]
    out = np.zeros(a.shape[:-1], dtype=np.intp)
    for k in range(K):
        out += a[..., k]
    return out


def _edge_ends(
    X: F64,
    Y: F64,
    Xn: F64,
    Yn: F64,
    cnt: I64,
    ax: F64,
    ay: F64,
    edges: NDArray[np.bool_],
    ecount: I64,
) -> tuple[I64, I64]:
    """Indices among the ``2K`` edge ends (starts, then ends) of each shared edge's extremes.

    For pursuer ``i`` of state ``r``, the ends of its edges are ranked by their tangent
    coordinate ``ay * -x + ax * y`` (the scalar loop's ``along``); ``lo`` and ``hi`` are the
    first index of the smallest and of the largest, as :func:`min` and :func:`max` over
    the scalar list of ends pick them. A pursuer with one edge ``k`` (the common case) has
    two candidates, its start ``k`` and its end ``K + k``; states where some pursuer has
    several edges are ranked over all ``2K`` ends. The end of edge ``k`` is the start of
    edge ``k + 1``: the same operations on the same numbers, so its value is that copy.
    """
    n, N = ax.shape
    K = X.shape[1]
    lo = np.zeros((n, N), dtype=np.intp)
    hi = np.zeros((n, N), dtype=np.intp)
    rr, ii = np.nonzero(ecount == 1)
    if rr.size:
        k0 = np.argmax(edges[rr, ii], axis=1)
        a_x, a_y = ax[rr, ii], ay[rr, ii]
        v0 = a_y * -X[rr, k0] + a_x * Y[rr, k0]
        v1 = a_y * -Xn[rr, k0] + a_x * Yn[rr, k0]
        lo[rr, ii] = np.where(v0 <= v1, k0, K + k0)
        hi[rr, ii] = np.where(v0 >= v1, k0, K + k0)
    many = np.flatnonzero((ecount > 1).any(axis=1))
    if many.size:
        e = edges[many]
        A_x, A_y = ax[many][:, :, None], ay[many][:, :, None]
        with np.errstate(invalid="ignore"):
            along0 = A_y * -X[many][:, None, :] + A_x * Y[many][:, None, :]
        along1 = _successor(along0, cnt[many])
        lo_m = _first_extreme(np.where(e, along0, np.inf), np.where(e, along1, np.inf), 1)
        hi_m = _first_extreme(np.where(e, along0, -np.inf), np.where(e, along1, -np.inf), -1)
        sel = ecount[many] > 1
        lo[many] = np.where(sel, lo_m, lo[many])
        hi[many] = np.where(sel, hi_m, hi[many])
    return lo, hi


def _row_max(a: F64) -> F64:
    """``a.max(axis=1)`` of a 2-D array with few columns (a maximum is exact in any order).

    NumPy reduces a short trailing axis row by row; the transposed copy reduces it a
    column at a time, several times faster at these shapes.
    """
    out: F64 = np.ascontiguousarray(a.T).max(axis=0)
    return out


def _row_gather(a: NDArray[Any], cols: I64) -> NDArray[Any]:
    """``a[arange(n)[:, None], cols]`` for a 2-D ``a`` (one flat gather, the same values)."""
    n, K = a.shape
    base = (np.arange(n, dtype=np.intp) * K)[:, None]
    out: NDArray[Any] = np.take(a, cols + base)
    return out


def _successor(a: NDArray[Any], cnt: I64) -> NDArray[Any]:
    """``a[r, (k + 1) % cnt[r]]`` at every valid vertex ``k < cnt[r]`` of every row ``r``.

    A rotation by one column, then the last valid vertex of each shorter row pointed back
    at its first: a copy of the same values as :func:`_row_gather` with ``(k + 1) % cnt``
    there (the padding past ``cnt`` holds other values of the row, never read unmasked).
    Works on the last axis of ``(n, K)`` and ``(n, M, K)`` arrays.
    """
    out: NDArray[Any] = np.concatenate([a[..., 1:], a[..., :1]], axis=-1)
    K = a.shape[-1]
    short = np.flatnonzero(cnt < K)
    if short.size:
        last = cnt[short] - 1
        if a.ndim == 2:
            out[short, last] = a[short, 0]
        else:
            out[short, :, last] = a[short, :, 0]
    return out


@dataclass
class _Polys:
    """Padded polygons: vertices ``(X, Y)`` and owners ``own`` of shape (n, K), counts."""

    X: F64
    Y: F64
    own: I64
    cnt: I64

    def widen(self, K: int) -> None:
        extra = K - self.X.shape[1]
        if extra > 0:
            n = self.X.shape[0]
            self.X = np.hstack([self.X, np.zeros((n, extra))])
            self.Y = np.hstack([self.Y, np.zeros((n, extra))])
            self.own = np.hstack([self.own, np.full((n, extra), BOUNDARY, dtype=np.intp)])

    def row(self, r: int) -> list[_Vertex]:
        c = int(self.cnt[r])
        return list(
            zip(
                self.X[r, :c].tolist(),
                self.Y[r, :c].tolist(),
                self.own[r, :c].tolist(),
                strict=True,
            )
        )

    def set_row(self, r: int, poly: list[_Vertex]) -> None:
        self.widen(len(poly))
        c = len(poly)
        self.X[r, :c] = [v[0] for v in poly]
        self.Y[r, :c] = [v[1] for v in poly]
        self.own[r, :c] = [v[2] for v in poly]
        self.cnt[r] = c


#: Below this share of cut states :func:`_clip_all` gathers them; above, it clips all.
_GATHER_SHARE = 0.6


def _clip_all(
    polys: _Polys,
    rows: I64,
    a0: F64,
    a1: F64,
    hyp_a: F64,
    c: F64,
    label: int,
    tol: F64,
) -> None:
    """Clip the polygons of ``rows`` by ``a0 x + a1 y <= c`` (``_clip`` of each)."""
    if rows.size == 0:
        return
    # the columns in use (the arrays have room for more, see evader_cells)
    if rows.size == polys.cnt.size:  # every state (the common case): no gathering copies
        cnt = polys.cnt
        K = int(cnt.max())
        X, Y, own = polys.X[:, :K], polys.Y[:, :K], polys.own[:, :K]
    else:
        cnt = polys.cnt[rows]
        K = int(cnt.max())
        X, Y, own = polys.X[rows, :K], polys.Y[rows, :K], polys.own[rows, :K]
    kk = np.arange(K)
    valid = kk[None, :] < cnt[:, None]
    tol_s = tol * hyp_a
    s = (a0[:, None] * X + a1[:, None] * Y) - c[:, None]
    smax = _row_max(np.where(valid, s, -np.inf))
    go = ~(smax <= tol_s)
    if not go.any():
        return
    sel = np.flatnonzero(go)
    # a state the line does not cut goes through the clip below unchanged (every vertex
    # inside, kept with its owner; a dedupe it triggers is the scalar replica's, which
    # returns such a polygon as it is), so the states are gathered only when few are cut:
    # seven gathers of the cut ones cost more than clipping all of them
    if sel.size < _GATHER_SHARE * rows.size:
        rows, X, Y, own, cnt, s, valid = (
            rows[sel],
            X[sel],
            Y[sel],
            own[sel],
            cnt[sel],
            s[sel],
            valid[sel],
        )
        tol_s, tol_r = tol_s[sel], tol[sel]
        a0, a1, c = a0[sel], a1[sel], c[sel]
    else:
        tol_r = tol
    n = rows.size
    # the successor's value of s: a copy of the value computed at the successor vertex
    # (the same operations on the same numbers as the clip's s_{k+1} there)
    sn = _successor(s, cnt)
    ts = tol_s[:, None]
    nts = -ts
    in_c = s <= ts
    in_n = sn <= ts
    # the scalar cases: inside -> inside (keep), inside -> outside from the line (start
    # the clip edge) or from strictly inside (keep and exit), outside -> strictly inside
    # (enter); an inside vertex is emitted in each of its three cases
    leave = in_c & ~in_n
    on_line = s >= nts
    start_clip = leave & on_line
    # slot 1: the vertex itself (owner or label) or the entry point; slot 2: the exit point
    e2 = valid & leave & ~on_line
    enter = valid & ~in_c & (sn < nts)
    e1 = valid & in_c
    e1 |= enter
    # the crossing points, only where they are emitted (entries, exits): t and the point
    # from the vertex and its successor, elementwise as the scalar code computes them
    rc, kc = np.nonzero(enter | e2)
    kn = kc + 1
    kn[kn == cnt[rc]] = 0
    s_c, sn_c = s[rc, kc], sn[rc, kc]
    x_c, y_c = X[rc, kc], Y[rc, kc]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = s_c / (s_c - sn_c)
        ix = x_c + t * (X[rc, kn] - x_c)
        iy = y_c + t * (Y[rc, kn] - y_c)
    # each vertex's two slots, interleaved (slot 2 is read only where it is emitted)
    slot = 2 * (rc * K + kc) + ~enter[rc, kc]
    VX3 = np.empty((n, K, 2))
    VY3 = np.empty((n, K, 2))
    VO3 = np.empty((n, K, 2), dtype=np.intp)
    flags3 = np.empty((n, K, 2), dtype=bool)
    VX3[:, :, 0] = X
    VY3[:, :, 0] = Y
    VO3[:, :, 0] = own
    VO3[:, :, 1] = label
    flags3[:, :, 0] = e1
    flags3[:, :, 1] = e2
    VX = VX3.reshape(n, 2 * K)
    VY = VY3.reshape(n, 2 * K)
    VO = VO3.reshape(n, 2 * K)
    flags = flags3.reshape(n, 2 * K)
    VX.ravel()[slot] = ix
    VY.ravel()[slot] = iy
    VO[:, 0::2][start_clip] = label
    # the emitted vertices, compacted in order: each flagged slot goes to its rank in its row
    flat = np.flatnonzero(flags)
    # flat is sorted row by row: row r's slots are flat[first[r] : first[r] + new_cnt[r]],
    # and a slot's rank in its row is its position in flat minus first[r]
    bounds = np.searchsorted(flat, np.arange(n + 1, dtype=np.intp) * (2 * K))
    first = bounds[:-1]
    new_cnt = bounds[1:] - first
    L = int(new_cnt.max())
    dest = np.arange(flat.size, dtype=np.intp) + np.repeat(
        np.arange(n, dtype=np.intp) * L - first, new_cnt
    )
    vx, vy = VX.ravel()[flat], VY.ravel()[flat]  # the emitted vertices, row after row
    NX, NY = np.zeros((n, L)), np.zeros((n, L))
    NO = np.full((n, L), BOUNDARY, dtype=np.intp)
    NX.ravel()[dest] = vx
    NY.ravel()[dest] = vy
    NO.ravel()[dest] = VO.ravel()[flat]
    # _dedupe changes nothing unless consecutive vertices (or the last and the first of
    # more than three) are within tol: find the states where it would
    rare = _dedupe_flat(vx, vy, first, new_cnt, tol_r)
    polys.widen(L)
    W = polys.X.shape[1]
    fast = np.flatnonzero(~rare)
    if fast.size == polys.cnt.size:  # every state, none rare (the common case): slices
        polys.X[:, :L] = NX
        polys.Y[:, :L] = NY
        polys.own[:, :L] = NO
        if W > L:
            polys.own[:, L:] = BOUNDARY
        polys.cnt[:] = new_cnt
    elif fast.size == n:  # every clipped state, none rare: no gathering copies
        polys.X[rows, :L] = NX
        polys.Y[rows, :L] = NY
        polys.own[rows, :L] = NO
        if W > L:
            polys.own[rows, L:] = BOUNDARY
        polys.cnt[rows] = new_cnt
    elif fast.size:
        fr = rows[fast]
        polys.X[fr, :L] = NX[fast]
        polys.Y[fr, :L] = NY[fast]
        polys.own[fr, :L] = NO[fast]
        if W > L:
            polys.own[fr, L:] = BOUNDARY
        polys.cnt[fr] = new_cnt[fast]
    for k in np.flatnonzero(rare).tolist():
        r = int(rows[k])
        poly = list(
            zip(
                X[k, : cnt[k]].tolist(),
                Y[k, : cnt[k]].tolist(),
                own[k, : cnt[k]].tolist(),
                strict=True,
            )
        )
        out = _clip_row(poly, float(a0[k]), float(a1[k]), float(c[k]), label, float(tol_r[k]))
        polys.set_row(r, out)


@dataclass(frozen=True, eq=False)
class BatchCells:
    """The evader cells of ``n`` states (see the module docstring).

    Attributes
    ----------
    evader : ndarray, shape (n, 2)
    X, Y : ndarray, shape (n, K)
        Vertices in the evader-centred frame, in clipping order (padded past ``count``).
    owners : ndarray of int, shape (n, K)
        Owner of the edge starting at each vertex, after the shared-edge relabelling.
    count : ndarray of int, shape (n,)
    shared : ndarray, shape (n, N, 2, 2)
        Each pursuer's shared edge, absolute coordinates (NaN: not a neighbour).
    """

    evader: F64
    X: F64
    Y: F64
    owners: I64
    count: I64
    shared: F64

    @cached_property
    def start(self) -> I64:
        """Index of the vertex of smallest angle in ``[0, 2 pi)`` seen from the evader.

        The first vertex of the scalar cell's canonical order (computed when first read:
        the Voronoi strategy needs only the shared edges).
        """
        valid = np.arange(self.X.shape[1])[None, :] < self.count[:, None]
        with np.errstate(invalid="ignore"):
            raw = np.mod(np.arctan2(self.Y, self.X), TWO_PI)
        ang = np.where(raw >= TWO_PI, 0.0, raw)
        out: I64 = np.argmin(np.where(valid, ang, np.inf), axis=1).astype(np.intp)
        return out

    @property
    def neighbours(self) -> NDArray[np.bool_]:
        """Whether each pursuer shares an edge with the evader's cell, ``(n, N)``."""
        out: NDArray[np.bool_] = ~np.isnan(self.shared[:, :, 0, 0])
        return out

    @property
    def midpoints(self) -> F64:
        """Midpoint of each shared edge, ``(n, N, 2)`` (NaN for non-neighbours)."""
        out: F64 = 0.5 * (self.shared[:, :, 0] + self.shared[:, :, 1])
        return out

    @property
    def clipped(self) -> NDArray[np.bool_]:
        """Whether the virtual box cuts each cell (an edge owned by the boundary)."""
        valid = np.arange(self.X.shape[1])[None, :] < self.count[:, None]
        out: NDArray[np.bool_] = np.any(valid & (self.owners == BOUNDARY), axis=1)
        return out

    def vertices(self) -> tuple[F64, F64]:
        """Absolute vertices in canonical order, ``(VX, VY)`` of shape (n, K) (padded)."""
        K = self.X.shape[1]
        kk = np.arange(K)[None, :]
        idx = (kk + self.start[:, None]) % self.count[:, None]
        ar = np.arange(self.X.shape[0])[:, None]
        VX = self.X[ar, idx] + self.evader[:, 0:1]
        VY = self.Y[ar, idx] + self.evader[:, 1:2]
        return VX, VY

    def centroids(self) -> F64:
        """Area centroid of each cell, as :attr:`EvaderCell.centroid` computes it."""
        VX, VY = self.vertices()
        n = VX.shape[0]
        out = np.empty((n, 2))
        ex, ey = self.evader[:, 0:1], self.evader[:, 1:2]
        for K in np.unique(self.count).tolist():
            rows = np.flatnonzero(self.count == K)
            x = VX[rows, :K] - ex[rows]
            y = VY[rows, :K] - ey[rows]
            xn, yn = np.roll(x, -1, axis=1), np.roll(y, -1, axis=1)
            cross = x * yn - xn * y
            a6 = 3.0 * cross.sum(axis=1)
            cx = ((x + xn) * cross).sum(axis=1) / a6
            cy = ((y + yn) * cross).sum(axis=1) / a6
            out[rows, 0] = self.evader[rows, 0] + cx
            out[rows, 1] = self.evader[rows, 1] + cy
        return out

    def farthest_vertices(self) -> F64:
        """The vertex farthest from the evader (first in canonical order on ties)."""
        VX, VY = self.vertices()
        valid = np.arange(VX.shape[1])[None, :] < self.count[:, None]
        rx, ry = VX - self.evader[:, 0:1], VY - self.evader[:, 1:2]
        dist = np.where(valid, np.hypot(rx, ry), -np.inf)
        k = np.argmax(dist, axis=1)
        ar = np.arange(VX.shape[0])
        return np.column_stack([VX[ar, k], VY[ar, k]])


#: Below this many states :func:`evader_cells` computes each cell with the scalar code
#: (:func:`encircle.voronoi_cells._cell_parts`): the vectorised pass costs some hundreds
#: of numpy calls whatever the number of states, more than a few scalar cells. The last
#: steps of a batch, when only its longest games still run, are played this way.
SCALAR_BELOW = 32


def _scalar_cells(E: F64, P: F64, b: F64) -> BatchCells:
    """:func:`evader_cells` state by state, by the scalar cell itself.

    Stores what the scalar code computes before it rotates the vertices to the canonical
    start and moves them back to absolute coordinates: the evader-centred vertices in
    clipping order, the relabelled owners and the shared edges (moved by the evader with
    the same additions), i.e. what the vectorised pass computes.
    """
    n, N = P.shape[0], P.shape[1]
    parts = [_cell_parts(E[r], P[r], float(b[r])) for r in range(n)]
    K = max((len(part[4]) for part in parts), default=0)
    # flat Python lists, one array each at the end (the same values, padding and all)
    xs, ys = [0.0] * (n * K), [0.0] * (n * K)
    own = [BOUNDARY] * (n * K)
    cnt = [0] * n
    nan = float("nan")
    shared = [nan] * (n * N * 4)
    for r, (_, ex, ey, _, poly, owners, edges) in enumerate(parts):
        c = len(poly)
        cnt[r] = c
        base = r * K
        xs[base : base + c] = [v[0] for v in poly]
        ys[base : base + c] = [v[1] for v in poly]
        own[base : base + c] = owners
        base = r * N * 4
        for i, edge in enumerate(edges):
            if edge is not None:
                x0, y0, x1, y1 = edge
                k = base + 4 * i
                shared[k : k + 4] = (x0 + ex, y0 + ey, x1 + ex, y1 + ey)
    return BatchCells(
        evader=E,
        X=np.array(xs, dtype=float).reshape(n, K),
        Y=np.array(ys, dtype=float).reshape(n, K),
        owners=np.array(own, dtype=np.intp).reshape(n, K),
        count=np.array(cnt, dtype=np.intp),
        shared=np.array(shared, dtype=float).reshape(n, N, 2, 2),
    )


def _kernel_cells(E: F64, P: F64, b: F64) -> BatchCells:
    """:func:`evader_cells` by the compiled kernel (:mod:`encircle._kernels.voronoi`).

    The kernel is the scalar cell's code state by state (the same bits); the vertices'
    padding past ``count`` is zeros and :data:`BOUNDARY`, as in :func:`_scalar_cells`.
    """
    Ec = np.ascontiguousarray(E, dtype=float)
    Pc = np.ascontiguousarray(P, dtype=float)
    bc = np.ascontiguousarray(b, dtype=float)
    X, Y, own, cnt, shared, _ = kernels.load("voronoi").evader_cells(
        Ec, Pc, bc, GEOM_RTOL, SUBTRACTION_ULPS * _EPS, ON_EVADER_TOLS, False
    )
    return _of_kernel(E, X, Y, own, cnt, shared)


def _of_kernel(E: F64, X: F64, Y: F64, own: Any, cnt: Any, shared: F64) -> BatchCells:
    """The :class:`BatchCells` of a kernel's arrays (its integers as ``intp``)."""
    return BatchCells(
        evader=E,
        X=X,
        Y=Y,
        owners=own.astype(np.intp, copy=False),
        count=cnt.astype(np.intp, copy=False),
        shared=shared,
    )


def _remember(E: F64, P: F64, b: F64, cells: BatchCells) -> None:
    """Make ``cells`` read-only and this thread's last call of :func:`evader_cells`."""
    for a in (cells.X, cells.Y, cells.owners, cells.count, cells.shared):
        a.setflags(write=False)
    _LAST.call = (E, P, E.tobytes(), P.tobytes(), b.copy(), cells)


#: Each thread's last call of :func:`evader_cells` (attribute ``call``: its ``E`` and ``P``
#: (the objects), the bytes of ``E``, ``P`` and the box sizes, and the cells): one per
#: thread, so that batches played in several threads at once never see another's cells.
_LAST = threading.local()


def evader_cells(E: F64, P: F64, box_half_size: F64) -> BatchCells:
    """The evader's Voronoi cell of every state, bit for bit :func:`evader_cell`.

    Parameters
    ----------
    E : ndarray, shape (n, 2)
        Evader positions (finite).
    P : ndarray, shape (n, N, 2)
        Pursuer positions (finite).
    box_half_size : ndarray, shape (n,)
        Half-side (> 0) of each state's virtual box.

    Returns
    -------
    BatchCells
        Read-only arrays. A call with the very arrays ``E`` and ``P`` of the previous
        call, holding the same bytes, and box sizes of the same bytes (the Voronoi
        strategy and a Voronoi evader, which the engine gives the same state) returns the
        previous call's cells: the same inputs give the same numbers.
    """
    b = np.asarray(box_half_size, dtype=float)
    last: tuple[Any, ...] | None = getattr(_LAST, "call", None)
    if (
        last is not None
        and last[0] is E
        and last[1] is P
        and b.shape == last[4].shape
        and E.tobytes() == last[2]
        and P.tobytes() == last[3]
        and b.tobytes() == last[4].tobytes()
    ):
        cells: BatchCells = last[5]
        return cells
    cells = _evader_cells(E, P, b)
    _remember(E, P, b, cells)
    return cells


def voronoi_step(
    E: F64, P: F64, box_half_size: F64, ur: F64, box: NDArray[np.bool_]
) -> tuple[BatchCells, F64, NDArray[np.bool_]]:
    """The cells of :func:`evader_cells` and the Voronoi strategy's inputs, compiled.

    For the kernels' backend only (:func:`encircle.kernels.enabled`): one pass computes
    the cells, the inputs ``U.toward(midpoint - p)`` (the evader itself for a pursuer
    without a shared edge) and whether the box cuts each cell, the values
    :meth:`encircle.batch.strategies._Voronoi.act` computes from the cells. The cells are
    remembered as :func:`evader_cells` remembers its own, so a Voronoi evader of the same
    step finds them.

    Parameters
    ----------
    E, P, box_half_size
        As :func:`evader_cells` (C-contiguous floats).
    ur : ndarray, shape (n,)
        The pursuers' speed bounds.
    box : ndarray of bool, shape (n,)
        Their norms: the box (True) or the disk (False).

    Returns
    -------
    cells : BatchCells
    U : ndarray, shape (n, N, 2)
    clipped : ndarray of bool, shape (n,)
    """
    b = np.asarray(box_half_size, dtype=float)
    X, Y, own, cnt, shared, U, clipped = kernels.load("voronoi").voronoi_inputs(
        E, P, b, ur, box, GEOM_RTOL, SUBTRACTION_ULPS * _EPS, ON_EVADER_TOLS
    )
    cells = _of_kernel(E, X, Y, own, cnt, shared)
    _remember(E, P, b, cells)
    return cells, U, clipped


def _evader_cells(E: F64, P: F64, b: F64) -> BatchCells:
    """:func:`evader_cells` computed (``b``: the box sizes as a float array)."""
    if kernels.enabled():
        return _kernel_cells(E, P, b)
    n, N = P.shape[0], P.shape[1]
    if n < SCALAR_BELOW:
        return _scalar_cells(E, P, b)
    rel = P - E[:, None, :]
    absolute = np.maximum(np.abs(E).max(axis=1), np.abs(P).max(axis=(1, 2)))
    local = np.maximum(np.maximum(1.0, b), np.abs(rel).max(axis=(1, 2)))
    tol = GEOM_RTOL * local + SUBTRACTION_ULPS * _EPS * absolute
    dx, dy = rel[..., 0], rel[..., 1]
    d = py_hypot(dx, dy)  # (n, N)
    has_line = ~(d <= (ON_EVADER_TOLS * tol)[:, None])
    with np.errstate(divide="ignore", invalid="ignore"):
        ax, ay = dx / d, dy / d
        hyp_a = py_hypot(ax, ay)  # the clip's tol * math.hypot(a0, a1), exact
    cc = 0.5 * d
    mb = -b
    # room for the box and one vertex more per clip (the most a convex clip adds; a rare
    # row that needs more widens the arrays): no copies while the cells grow
    room = 4 + N + 1
    polys = _Polys(
        X=np.zeros((n, room)),
        Y=np.zeros((n, room)),
        own=np.full((n, room), BOUNDARY, dtype=np.intp),
        cnt=np.full(n, 4, dtype=np.intp),
    )
    polys.X[:, :4] = np.column_stack([b, b, mb, mb])
    polys.Y[:, :4] = np.column_stack([mb, b, b, mb])
    for i in range(N):
        rows = np.flatnonzero(has_line[:, i])
        _clip_all(polys, rows, ax[rows, i], ay[rows, i], hyp_a[rows, i], cc[rows, i], i, tol[rows])
    cnt = polys.cnt
    K = int(cnt.max())
    X, Y, own = polys.X[:, :K], polys.Y[:, :K], polys.own[:, :K]
    kk = np.arange(K)[None, :]
    valid = kk < cnt[:, None]
    Xn, Yn = _successor(X, cnt), _successor(Y, cnt)
    long_edge = _above(Xn - X, Yn - Y, tol[:, None])
    # every pursuer's edges at once: an edge is a pursuer's if its bisector carries it, or
    # it was created by that pursuer's clip; the scalar loop's relabelling of boundary
    # edges changes no later pursuer's test, so the first pursuer claiming one keeps it
    A_x, A_y, C = ax[:, :, None], ay[:, :, None], cc[:, :, None]
    with np.errstate(invalid="ignore"):
        on = np.abs(A_x * X[:, None, :] + A_y * Y[:, None, :] - C) <= tol[:, None, None]
    on_n = _successor(on, cnt)
    label = np.arange(N)[None, :, None]
    edges = (
        valid[:, None, :]
        & has_line[:, :, None]
        & ((on & on_n & long_edge[:, None, :]) | (own[:, None, :] == label))
    )
    ecount = _count_last(edges)  # (n, N): edges of each pursuer
    any_edge = ecount > 0
    ex2, ey2 = np.concatenate([X, Xn], axis=1), np.concatenate([Y, Yn], axis=1)  # (n, 2K)
    lo, hi = _edge_ends(X, Y, Xn, Yn, cnt, ax, ay, edges, ecount)
    shared = np.full((n, N, 2, 2), np.nan)
    shared[:, :, 0, 0] = _row_gather(ex2, lo)
    shared[:, :, 0, 1] = _row_gather(ey2, lo)
    shared[:, :, 1, 0] = _row_gather(ex2, hi)
    shared[:, :, 1, 1] = _row_gather(ey2, hi)
    shared[~any_edge] = np.nan
    # a boundary edge carried by some bisectors goes to the first of them (the scalar
    # loop relabels it at the first pursuer that finds it): claims applied last to first
    boundary = own == BOUNDARY
    own = own.copy()
    for i in range(N - 1, -1, -1):
        claim = edges[:, i, :] & boundary
        if claim.any():
            own[claim] = i
    shared = shared + E[:, None, None, :]
    return BatchCells(evader=E, X=X, Y=Y, owners=own, count=cnt, shared=shared)
