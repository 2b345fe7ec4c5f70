"""The batched hull margins' vectorised pass (:func:`encircle.batch.metrics._chunk_margins`).

:func:`hull_pass` computes, state by state, what the vectorised pass of
:func:`encircle.batch.metrics._chunk_margins` computes for all states at once, with the
same operations on the same numbers:

* the scale ``max(max |coordinate|, 1)`` (maxima, exact in any order);
* one cross product per unordered triple ``a < b < c`` (in the order of
  :func:`itertools.combinations`), ``(x_b - x_a) (y_c - y_a) - (y_b - y_a) (x_c - x_a)``,
  and the state *safe* when every ``|cross| > (ORIENT_RTOL * scale) * scale``;
* the edge ``i -> j`` when every other ``k`` turns left (the sign of the sorted triple's
  cross product, flipped for an odd permutation), ``on[i]`` when ``i`` has an edge and
  the state is safe, ``succ[i]`` the sum of the ``j`` of its edges, at most ``N - 1``
  (in a safe state, the one ``j``: the pass finds it by a scan and checks it, see
  :func:`_state`);
* the signed distance ``num / hypot(ex, ey)`` of each edge (``ex = x_succ - x_i``, ``num
  = ex (q_y - y_i) - ey (q_x - x_i)``; ``hypot`` is the C library's, as
  :func:`numpy.hypot`), their minimum ``low`` over the edges (NaN propagating, as
  :func:`numpy.minimum`), exact in any order; the pass for many states, which computes
  the exact distance only of the edges near the approximate minimum, has the same
  minimum (see :func:`~encircle.batch.metrics._chunk_margins`);
* ``safe &= low != 0``, and the margin ``low`` written where ``safe`` and ``low >= 0``.

The states outside the hull and the unsafe ones are left to the caller, which finishes
them as the vectorised pass does (from ``on`` and ``succ``).
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

__all__ = ["fold_margins", "hull_pass"]


@numba.njit(cache=True)
def _tables(n: int) -> Any:
    """For every ordered triple ``(i, j, k)``: its sorted triple's flat index, and parity."""
    sorted_at = np.zeros((n, n, n), dtype=np.int64)
    odd_at = np.zeros((n, n, n), dtype=np.bool_)
    for i in range(n):
        for j in range(n):
            for k in range(n):
                a, b, c = i, j, k
                odd = False
                if a > b:
                    a, b = b, a
                    odd = not odd
                if b > c:
                    b, c = c, b
                    odd = not odd
                if a > b:
                    a, b = b, a
                    odd = not odd
                sorted_at[i, j, k] = (a * n + b) * n + c
                odd_at[i, j, k] = odd
    return sorted_at, odd_at


@numba.njit(cache=True, inline="always")
def _state(
    P: Any,
    E: Any,
    s: int,
    orient_rtol: float,
    cross: Any,
    sorted_at: Any,
    odd_at: Any,
    on: Any,
    succ: Any,
) -> Any:
    """The pass on state ``s``: ``(safe, inside, low)``, and its columns of ``on``, ``succ``.

    ``cross`` is scratch of shape ``(n, n, n)`` (the cross products of the sorted triples).
    """
    n = P.shape[1]
    flat = cross.reshape(n * n * n)
    m = 0.0
    for i in range(n):
        m = max(m, max(abs(P[s, i, 0]), abs(P[s, i, 1])))
    scale = max(m, 1.0)
    thr = orient_rtol * scale * scale
    ok = True
    for a in range(n):
        xa = P[s, a, 0]
        ya = P[s, a, 1]
        for b in range(a + 1, n):
            d0 = P[s, b, 0] - xa
            d2 = P[s, b, 1] - ya
            for c in range(b + 1, n):
                d1 = P[s, c, 1] - ya
                d3 = P[s, c, 0] - xa
                v = d0 * d1 - d2 * d3
                cross[a, b, c] = v
                if not abs(v) > thr:
                    ok = False
    if not ok:
        return False, False, math.nan
    qx = E[s, 0]
    qy = E[s, 1]
    low = math.inf
    nan = False
    for i in range(n):
        # the edge i -> j has every other k on its left (the sorted triple's orientation,
        # flipped if (i, j, k) is odd). In a safe state these orientations are those of
        # points in general position (every |cross| is far above its rounding), so a hull
        # vertex has exactly one such j, the most clockwise of the others seen from i
        # (they lie within an angle below pi there): found by one scan, then checked; a
        # point inside the hull has none, and the check fails. The same edges as testing
        # every pair, with a third of the look-ups.
        j = 1 if i == 0 else 0
        for k in range(n):
            if k == i or k == j:  # noqa: SIM109 (plain comparisons, compiled)
                continue
            if (flat[sorted_at[i, j, k]] > 0.0) == odd_at[i, j, k]:  # k right of i -> j
                j = k
        edge = True
        for k in range(n):
            if k == i or k == j:  # noqa: SIM109
                continue
            if (flat[sorted_at[i, j, k]] > 0.0) == odd_at[i, j, k]:
                edge = False
                break
        if not edge:
            continue
        on[i, s] = True
        jn = j
        succ[i, s] = jn
        xi = P[s, i, 0]
        yi = P[s, i, 1]
        ex = P[s, jn, 0] - xi
        ey = P[s, jn, 1] - yi
        num = ex * (qy - yi) - ey * (qx - xi)
        d = num / math.hypot(ex, ey)
        if d != d:
            nan = True
        elif d < low:
            low = d
    if nan:
        low = math.nan
    if low != 0.0:
        return True, low >= 0.0, low
    return False, False, low


