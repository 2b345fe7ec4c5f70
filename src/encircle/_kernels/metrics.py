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
  the state is safe, ``succ[i]`` the sum of the ``j`` of its edges, at most ``N - 1``;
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

__all__ = ["hull_pass"]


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
    # cross[a, b, c] for a < b < c (the other entries unused); for every ordered triple
    # (i, j, k) of distinct pursuers, its sorted triple's flat index in cross and whether
    # the permutation is odd
    cross = np.empty((n, n, n))
    flat = cross.reshape(n * n * n)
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
    for s in range(S):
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
            continue
        qx = E[s, 0]
        qy = E[s, 1]
        low = math.inf
        nan = False
        for i in range(n):
            sj = 0
            has = False
            for j in range(n):
                if j == i:
                    continue
                edge = True
                for k in range(n):
                    if k == i or k == j:  # noqa: SIM109 (plain comparisons, compiled)
                        continue
                    # left: the sorted triple's orientation, flipped if (i, j, k) is odd
                    if (flat[sorted_at[i, j, k]] > 0.0) == odd_at[i, j, k]:
                        edge = False
                        break
                if edge:
                    has = True
                    sj += j
            if not has:
                continue
            on[i, s] = True
            jn = sj if sj < n - 1 else n - 1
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
            safe[s] = True
            if low >= 0.0:
                inside[s] = True
                out[s] = low
    return safe, inside, on, succ
