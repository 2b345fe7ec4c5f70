"""The batched egp-tmpc step's certified hits (``encircle.batch.strategies._EGPTubeMPC.act``).

:func:`guardian_hits` does, tube by tube, what the vectorised hit path of
``_EGPTubeMPC.act`` does for all live guardian tubes at once, with the same operations on
the same numbers:

* the tube is live when its episode has a row (``row[episode] >= 0``); its relative state
  is ``x0 = P[r, i, 0] - E[r, 0]``, ``x1 = P[r, i, 1] - E[r, 1]``;
* it is a candidate when its current law is eligible and ``-dom <= x0 <= dom``,
  ``-dom <= x1 <= dom`` (False for a NaN state);
* it is a hit when every certificate row (the padding rows ``(0, 0, -1)`` included, as
  the reference reads them) has ``(c0 * x0 + c1 * x1) + c2 <= 0``;
* on a hit, the head ``y_k = (a_k * x0 + b_k * x1) + c_k`` (all four rows), the input
  ``u0 = (0.0 + y0) - x0`` (``z_only``) or ``(y2 + y0) - x0``, likewise ``u1``; in the
  disk ``n2 = u0 * u0 + u1 * u1`` and, when ``n2 > r * r``, ``f = r / sqrt(n2)`` and
  ``u0 * f``, ``u1 * f``; in the box ``r`` if ``u0 > r``, else ``-r`` if ``u0 < -r``, else
  ``u0`` (a NaN stays NaN, as the reference's nested ``where``); the input written to
  ``u[r, i]``, the pending count increased and the pending state and head stored.

The misses are listed in ascending tube order, with their states, for the caller to
answer by the tube's own ``control_xy`` as the reference does.
"""

from __future__ import annotations

import math
from typing import Any

import numba

__all__ = ["guardian_hits"]


@numba.njit(cache=True)
def guardian_hits(
    row: Any,
    T_ep: Any,
    T_i: Any,
    E: Any,
    P: Any,
    elig: Any,
    domain: Any,
    rows: Any,
    heads: Any,
    z_only: Any,
    disk: Any,
    ur: Any,
    u: Any,
    pend: Any,
    px0: Any,
    px1: Any,
    ph: Any,
    miss: Any,
    mx0: Any,
    mx1: Any,
) -> int:
    """The certified hits of the live tubes; returns the number of misses.

    Parameters
    ----------
    row : ndarray of intp, shape (B,)
        Each episode's row in ``E``, ``P`` and ``u`` (-1 when it is not active).
    T_ep, T_i : ndarray of intp, shape (G,)
        Each tube's episode and pursuer.
    E : ndarray, shape (n, 2)
    P : ndarray, shape (n, N, 2)
        What the pursuers of the active episodes observe (C-contiguous float64).
    elig : ndarray of bool, shape (G,)
    domain : ndarray, shape (G,)
    rows : ndarray, shape (G, R, 3)
    heads : ndarray, shape (G, 4, 3)
    z_only, disk : ndarray of bool, shape (G,)
    ur : ndarray, shape (G,)
        Each tube's current law: eligibility, domain, certificate rows (padded with
        ``(0, 0, -1)``) and head; its plan kind, norm and input radius.
    u : ndarray, shape (n, N, 2)
        Receives the input of every hit.
    pend : ndarray of int64, shape (G,)
    px0, px1 : ndarray, shape (G,)
    ph : ndarray, shape (G, 4)
        The pending hits (count, state and head of the last), updated for every hit.
    miss : ndarray of intp, shape (G,)
    mx0, mx1 : ndarray, shape (G,)
        Receive the misses (tube and state), in ascending tube order.

    Returns
    -------
    int
        The number ``m`` of misses, in ``miss[:m]``, ``mx0[:m]``, ``mx1[:m]``.
    """
    G = T_ep.shape[0]
    R = rows.shape[1]
    m = 0
    for g in range(G):
        r = row[T_ep[g]]
        if r < 0:
            continue
        i = T_i[g]
        x0 = P[r, i, 0] - E[r, 0]
        x1 = P[r, i, 1] - E[r, 1]
        dom = domain[g]
        hit = elig[g] and (-dom <= x0) and (x0 <= dom) and (-dom <= x1) and (x1 <= dom)
        if hit:
            for j in range(R):
                if not ((rows[g, j, 0] * x0 + rows[g, j, 1] * x1) + rows[g, j, 2] <= 0.0):
                    hit = False
                    break
        if not hit:
            miss[m] = g
            mx0[m] = x0
            mx1[m] = x1
            m += 1
            continue
        for k in range(4):
            ph[g, k] = (heads[g, k, 0] * x0 + heads[g, k, 1] * x1) + heads[g, k, 2]
        if z_only[g]:
            u0 = (0.0 + ph[g, 0]) - x0
            u1 = (0.0 + ph[g, 1]) - x1
        else:
            u0 = (ph[g, 2] + ph[g, 0]) - x0
            u1 = (ph[g, 3] + ph[g, 1]) - x1
        rad = ur[g]
        if disk[g]:
            n2 = u0 * u0 + u1 * u1
            if n2 > rad * rad:
                f = rad / math.sqrt(n2)
                u0 = u0 * f
                u1 = u1 * f
        else:
            if u0 > rad:
                u0 = rad
            elif u0 < -rad:
                u0 = -rad
            if u1 > rad:
                u1 = rad
            elif u1 < -rad:
                u1 = -rad
        u[r, i, 0] = u0
        u[r, i, 1] = u1
        pend[g] += 1
        px0[g] = x0
        px1[g] = x1
    return m