@numba.njit(cache=True)
def hull_pass(P: Any, E: Any, orient_rtol: float, out: Any) -> Any:
    """The vectorised pass of ``_chunk_margins`` on ``S`` states of ``n >= 3`` pursuers.

    Parameters
    ----------
    P : ndarray, shape (S, n, 2)
    E : ndarray, shape (S, 2)
        Pursuers and evaders (finite, C-contiguous).
    orient_rtol : float
        :data:`~encircle.batch.metrics.ORIENT_RTOL`.
    out : ndarray, shape (S,)
        Receives the margin of every safe state with ``low >= 0``.

    Returns
    -------
    safe : ndarray of bool, shape (S,)
        ``_chunk_margins``'s ``safe`` after ``safe &= low != 0``.
    inside : ndarray of bool, shape (S,)
        The states whose margin was written.
    on : ndarray of bool, shape (n, S)
    succ : ndarray of int64, shape (n, S)
        As ``_chunk_margins`` computes them (``succ`` meaningful where ``on``).
    """
    S = P.shape[0]
    n = P.shape[1]
    safe = np.zeros(S, dtype=np.bool_)
    inside = np.zeros(S, dtype=np.bool_)
    on = np.zeros((n, S), dtype=np.bool_)
    succ = np.zeros((n, S), dtype=np.int64)
    cross = np.empty((n, n, n))
    sorted_at, odd_at = _tables(n)
    for s in range(S):
        ok, ins, low = _state(P, E, s, orient_rtol, cross, sorted_at, odd_at, on, succ)
        if ok:
            safe[s] = True
            if ins:
                inside[s] = True
                out[s] = low
    return safe, inside, on, succ


@numba.njit(cache=True)
def fold_margins(P: Any, E: Any, idx: Any, min_margin: Any, orient_rtol: float) -> Any:
    """Fold the margins of the states inside their hull into ``min_margin``; the rest back.

    For each state ``s`` whose margin :func:`hull_pass` writes (safe, ``low >= 0``: so no
    encirclement violation), ``min_margin[idx[s]]`` becomes ``numpy.minimum`` of it and the
    margin (a NaN already there stays). The other states' margins (outside the hull, or
    not safe) are the caller's: their indices are returned, in order.

    Parameters
    ----------
    P : ndarray, shape (S, n, 2)
    E : ndarray, shape (S, 2)
        Pursuers and evaders (finite, C-contiguous), ``n >= 3``.
    idx : ndarray of int, shape (S,)
        The episode of each state.
    min_margin : ndarray, shape (B,)
        The episodes' smallest margins so far, updated in place.
    orient_rtol : float
        :data:`~encircle.batch.metrics.ORIENT_RTOL`.

    Returns
    -------
    ndarray of int64
        The states left to the caller.
    """
    S = P.shape[0]
    n = P.shape[1]
    on = np.zeros((n, S), dtype=np.bool_)
    succ = np.zeros((n, S), dtype=np.int64)
    cross = np.empty((n, n, n))
    sorted_at, odd_at = _tables(n)
    rest = np.empty(S, dtype=np.int64)
    k = 0
    for s in range(S):
        ok, ins, low = _state(P, E, s, orient_rtol, cross, sorted_at, odd_at, on, succ)
        if ok and ins:
            b = idx[s]
            if low < min_margin[b]:
                min_margin[b] = low
        else:
            rest[k] = s
            k += 1
    return rest[:k].copy()
