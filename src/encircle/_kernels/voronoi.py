"""The batched evader cells (:func:`encircle.batch.cells.evader_cells`) as a kernel.

:func:`evader_cells` is a loop over the states; each state is a line-by-line port of the
scalar cell :func:`encircle.voronoi_cells._cell_parts` on Python floats, with the same
IEEE operations in the same order:

* the tolerance (``GEOM_RTOL * local + SUBTRACTION_ULPS * eps * absolute``, maxima of
  absolute values, exact in any order), each pursuer's distance ``d = hypot(dx, dy)``
  (CPython's algorithm, :func:`encircle._kernels.common.hypot`), the "on the evader" test
  ``d <= ON_EVADER_TOLS * tol`` and the bisector ``dx / d, dy / d, 0.5 * d``;
* the box clipped by each bisector in pursuer order by :func:`_clip`, the port of
  :func:`encircle.voronoi_cells._clip` (``tol_s = tol * hypot(a0, a1)``, computed only
  when some ``s`` is within ``1e-12 tol`` of ``tol_s``'s bounds, ``s = a0 x + a1
  y - c``, Python's ``max`` of the list, the four cases, the crossing points ``x0 + t
  (x1 - x0)`` with ``t = sc / (sc - sn)``, the merge of a vertex within ``tol`` of the
  last kept one into it, the final pops): the scalar code's clipping shortcut returns
  what ``_clip`` returns, the same floats (see :func:`~encircle.voronoi_cells.
  _cell_parts_flat`), so ``_clip`` alone is the reference here;
* the shared edges by the scalar code's general rule (its special cases are that rule
  for one or two candidate edges, the same comparisons): pursuer ``i``'s edges are those
  it owns and those with both ends within ``tol`` of its bisector (``|ax x + ay y - c| <=
  tol``) that are longer than ``tol`` (``hypot > tol``); its shared edge runs from the
  end of the first minimum to that of the first maximum of ``ay * -x + ax * y`` over the
  edges' starts then their ends (Python's ``min``/``max``: replace on ``<``/``>``); a
  boundary edge among them is relabelled ``i``;
* the shared edges moved by the evader (``x + e_x``), the vertices left evader-centred
  and in clipping order, as :class:`~encircle.batch.cells.BatchCells` stores them; or,
  for the scalar cell (``centred``: one state, from
  :func:`encircle.voronoi_cells._cell_parts_flat`), the shared edges left
  evader-centred too and the clipping's owners besides, what ``_cell_parts`` returns.

The vertices of a state live in two scratch buffers of ``2 * (4 + N) + 2`` slots, the
polygon and the clip's output, indexed by parity (a clip at most doubles the vertices it
is given; a state that would need more, or more output columns, makes the pass start
again with larger buffers, :func:`_cells_in`: the buffers are never re-assigned inside
the loop, which keeps their reference counts out of it); the
results are padded arrays ``(n, K)`` with ``K`` the largest count (padding: zeros and
:data:`~encircle.voronoi_cells.BOUNDARY`, as the scalar path's). Nothing here depends on
the order of operations numba may choose: no ``fastmath``, so no reassociation and no
fused multiply-add.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from encircle._kernels.common import hypot

__all__ = ["cell_parts", "evader_cells", "voronoi_inputs"]

_BOUNDARY = -1  # encircle.voronoi_cells.BOUNDARY


#: A relative margin on the bound ``hypot(dx, dy) <= |dx| + |dy|`` (the sum is rounded);
#: :data:`encircle.batch.cells._SUM_MARGIN`.
_SUM_MARGIN = 1e-12

#: ``|hypot(a0, a1) - 1| < 1e-12`` for ``(a0, a1) = (dx, dy) / hypot(dx, dy)`` (finite): two
#: divisions and a hypot, each within an ulp, put it within ``4 eps`` of 1 (:func:`_clip`).
_UNIT_MARGIN = 1e-12


@numba.njit(cache=True, inline="always")
def _within(dx: float, dy: float, tol: float) -> bool:
    """``hypot(dx, dy) <= tol``, with :func:`hypot` only where the bounds do not decide.

    ``max(|dx|, |dy|) <= hypot(dx, dy) <= |dx| + |dy|`` (CPython's hypot is faithfully
    rounded, so never below the larger coordinate, a float): the comparison is decided
    without it unless ``tol`` lies between the bounds (as
    :func:`encircle.batch.cells._above`); NaN always takes the exact comparison.
    """
    ax = abs(dx)
    ay = abs(dy)
    m = ax if ax > ay else ay
    if m > tol:
        return False
    if (ax + ay) * (1.0 + _SUM_MARGIN) <= tol:
        return True
    return hypot(dx, dy) <= tol


@numba.njit(cache=True, inline="always")
def _longer(dx: float, dy: float, tol: float) -> bool:
    """``hypot(dx, dy) > tol``, decided by the bounds of :func:`_within` where they can."""
    ax = abs(dx)
    ay = abs(dy)
    m = ax if ax > ay else ay
    if m > tol:
        return True
    if (ax + ay) * (1.0 + _SUM_MARGIN) <= tol:
        return False
    return hypot(dx, dy) > tol


@numba.njit(cache=True, inline="always")
def _clip(
    F: Any,
    OB: Any,
    src: int,
    K: int,
    a0: float,
    a1: float,
    c: float,
    unit: bool,
    label: int,
    tol: float,
) -> int:
    """:func:`encircle.voronoi_cells._clip` of the polygon of parity ``src``.

    The polygons live in two buffers, parities 0 and 1: vertices ``F[2 p], F[2 p + 1]``,
    owners ``OB[p]`` (row 4 of ``F`` holds the values ``s``); the polygon ``[:K]`` of parity
    ``src`` is clipped into parity ``1 - src`` (at least ``2 K`` slots). Returns the new
    count, or ``-1`` when ``_clip`` returns the polygon as it is (``max(s) <= tol_s``).
    (Two buffers indexed by parity, not arrays passed and swapped: the same values,
    without reference counting in the loop.)

    ``tol_s = tol * hypot(a0, a1)`` is only compared with the values ``s`` (and ``-s``).
    With ``unit`` (``(a0, a1) = (dx, dy) / d`` for a finite ``d = hypot(dx, dy)``: a unit
    vector to a few ulps), ``tol_s`` lies in ``[tol (1 - m), tol (1 + m)]`` for
    :data:`_UNIT_MARGIN` ``m``; when no ``|s|`` falls in that band, every comparison has
    the same outcome with ``tol`` itself, and the ``hypot`` is not computed.
    """
    dst = 1 - src
    xs = 2 * src
    ys = xs + 1
    xd = 2 * dst
    yd = xd + 1
    band_lo = tol * (1.0 - _UNIT_MARGIN)
    band_hi = tol * (1.0 + _UNIT_MARGIN)
    decided = unit
    for k in range(K):
        v = a0 * F[xs, k] + a1 * F[ys, k] - c
        F[4, k] = v
        av = abs(v)
        if not (av < band_lo or av > band_hi):  # (NaN: undecided)
            decided = False
    tol_s = tol if decided else tol * hypot(a0, a1)
    # Python's max of the list: the first item, replaced by a larger one
    smax = F[4, 0]
    for k in range(1, K):
        if F[4, k] > smax:
            smax = F[4, k]
    if smax <= tol_s:
        return -1
    neg_tol_s = -tol_s
    n = 0
    lx = math.nan  # the last vertex kept, which a vertex within tol of it merges into
    ly = math.nan
    for k in range(K):
        kn = k + 1 if k + 1 < K else 0
        x0 = F[xs, k]
        y0 = F[ys, k]
        owner = OB[src, k]
        sc = F[4, k]
        sn = F[4, kn]
        if sc <= tol_s:
            if sn <= tol_s:
                vx = x0
                vy = y0
                vo = owner
            elif sc >= neg_tol_s:  # on the line, next outside: the clip edge starts here
                vx = x0
                vy = y0
                vo = label
            else:  # inside, next outside: keep it, and leave through edge k
                if n > 0 and _within(x0 - lx, y0 - ly, tol):
                    OB[dst, n - 1] = owner
                else:
                    F[xd, n] = x0
                    F[yd, n] = y0
                    OB[dst, n] = owner
                    n += 1
                    lx = x0
                    ly = y0
                t = sc / (sc - sn)
                vx = x0 + t * (F[xs, kn] - x0)
                vy = y0 + t * (F[ys, kn] - y0)
                vo = label
        elif sn < neg_tol_s:  # outside -> strictly inside: enter through edge k
            t = sc / (sc - sn)
            vx = x0 + t * (F[xs, kn] - x0)
            vy = y0 + t * (F[ys, kn] - y0)
            vo = owner
        else:  # outside -> outside or on the line: nothing
            continue
        if n > 0 and _within(vx - lx, vy - ly, tol):
            # zero-length edge from the last vertex to this one: the merged vertex (the
            # last kept one's coordinates) starts this one's edge
            OB[dst, n - 1] = vo
        else:
            F[xd, n] = vx
            F[yd, n] = vy
            OB[dst, n] = vo
            n += 1
            lx = vx
            ly = vy
    while n > 3 and _within(F[xd, n - 1] - F[xd, 0], F[yd, n - 1] - F[yd, 0], tol):
        n -= 1
    return n


@numba.njit(cache=True)
def _cells_in(
    E: Any,
    P: Any,
    b: Any,
    GEOM_RTOL: float,
    ulps_eps: float,
    ON_EVADER_TOLS: float,
    centred: bool,
    cap: int,
    W: int,
) -> Any:
    """:func:`evader_cells` in buffers of ``cap`` slots and outputs ``W`` wide, or overflow.

    Returns ``(ok, cap_needed, K, AX, AY, AO, count, shared, AC)``: with ``ok`` the
    padded outputs (``K`` the widest cell); without, the room the state that overflowed
    needed (the caller starts again with more: every state's numbers are the same
    whatever the buffers' sizes, which are never re-assigned here).
    """
    n = E.shape[0]
    N = P.shape[1]
    AX = np.zeros((n, W))
    AY = np.zeros((n, W))
    AO = np.full((n, W), _BOUNDARY, dtype=np.int64)
    AC = np.full((n, W), _BOUNDARY, dtype=np.int64)
    count = np.zeros(n, dtype=np.int64)
    shared = np.full((n, N, 2, 2), np.nan)
    # scratch: the polygon and the clip's output (two parities), the values, the edges
    F = np.empty((5, cap))
    OB = np.empty((2, cap), dtype=np.int64)
    edg = np.empty(cap, dtype=np.int64)
    rx = np.empty(N)
    ry = np.empty(N)
    lax = np.empty(N)
    lay = np.empty(N)
    lc = np.empty(N)
    has = np.zeros(N, dtype=np.bool_)
    Kmax = 0
    for r in range(n):
        ex = E[r, 0]
        ey = E[r, 1]
        br = b[r]
        absolute = max(abs(ex), abs(ey))
        local = max(1.0, br)
        for i in range(N):
            x = P[r, i, 0]
            y = P[r, i, 1]
            absolute = max(absolute, max(abs(x), abs(y)))
            rx[i] = x - ex
            ry[i] = y - ey
            local = max(local, max(abs(rx[i]), abs(ry[i])))
        tol = GEOM_RTOL * local + ulps_eps * absolute
        on_evader = ON_EVADER_TOLS * tol
        mb = -br
        F[0, 0] = br
        F[1, 0] = mb
        F[0, 1] = br
        F[1, 1] = br
        F[0, 2] = mb
        F[1, 2] = br
        F[0, 3] = mb
        F[1, 3] = mb
        for k in range(4):
            OB[0, k] = _BOUNDARY
        cur = 0  # the parity holding the polygon
        K = 4
        for i in range(N):
            dx = rx[i]
            dy = ry[i]
            d = hypot(dx, dy)
            if d <= on_evader:
                has[i] = False
                continue
            has[i] = True
            a0 = dx / d
            a1 = dy / d
            c = 0.5 * d
            lax[i] = a0
            lay[i] = a1
            lc[i] = c
            if cap < 2 * K:  # no room for the most a clip can emit: again, larger
                return False, 2 * K, K, AX, AY, AO, count, shared, AC
            m = _clip(F, OB, cur, K, a0, a1, c, d < math.inf, i, tol)
            if m >= 0:
                cur = 1 - cur
                K = m
        xr = 2 * cur
        yr = xr + 1
        if K > W:
            return False, cap, K, AX, AY, AO, count, shared, AC
        for k in range(K):
            AC[r, k] = OB[cur, k]
        # the shared edges, by the scalar general rule (see the module docstring)
        for i in range(N):
            if not has[i]:
                continue
            ax = lax[i]
            ay = lay[i]
            c = lc[i]
            # edge k is pursuer i's: owned, or both ends on the line and longer than tol
            ne = 0
            first_on = abs(ax * F[xr, 0] + ay * F[yr, 0] - c) <= tol
            on_k = first_on
            for k in range(K):
                kn = k + 1 if k + 1 < K else 0
                on_n = first_on if kn == 0 else abs(ax * F[xr, kn] + ay * F[yr, kn] - c) <= tol
                mine = OB[cur, k] == i
                if not mine and on_k and on_n:
                    mine = _longer(F[xr, kn] - F[xr, k], F[yr, kn] - F[yr, k], tol)
                if mine:
                    edg[ne] = k  # the edges, in index order
                    ne += 1
                on_k = on_n
            if ne == 0:
                continue
            # ends: the starts of the edges, then their ends; Python's first minimum and
            # first maximum of the tangent coordinate (replaced on < and > only)
            lo = edg[0]
            hi = lo
            vlo = ay * -F[xr, lo] + ax * F[yr, lo]
            vhi = vlo
            for j in range(1, 2 * ne):
                if j < ne:
                    k = edg[j]
                else:
                    k = edg[j - ne] + 1
                    if k == K:
                        k = 0
                v = ay * -F[xr, k] + ax * F[yr, k]
                if v < vlo:
                    vlo = v
                    lo = k
                if v > vhi:
                    vhi = v
                    hi = k
            if centred:
                shared[r, i, 0, 0] = F[xr, lo]
                shared[r, i, 0, 1] = F[yr, lo]
                shared[r, i, 1, 0] = F[xr, hi]
                shared[r, i, 1, 1] = F[yr, hi]
            else:
                shared[r, i, 0, 0] = F[xr, lo] + ex
                shared[r, i, 0, 1] = F[yr, lo] + ey
                shared[r, i, 1, 0] = F[xr, hi] + ex
                shared[r, i, 1, 1] = F[yr, hi] + ey
            for j in range(ne):
                k = edg[j]
                if OB[cur, k] == _BOUNDARY:
                    OB[cur, k] = i
        for k in range(K):
            AX[r, k] = F[xr, k]
            AY[r, k] = F[yr, k]
            AO[r, k] = OB[cur, k]
        count[r] = K
        Kmax = max(Kmax, K)
    return True, cap, Kmax, AX, AY, AO, count, shared, AC


@numba.njit(cache=True)
def evader_cells(
    E: Any,
    P: Any,
    b: Any,
    GEOM_RTOL: float,
    ulps_eps: float,
    ON_EVADER_TOLS: float,
    centred: bool,
) -> Any:
    """The arrays of :class:`~encircle.batch.cells.BatchCells` for ``n`` states.

    Parameters
    ----------
    E : ndarray, shape (n, 2)
    P : ndarray, shape (n, N, 2)
    b : ndarray, shape (n,)
        Evaders, pursuers and box half-sides (finite, ``b > 0``), C-contiguous floats.
    GEOM_RTOL, ulps_eps, ON_EVADER_TOLS : float
        :data:`~encircle.geometry.GEOM_RTOL`, ``SUBTRACTION_ULPS * eps`` (the scalar
        code's product, evaluated first) and :data:`~encircle.voronoi_cells.ON_EVADER_TOLS`.
    centred : bool
        Leave the shared edges in the evader-centred frame (what the scalar cell's
        ``_cell_parts`` returns) instead of moving them by the evader.

    Returns
    -------
    X, Y : ndarray, shape (n, K)
    owners : ndarray of int64, shape (n, K)
    count : ndarray of int64, shape (n,)
    shared : ndarray, shape (n, N, 2, 2)
        As :func:`encircle.batch.cells.evader_cells` stores them (evader-centred if
        ``centred``).
    clip_owners : ndarray of int64, shape (n, K)
        The owners before the shared-edge relabelling (the clipping's labels: the third
        entry of each vertex of the scalar ``_cell_parts``).
    """
    N = P.shape[1]
    cap = 2 * (4 + N) + 2
    W = 4 + N + 1
    while True:
        ok, need, K, AX, AY, AO, count, shared, AC = _cells_in(
            E, P, b, GEOM_RTOL, ulps_eps, ON_EVADER_TOLS, centred, cap, W
        )
        if ok:
            return (
                AX[:, :K].copy(),
                AY[:, :K].copy(),
                AO[:, :K].copy(),
                count,
                shared,
                AC[:, :K].copy(),
            )
        cap = max(need, 2 * cap)
        W = max(K, 2 * W)


@numba.njit(cache=True, inline="always")
def _toward(d0: float, d1: float, r: float, is_box: bool) -> Any:
    """:func:`encircle.batch._sets.toward` of one vector: ``d`` if it fits, else full speed.

    The same operations: the norm (``max(|d_0|, |d_1|)``, or the C library's ``hypot`` as
    :func:`numpy.hypot`), then for full speed the division by the larger coordinate and
    the product with ``r / norm`` of that unit vector; maxima as :func:`numpy.maximum`
    (NaN propagates), so even a non-finite offset gives numpy's values (NaN), not an
    error.
    """
    a0 = abs(d0)
    a1 = abs(d1)
    m = a0 if (a0 > a1 or a0 != a0) else a1  # numpy.maximum: a NaN wins
    n = m if is_box else math.hypot(d0, d1)
    if n <= r:
        return d0, d1
    if not m > 0.0:
        return 0.0, 0.0
    u0 = d0 / m
    u1 = d1 / m
    if is_box:
        b0 = abs(u0)
        b1 = abs(u1)
        nu = b0 if (b0 > b1 or b0 != b0) else b1
    else:
        nu = math.hypot(u0, u1)
    k = r / nu
    return u0 * k, u1 * k


@numba.njit(cache=True)
def voronoi_inputs(
    E: Any,
    P: Any,
    b: Any,
    ur: Any,
    box: Any,
    GEOM_RTOL: float,
    ulps_eps: float,
    ON_EVADER_TOLS: float,
) -> Any:
    """The Voronoi strategy's step on the cells of :func:`evader_cells`, for ``n`` states.

    Each pursuer heads for the midpoint of its shared edge (``0.5 (a + b)`` of the edge's
    absolute ends), or for the evader when it has none, at
    :meth:`~encircle.sets.InputSet.toward` (:func:`_toward`): what
    :meth:`encircle.batch.strategies._Voronoi.act` computes from the cells, the same
    operations.

    Parameters
    ----------
    E, P, b
        As :func:`evader_cells`.
    ur : ndarray, shape (n,)
        The pursuers' speed bounds.
    box : ndarray of bool, shape (n,)
        The box norm (True) or the disk (False).
    GEOM_RTOL, ulps_eps, ON_EVADER_TOLS : float
        As :func:`evader_cells`.

    Returns
    -------
    X, Y, owners, count, shared
        :func:`evader_cells`'s (absolute shared edges).
    U : ndarray, shape (n, N, 2)
        The inputs.
    clipped : ndarray of bool, shape (n,)
        Whether an edge of the cell is owned by the box (after the relabelling).
    """
    X, Y, own, count, shared, _ = evader_cells(E, P, b, GEOM_RTOL, ulps_eps, ON_EVADER_TOLS, False)
    n = E.shape[0]
    N = P.shape[1]
    U = np.empty((n, N, 2))
    clipped = np.zeros(n, dtype=np.bool_)
    for r in range(n):
        for k in range(count[r]):
            if own[r, k] == _BOUNDARY:
                clipped[r] = True
                break
        ex = E[r, 0]
        ey = E[r, 1]
        rr = ur[r]
        is_box = box[r]
        for i in range(N):
            x0 = shared[r, i, 0, 0]
            if x0 != x0:  # not a neighbour: toward the evader
                tx = ex
                ty = ey
            else:
                tx = 0.5 * (x0 + shared[r, i, 1, 0])
                ty = 0.5 * (shared[r, i, 0, 1] + shared[r, i, 1, 1])
            u0, u1 = _toward(tx - P[r, i, 0], ty - P[r, i, 1], rr, is_box)
            U[r, i, 0] = u0
            U[r, i, 1] = u1
    return X, Y, own, count, shared, U, clipped


@numba.njit(cache=True)
def cell_parts(state: Any, GEOM_RTOL: float, ulps_eps: float, ON_EVADER_TOLS: float) -> Any:
    """One state's cell for :func:`encircle.voronoi_cells._cell_parts_flat`, packed flat.

    Parameters
    ----------
    state : ndarray, shape (3 + 2 N,)
        ``(e_x, e_y, b, x_0, y_0, x_1, ...)``: the evader, the box half-side and the
        pursuers, finite, ``b > 0``.
    GEOM_RTOL, ulps_eps, ON_EVADER_TOLS : float
        As :func:`evader_cells`.

    Returns
    -------
    ndarray, shape (1 + 4 K + 4 N,)
        ``K``, then the ``K`` vertices' ``x``, their ``y``, the owners after the shared-edge
        relabelling, the clipping's owners (small integers, exact as floats), then each
        pursuer's evader-centred shared edge ``(x0, y0, x1, y1)`` (NaN: none): the outputs
        of :func:`evader_cells` with ``centred`` for one state, in one array (one
        conversion to Python floats instead of six).
    """
    N = (state.shape[0] - 3) // 2
    E = np.empty((1, 2))
    E[0, 0] = state[0]
    E[0, 1] = state[1]
    b = np.empty(1)
    b[0] = state[2]
    P = np.empty((1, N, 2))
    for i in range(N):
        P[0, i, 0] = state[3 + 2 * i]
        P[0, i, 1] = state[4 + 2 * i]
    X, Y, own, cnt, shared, clip_own = evader_cells(
        E, P, b, GEOM_RTOL, ulps_eps, ON_EVADER_TOLS, True
    )
    K = cnt[0]
    out = np.empty(1 + 4 * K + 4 * N)
    out[0] = K
    for k in range(K):
        out[1 + k] = X[0, k]
        out[1 + K + k] = Y[0, k]
        out[1 + 2 * K + k] = own[0, k]
        out[1 + 3 * K + k] = clip_own[0, k]
    base = 1 + 4 * K
    for i in range(N):
        out[base + 4 * i] = shared[0, i, 0, 0]
        out[base + 4 * i + 1] = shared[0, i, 0, 1]
        out[base + 4 * i + 2] = shared[0, i, 1, 0]
        out[base + 4 * i + 3] = shared[0, i, 1, 1]
    return out
