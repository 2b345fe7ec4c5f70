"""Hull margins of many states at once, bit for bit those of :mod:`encircle.geometry`.

:func:`hull_margins` gives, for states ``(pursuers[s], evader[s])``, the same values as
:func:`encircle.geometry.hull_margins` (hence as :func:`~encircle.geometry.hull_margin`
state by state), and :func:`step_metrics` the same as :func:`encircle.metrics.step_metrics`.

How the hull is found without building it
-----------------------------------------
The geometry module builds each hull with the monotone chain and then evaluates signed
distances to its edges. Here the directed edge ``i -> j`` of two pursuers is a
counter-clockwise hull edge iff every other pursuer ``k`` is strictly to its left,
``cross_ijk = (x_j - x_i)(y_k - y_i) - (y_j - y_i)(x_k - x_i) > 0``. That is exact when
no three pursuers are collinear *within rounding*: the cross product of every triple
``a < b < c`` (one evaluation per unordered triple: the orientation of any ordering of it
is that one's sign, flipped for an odd permutation) is required to exceed
:data:`ORIENT_RTOL` times the squared scale of the state, about 200 times the largest
rounding error of any evaluation order of it (``~5e-15`` times the squared scale), so its
sign is the exact orientation, every ordering and evaluation order of the triple (the
monotone chain's included) decides the same way, and both find the same edges. The
signed distances to the edges are then computed with the operations of
``encircle.geometry._edge_distances`` and their minimum (exact) is the margin. An evader
outside the hull gets minus the distance to the nearest edge segment,
computed with the operations of :func:`~encircle.geometry.segment_distance`: its dot
products of 2-vectors are :func:`numpy.vecdot`, which evaluates ``a @ b`` of 1-D arrays
with the same kernel (checked in the tests).

States with coincident or (nearly) collinear pursuers, an evader exactly on the boundary
(a zero margin, whose sign is a tie between edges), fewer than three pursuers, or more
than :data:`MAX_VECTOR_PURSUERS` pursuers (the test is ``O(N^3)`` per state) are passed to
the scalar code itself: :func:`encircle.geometry.hull_margins` of that state (the values an
episode records) or, with ``per_state=True``, :func:`encircle.geometry.hull_margin` (the
values the environments report; they differ at most in the sign of a zero).

With compiled kernels enabled (:func:`encircle.kernels.enabled`), the hull test and the
margins of the states inside are computed state by state by
:mod:`encircle._kernels.metrics` (the same operations, the same bits); the states outside
and the unsafe ones are finished by the same code as above.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from encircle import kernels
from encircle.geometry import geom_tols, hull_margin
from encircle.geometry import hull_margins as geometry_hull_margins

__all__ = ["ORIENT_RTOL", "MAX_VECTOR_PURSUERS", "hull_margins", "step_metrics"]

F64 = NDArray[np.float64]
I64 = NDArray[np.intp]

#: A triple of pursuers counts as safely oriented when its cross product exceeds this
#: times ``max(1, largest |coordinate|)^2``; rounding of any evaluation of it is below
#: ``5.3e-15`` of that (3 ulps of each of two products of differences of size ``2 M``).
ORIENT_RTOL = 1e-12

#: Above this many pursuers the hull test (``N (N - 1) (N - 2)`` cross products per state)
#: is left to :func:`encircle.geometry.hull_margin`.
MAX_VECTOR_PURSUERS = 12

#: Up to this many states per pass (an episode's) every edge's exact distance is computed;
#: beyond, only those of the edges near the minimum (``hypot`` costs several square roots).
EXACT_ALL_STATES = 256

_CHUNK = 20_000  # states per vectorised pass (bounds the temporaries to a few MB)


@lru_cache(maxsize=32)
def _tables(n: int) -> tuple[I64, I64, I64, NDArray[np.bool_], I64]:
    """Index tables of the hull test for ``n`` pursuers.

    The coordinates of a chunk are the rows of one ``(2 n, S)`` array, ``x_0 .. x_{n-1}``
    then ``y_0 .. y_{n-1}``. Returns, for the unordered triples ``a < b < c``, the rows
    ``(x_b, y_c, y_b, x_c)`` (``hi``) and ``(x_a, y_a, y_a, x_a)`` (``lo``) whose
    differences make the cross product; for every ordered pair ``(i, j)``, ``i != j``
    (``i`` major, ``j`` minor) and every other pursuer ``k`` the triple ``{i, j, k}``
    (``where``) and whether the orientation of ``(i, j, k)`` is the opposite of that of
    ``(a, b, c)`` (``flip``: the permutation is odd; the orientation is an alternating
    function of its three points); and the pursuer ``j`` of each pair, shaped
    ``(n, n - 1, 1)`` (``other``).
    """
    pairs = [(i, j) for i in range(n) for j in range(n) if i != j]
    triples = list(itertools.combinations(range(n), 3))
    row: dict[tuple[int, ...], int] = {t: r for r, t in enumerate(triples)}
    where = np.zeros((len(pairs), max(n - 2, 0)), dtype=np.intp)
    flip = np.zeros((len(pairs), max(n - 2, 0)), dtype=bool)
    for p, (i, j) in enumerate(pairs):
        for c, k in enumerate(k for k in range(n) if k not in (i, j)):
            where[p, c] = row[tuple(sorted((i, j, k)))]
            inversions = (i > j) + (i > k) + (j > k)
            flip[p, c] = inversions % 2 == 1
    tri = np.array(triples, dtype=np.intp).reshape(len(triples), 3)
    ta, tb, tc = tri[:, 0], tri[:, 1], tri[:, 2]
    hi = np.stack([tb, n + tc, n + tb, tc])
    lo = np.stack([ta, n + ta, n + ta, ta])
    other = np.array([j for _, j in pairs], dtype=np.intp).reshape(n, max(n - 1, 0), 1)
    return hi, lo, where, flip, other


def _one_state(P: F64, E: F64) -> float:
    """The margin :func:`encircle.geometry.hull_margins` gives a state in a trajectory."""
    return float(geometry_hull_margins(P[None], E[None])[0])


def _chunk_margins(P: F64, E: F64, out: F64, scalar: Callable[[F64, F64], float]) -> None:
    # the states on the last axis (pairs and triples first): the reductions over the few
    # pairs and triples then combine whole rows, and every value is the one computed
    # elementwise in any layout (the same operations on the same numbers; minima and
    # boolean reductions are exact in any order)
    if kernels.enabled():
        _chunk_margins_kernel(P, E, out, scalar)
        return
    S, n = P.shape[0], P.shape[1]
    hi, lo, where, flip, other = _tables(n)
    XY = P.transpose(2, 1, 0).reshape(2 * n, S)  # rows x_0 .. x_{n-1}, y_0 .. y_{n-1}
    X, Y = XY[:n], XY[n:]
    # one cross product per unordered triple a < b < c: where it is safely away from zero,
    # its sign is the exact orientation, hence that of every ordering and evaluation order
    # of the triple (the monotone chain's included); the four differences are taken in
    # one subtraction of gathered rows, the products and their difference as written:
    # (x_b - x_a) (y_c - y_a) - (y_b - y_a) (x_c - x_a)
    D = XY[hi] - XY[lo]
    cross = D[0] * D[1] - D[2] * D[3]
    # max |coordinate| of each state (maxima are exact in any order: rows of (2 n, S))
    scale = np.maximum(np.abs(XY).max(axis=0), 1.0)
    safe = np.logical_and.reduce(np.abs(cross) > ORIENT_RTOL * scale * scale, axis=0)
    # i -> j is a counter-clockwise hull edge iff every (i, j, k) turns left
    left = (cross > 0.0)[where] ^ flip[:, :, None]  # (pairs, n - 2, S)
    edge = np.logical_and.reduce(left, axis=1).reshape(n, n - 1, S)
    # in a safe state every hull vertex has exactly one such edge (to its successor) and
    # every other pursuer none: the edges are (i, succ[i]) for the vertices ``on``, and
    # succ[i] is the sum of j over the edges i -> j (elsewhere it is not used: clipped to
    # a valid row only)
    on = np.logical_or.reduce(edge, axis=1) & safe[None, :]  # (n, S)
    succ = np.minimum(np.add.reduce(edge * other, axis=1), n - 1)
    flat = succ * S + np.arange(S)  # succ[i], flat
    xi, yi = X, Y
    ex = X.ravel()[flat] - xi
    ey = Y.ravel()[flat] - yi
    qx, qy = E[:, 0], E[:, 1]
    num = ex * (qy - yi) - ey * (qx - xi)
    if S <= EXACT_ALL_STATES:
        # few states: the calls that pick the edges near the minimum cost more than the
        # exact signed distance num / hypot(ex, ey) of every edge (the same elementwise
        # operations on the same numbers, so the same values); their minimum (exact in any
        # order) is the minimum over the hull's edges that the scalar code takes; dividing
        # only on them (where=) leaves the others inf and warns of no 0 / 0
        signed = np.divide(num, np.hypot(ex, ey), out=np.full((n, S), np.inf), where=on)
        low = np.minimum.reduce(signed, axis=0)
    else:
        # the signed distance of an edge is num / hypot(ex, ey); hypot costs several times a
        # square root, so the minimum is found on num / sqrt(ex^2 + ey^2) first (within a few
        # 1e-16 of it, relative: nothing can overflow below |coordinates| of 1e150, nor
        # underflow, since the edges of a safe state are longer than 3e-13 max(1, scale)),
        # and only the edges within 1e-12 of that minimum get their exact value
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            approx = np.where(on, num / np.sqrt(ex * ex + ey * ey), np.inf)
        low_ap = np.minimum.reduce(approx, axis=0)
        near = on & (approx <= low_ap + (1e-12 * (np.abs(low_ap) + np.abs(approx)) + 1e-300))
        if float(scale.max()) > 1e150 or float(np.abs(E).max()) > 1e150:  # every edge exact
            big = np.maximum(scale, np.maximum(np.abs(qx), np.abs(qy))) > 1e150
            near |= on & big[None, :]
        e_at, s_at = np.nonzero(near)
        with np.errstate(divide="ignore", invalid="ignore"):
            exact = num[e_at, s_at] / np.hypot(ex[e_at, s_at], ey[e_at, s_at])
        low = np.full(S, np.inf)
        np.minimum.at(low, s_at, exact)
    # a zero margin (the evader on the boundary) is a tie of +0.0 and -0.0 whose sign
    # depends on the order the scalar code visits the edges: leave it to that code
    safe &= low != 0.0
    inside = safe & (low >= 0.0)
    out[inside] = low[inside]
    # (nonzero of 1-D masks: flatnonzero's ravel adds calls and nothing else)
    outside = (safe & ~inside).nonzero()[0]
    if outside.size:
        _outside_margins(P, E, succ, on, outside, out)
    for s in (~safe).nonzero()[0].tolist():
        out[s] = scalar(P[s], E[s])


def _outside_margins(
    P: F64, E: F64, succ: I64, on: NDArray[np.bool_], outside: I64, out: F64
) -> None:
    """The margins of the safe states ``outside`` the hull.

    Parameters
    ----------
    P : ndarray, shape (S, n, 2)
        The pursuers of the states.
    E : ndarray, shape (S, 2)
        Their evaders.
    succ : ndarray of int, shape (n, S)
        The successor ``j`` of each hull vertex ``i`` (edge ``i -> j``; any valid row
        elsewhere).
    on : ndarray of bool, shape (n, S)
        Which pursuers are hull vertices.
    outside : ndarray of int
        The states whose evader is outside the hull.
    out : ndarray, shape (S,)
        Receives, at ``outside``, minus the distance to the nearest hull edge segment.

    Notes
    -----
    The distances are those of :func:`~encircle.geometry.segment_distance`, in its
    operations, of the evader to each hull edge ``i -> succ[i]``, gathered state by state
    from ``P`` (the same numbers as the ``(2 n, S)`` rows of :func:`_chunk_margins`, the
    same differences) as contiguous 2-vectors, whose dot products are
    :func:`numpy.vecdot`. Each state's minimum is taken by :func:`numpy.minimum.at` over
    its edges in pursuer order (exact; of NaNs, from overflowing states, the first).
    """
    # the hull's edges, state-major and in pursuer order within a state; the points are
    # gathered as rows of (S n, 2) (numpy.take: one index, the fast gather)
    S, n = P.shape[0], P.shape[1]
    e_rows, e_from = np.nonzero(on.T[outside])
    s_idx = outside[e_rows]
    pts = P.reshape(S * n, 2)
    base = s_idx * n
    a = np.take(pts, base + e_from, axis=0)
    ab = np.take(pts, base + np.take(succ, e_from * S + s_idx), axis=0) - a
    qa = np.take(E, s_idx, axis=0) - a
    denom = np.vecdot(ab, ab)
    nz = denom != 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.vecdot(qa, ab) / np.where(nz, denom, 1.0)
    t = np.where(nz, np.minimum(1.0, np.maximum(0.0, t)), 0.0)
    # qa - t ab by coordinate (the same products and differences, without broadcasting)
    dist = np.hypot(qa[:, 0] - t * ab[:, 0], qa[:, 1] - t * ab[:, 1])
    nearest = np.full(outside.size, np.inf)
    np.minimum.at(nearest, e_rows, dist)
    out[outside] = -nearest


def _chunk_margins_kernel(P: F64, E: F64, out: F64, scalar: Callable[[F64, F64], float]) -> None:
    """:func:`_chunk_margins` with its vectorised pass compiled (:mod:`encircle._kernels.metrics`).

    The kernel finds the hull edges and the margins of the states inside, as the pass
    does; the states outside and the unsafe ones are finished by the same code as there.
    """
    S = P.shape[0]
    Pc = np.ascontiguousarray(P, dtype=float)
    Ec = np.ascontiguousarray(E, dtype=float)
    res = np.empty(S)
    safe, inside, on, succ = kernels.load("metrics").hull_pass(Pc, Ec, ORIENT_RTOL, res)
    out[inside] = res[inside]
    outside = (safe & ~inside).nonzero()[0]
    if outside.size:
        _outside_margins(Pc, Ec, succ, on, outside, out)
    for s in (~safe).nonzero()[0].tolist():
        out[s] = scalar(P[s], E[s])


def hull_margins(pursuers: F64, evader: F64, *, per_state: bool = False) -> F64:
    """Signed hull margin of every state (see the module docstring).

    Parameters
    ----------
    pursuers : ndarray, shape (S, N, 2)
        Pursuer positions of ``S`` states (finite).
    evader : ndarray, shape (S, 2)
        Evader positions.
    per_state : bool
        False (default): the values :func:`encircle.geometry.hull_margins` gives (what an
        :class:`~encircle.episode.Episode` records); True: those of
        :func:`encircle.geometry.hull_margin` state by state (what the environments
        report). The two differ at most in the sign of a zero margin.

    Returns
    -------
    ndarray, shape (S,)
        Bit for bit the chosen function's values.
    """
    P = np.asarray(pursuers, dtype=float)
    E = np.asarray(evader, dtype=float)
    S, n = P.shape[0], P.shape[1]
    scalar: Callable[[F64, F64], float] = hull_margin if per_state else _one_state
    out = np.empty(S)
    if n < 3 or n > MAX_VECTOR_PURSUERS:
        for s in range(S):
            out[s] = scalar(P[s], E[s])
        return out
    for lo in range(0, S, _CHUNK):
        hi = min(S, lo + _CHUNK)
        _chunk_margins(P[lo:hi], E[lo:hi], out[lo:hi], scalar)
    return out


def fold_inside(P: F64, E: F64, idx: NDArray[np.intp], min_margin: F64) -> NDArray[np.intp] | None:
    """Fold the margins of the states inside their hull into ``min_margin``, compiled.

    ``min_margin[idx[s]]`` becomes ``numpy.minimum(min_margin[idx[s]], m_s)`` for every
    state ``s`` whose margin ``m_s`` (:func:`hull_margins`'s value) is that of an evader
    inside a safe hull (``m_s > 0``: no violation); the states left (outside, or not safe)
    are returned, for the caller to fold with :func:`hull_margins` of those states (each
    state's margin does not depend on the others). None, and nothing folded, where the
    kernels are off or the team size is not one of the vectorised pass's.

    Parameters
    ----------
    P : ndarray, shape (S, N, 2)
    E : ndarray, shape (S, 2)
        The states (finite, C-contiguous floats).
    idx : ndarray of int, shape (S,)
        The episode of each state.
    min_margin : ndarray, shape (B,)
        Updated in place.
    """
    n = P.shape[1]
    if (
        not kernels.enabled()
        or n < 3
        or n > MAX_VECTOR_PURSUERS
        or not (P.flags.c_contiguous and E.flags.c_contiguous)
    ):
        return None
    rest: NDArray[np.intp] = kernels.load("metrics").fold_margins(
        P, E, idx, min_margin, ORIENT_RTOL
    )
    return rest


def step_metrics(pursuers: F64, evader: F64) -> tuple[F64, NDArray[np.bool_], F64]:
    """``(hull margin, encircled, nearest distance)`` of every state.

    The same values, bit for bit, as :func:`encircle.metrics.step_metrics` (which an
    :class:`~encircle.episode.Episode` records): the tolerance of the encirclement test is
    :func:`~encircle.geometry.geom_tol` of each state (:func:`~encircle.geometry.geom_tols`).
    """
    P = np.asarray(pursuers, dtype=float)
    E = np.asarray(evader, dtype=float)
    margins = hull_margins(P, E)
    tols = geom_tols(P, E)
    d = P - E[:, None, :]
    nearest = np.hypot(d[..., 0], d[..., 1]).min(axis=1)
    return margins, margins >= -tols, nearest
