"""One step of the batched engine's rules in one pass (the loop of :mod:`encircle.batch.engine`).

:func:`pursuer_inputs_ok` (after the strategy's call) and :func:`advance` (after the
evader's) do, for every running episode at once, what the engine's loop does between the
policies' calls and the hull margins, with the same operations on the same numbers:

* the input checks of the common case (:func:`encircle.batch.engine.check_pursuer_inputs`
  and :func:`~encircle.batch.engine.check_evader_inputs`): every value finite, every
  pursuer's input with ``norm <= u`` and the evader's with ``norm <= w``, the norm being
  ``max(|u_0|, |u_1|)`` for the box (a maximum: exact) and the C library's ``hypot`` for
  the disk (what :func:`numpy.hypot` calls; no ``fastmath`` here, so no contraction into a
  fused multiply-add). An input that fails any of these (non-finite, or outside its set,
  even by rounding only) is *not* decided here: the kernel says so and the caller runs the
  reference checks, which raise or project;
* eq. (1): ``p + u`` and ``e + w``;
* the capture test of :func:`~encircle.batch.engine.nearest_within`: the smallest
  squared distance ``d_0 d_0 + d_1 d_1`` (two products and a sum, in that order) against
  ``r^2 (1 -+ band)``, and ``hypot`` for the states that the squares do not decide (in the
  band, a non-finite square, ``r^2`` outside ``[1e-280, 1e280]``).
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

__all__ = ["advance", "pursuer_inputs_ok"]


@numba.njit(cache=True)
def _norm(u0: float, u1: float, is_box: bool) -> float:
    """:meth:`~encircle.sets.InputSet.norm_of` of a finite input."""
    if is_box:
        a0 = abs(u0)
        a1 = abs(u1)
        return a0 if a0 > a1 else a1
    return math.hypot(u0, u1)


@numba.njit(cache=True)
def pursuer_inputs_ok(U: Any, ur: Any, box: Any) -> bool:
    """Whether every pursuer input is finite and inside its set (no rounding allowance).

    Parameters
    ----------
    U : ndarray, shape (S, N, 2)
        The strategy's inputs (float64).
    ur : ndarray, shape (S,)
        The speed bounds.
    box : ndarray of bool, shape (S,)
        The box norm (True) or the disk (False).
    """
    for s in range(U.shape[0]):
        r = ur[s]
        is_box = box[s]
        for i in range(U.shape[1]):
            u0 = U[s, i, 0]
            u1 = U[s, i, 1]
            if not (math.isfinite(u0) and math.isfinite(u1)):
                return False
            if not _norm(u0, u1, is_box) <= r:
                return False
    return True


@numba.njit(cache=True)
def advance(P: Any, E: Any, U: Any, W: Any, wr: Any, box: Any, radius: Any, band: float) -> Any:
    """Check the evader's inputs, move, and test capture, for ``S`` states of ``N`` pursuers.

    Parameters
    ----------
    P : ndarray, shape (S, N, 2)
    E : ndarray, shape (S, 2)
        The states (finite).
    U : ndarray, shape (S, N, 2)
        The pursuers' inputs, checked (:func:`pursuer_inputs_ok`).
    W : ndarray, shape (S, 2)
        The evader's inputs, as the evader returned them (float64).
    wr : ndarray, shape (S,)
        Their speed bounds.
    box : ndarray of bool, shape (S,)
        The box norm (True) or the disk (False).
    radius : ndarray, shape (S,)
        Capture radii.
    band : float
        :data:`encircle.batch.engine._CAPTURE_BAND`.

    Returns
    -------
    ok : bool
        Whether every evader input passed the checks; if not, nothing else is meaningful
        (the caller runs the reference code on the same arrays).
    Pn : ndarray, shape (S, N, 2)
    En : ndarray, shape (S, 2)
        ``P + U`` and ``E + W``.
    caught : ndarray of bool, shape (S,)
        Whether the nearest pursuer is within the capture radius.
    """
    S = P.shape[0]
    N = P.shape[1]
    Pn = np.empty((S, N, 2))
    En = np.empty((S, 2))
    caught = np.zeros(S, dtype=np.bool_)
    for s in range(S):
        w0 = W[s, 0]
        w1 = W[s, 1]
        if not (math.isfinite(w0) and math.isfinite(w1)):
            return False, Pn, En, caught
        if not _norm(w0, w1, box[s]) <= wr[s]:
            return False, Pn, En, caught
    for s in range(S):
        ex = E[s, 0] + W[s, 0]
        ey = E[s, 1] + W[s, 1]
        En[s, 0] = ex
        En[s, 1] = ey
        q = math.inf
        for i in range(N):
            x = P[s, i, 0] + U[s, i, 0]
            y = P[s, i, 1] + U[s, i, 1]
            Pn[s, i, 0] = x
            Pn[s, i, 1] = y
            d0 = x - ex
            d1 = y - ey
            v = d0 * d0 + d1 * d1
            # numpy's minimum reduction: NaN propagates (an overflow gives inf, not NaN)
            if q == q and (v < q or v != v):
                q = v
        rr = radius[s]
        r2 = rr * rr
        inside = q <= r2 * (1.0 - band)
        decided = (inside or q >= r2 * (1.0 + band)) and (
            math.isfinite(q) and r2 >= 1e-280 and r2 <= 1e280
        )
        if decided:
            caught[s] = inside
            continue
        h = math.inf
        for i in range(N):
            v = math.hypot(Pn[s, i, 0] - ex, Pn[s, i, 1] - ey)
            if h == h and (v < h or v != v):
                h = v
        caught[s] = h <= rr
    return True, Pn, En, caught
