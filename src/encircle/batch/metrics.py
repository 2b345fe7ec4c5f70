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
no three pursuers are collinear *within rounding*: every cross product is required to
exceed :data:`ORIENT_RTOL` times the squared scale of the state, about 200 times the
largest rounding error of any evaluation order of it (``~5e-15`` times the squared scale),
so every triple's orientation is the exact one, the monotone chain decides the same way,
and both find the same edges. The signed distances to the edges are then computed with
the operations of ``encircle.geometry._edge_distances`` and their minimum (exact) is the
margin. An evader outside the hull gets minus the distance to the nearest edge segment,
computed with the operations of :func:`~encircle.geometry.segment_distance`: its dot
products of 2-vectors are :func:`numpy.vecdot`, which evaluates ``a @ b`` of 1-D arrays
with the same kernel (checked in the tests).

States with coincident or (nearly) collinear pursuers, an evader exactly on the boundary
(a zero margin, whose sign is a tie between edges), fewer than three pursuers, or more
than :data:`MAX_VECTOR_PURSUERS` pursuers (the test is ``O(N^3)`` per state) are passed to
the scalar code itself: :func:`encircle.geometry.hull_margins` of that state (the values an
episode records) or, with ``per_state=True``, :func:`encircle.geometry.hull_margin` (the
values the environments report; they differ at most in the sign of a zero).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from encircle.geometry import GEOM_RTOL, hull_margin
from encircle.geometry import hull_margins as geometry_hull_margins

__all__ = ["ORIENT_RTOL", "MAX_VECTOR_PURSUERS", "hull_margins", "step_metrics"]

F64 = NDArray[np.float64]

#: A triple of pursuers counts as safely oriented when its cross product exceeds this
#: times ``max(1, largest |coordinate|)^2``; rounding of any evaluation of it is below
#: ``5.3e-15`` of that (3 ulps of each of two products of differences of size ``2 M``).
ORIENT_RTOL = 1e-12

#: Above this many pursuers the hull test (``N (N - 1) (N - 2)`` cross products per state)
#: is left to :func:`encircle.geometry.hull_margin`.
MAX_VECTOR_PURSUERS = 12

_CHUNK = 20_000  # states per vectorised pass (bounds the temporaries to a few MB)


def _triples(n: int) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]]:
    """Ordered pairs ``(i, j)``, ``i != j``, and for each the other indices ``k``."""
    pairs = [(i, j) for i in range(n) for j in range(n) if i != j]
    Ia = np.array([p[0] for p in pairs], dtype=np.intp)
    Ja = np.array([p[1] for p in pairs], dtype=np.intp)
    K = np.array([[k for k in range(n) if k not in p] for p in pairs], dtype=np.intp)
    return Ia, Ja, K.reshape(len(pairs), max(n - 2, 0))


def _one_state(P: F64, E: F64) -> float:
    """The margin :func:`encircle.geometry.hull_margins` gives a state in a trajectory."""
    return float(geometry_hull_margins(P[None], E[None])[0])


def _chunk_margins(P: F64, E: F64, out: F64, scalar: Callable[[F64, F64], float]) -> None:
    # the states on the last axis (pairs and triples first): the reductions over the few
    # pairs and triples then combine whole rows, and every value is the one computed
    # elementwise in any layout (the same operations on the same numbers; minima and
    # boolean reductions are exact in any order)
    S, n = P.shape[0], P.shape[1]
    Ia, Ja, K = _triples(n)
    X = np.ascontiguousarray(P[..., 0].T)  # (n, S)
    Y = np.ascontiguousarray(P[..., 1].T)
    xi, yi, xj, yj = X[Ia], Y[Ia], X[Ja], Y[Ja]  # (pairs, S)
    ex, ey = xj - xi, yj - yi
    cross = ex[:, None, :] * (Y[K] - yi[:, None, :]) - ey[:, None, :] * (X[K] - xi[:, None, :])
    scale = np.maximum(np.abs(P).max(axis=(1, 2)), 1.0)
    m = cross.shape[0] * cross.shape[1]
    flat = cross.reshape(m, S)
    safe = np.logical_and.reduce(np.abs(flat) > ORIENT_RTOL * scale * scale, axis=0)
    edge = np.logical_and.reduce(cross > 0.0, axis=1) & safe[None, :]  # (pairs, S)
    qx, qy = E[:, 0], E[:, 1]
    length = np.hypot(ex, ey)
    with np.errstate(divide="ignore", invalid="ignore"):
        signed = (ex * (qy - yi) - ey * (qx - xi)) / length
    low = np.minimum.reduce(np.where(edge, signed, np.inf), axis=0)
    # a zero margin (the evader on the boundary) is a tie of +0.0 and -0.0 whose sign
    # depends on the order the scalar code visits the edges: leave it to that code
    safe &= low != 0.0
    inside = safe & (low >= 0.0)
    out[inside] = low[inside]
    outside = np.flatnonzero(safe & ~inside)
    if outside.size:
        # -min over the hull's edges of segment_distance(q, a, b), its operations
        e_pairs, e_rows = np.nonzero(edge[:, outside])
        s_idx = outside[e_rows]
        a = np.stack([xi[e_pairs, s_idx], yi[e_pairs, s_idx]], axis=1)
        ab = np.stack([ex[e_pairs, s_idx], ey[e_pairs, s_idx]], axis=1)
        qa = E[s_idx] - a
        denom = np.vecdot(ab, ab)
        nz = denom != 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.vecdot(qa, ab) / np.where(nz, denom, 1.0)
        t = np.where(nz, np.minimum(1.0, np.maximum(0.0, t)), 0.0)
        rest = qa - t[:, None] * ab
        dist = np.hypot(rest[:, 0], rest[:, 1])
        nearest = np.full(S, np.inf)
        np.minimum.at(nearest, s_idx, dist)
        out[outside] = -nearest[outside]
    for s in np.flatnonzero(~safe).tolist():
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


def step_metrics(pursuers: F64, evader: F64) -> tuple[F64, NDArray[np.bool_], F64]:
    """``(hull margin, encircled, nearest distance)`` of every state.

    The same values, bit for bit, as :func:`encircle.metrics.step_metrics` (which an
    :class:`~encircle.episode.Episode` records): the tolerance of the encirclement test is
    ``GEOM_RTOL * max(1, largest |coordinate|)``.
    """
    P = np.asarray(pursuers, dtype=float)
    E = np.asarray(evader, dtype=float)
    margins = hull_margins(P, E)
    scale = np.maximum(np.abs(P).max(axis=(1, 2)), np.abs(E).max(axis=1))
    tols = GEOM_RTOL * np.maximum(scale, 1.0)
    d = P - E[:, None, :]
    nearest = np.hypot(d[..., 0], d[..., 1]).min(axis=1)
    return margins, margins >= -tols, nearest
