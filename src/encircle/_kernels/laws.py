"""Kernels of the law cache (:mod:`encircle.tube.explicit`): pruning, certificates, misses.

``touching_rows`` replaces :func:`encircle.tube.explicit.touching_rows`; ``certificate``
the elementwise end of a law build (``encircle.tube.explicit._certificate``);
``active_sides`` and ``agrees`` the two loops of a solver call's law check
(:meth:`encircle.tube.explicit.LawCache.active_sides` and the agreement test of
:meth:`~encircle.tube.explicit.LawCache.add`), run at every explicit-law miss.

The reference evaluates every row at every vertex of the polygon as
``(C[i, 0] * vx + C[i, 1] * vy) + C[i, 2]`` (NumPy's elementwise multiplies and adds, no
BLAS), clips the polygon by the most violated row (Sutherland-Hodgman, on Python floats)
and keeps the rows whose maximum over the final polygon reaches the drop threshold. The
kernel below does the same IEEE operations in the same order, so it keeps the same rows.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

__all__ = ["active_sides", "agrees", "certificate", "touching_rows"]


@numba.njit(cache=True)
def touching_rows(C: NDArray[np.float64], d: float, rtol: float) -> tuple[bool, NDArray[np.intp]]:
    """``(ok, keep)``: the rows of ``C`` (C-contiguous, shape ``(m, 3)``, ``m >= 1``) to keep.

    ``ok`` is False when the reference returns None (a degenerate polygon, or non-finite
    row maxima); ``keep`` is then empty. ``rtol`` is
    :data:`encircle.tube.explicit.PRUNE_RTOL`.

    Step for step the reference: the scales ``|c_2| + (|c_0| + |c_1|) d``, the thresholds
    ``-rtol * scale`` and ``(1e-3 * rtol) * scale``; per round the row values at the
    vertices, the row maxima (NaN if a value is NaN, as ``np.maximum``), the first largest
    excess over the clip threshold (the first NaN if any, as ``argmax``), and the clip.
    """
    m = C.shape[0]
    drop_below = np.empty(m)
    cut_above = np.empty(m)
    cut = 1e-3 * rtol
    neg = -rtol
    for i in range(m):
        scale = abs(C[i, 2]) + (abs(C[i, 0]) + abs(C[i, 1])) * d
        drop_below[i] = neg * scale
        cut_above[i] = cut * scale
    # the polygon: two buffers, swapped at each clip (a clip of a convex polygon adds at
    # most one vertex; the buffers are grown before a clip that could overflow them)
    cap = m + 6
    px = np.empty(cap)
    py = np.empty(cap)
    qx = np.empty(cap)
    qy = np.empty(cap)
    px[0], py[0] = -d, -d
    px[1], py[1] = d, -d
    px[2], py[2] = d, d
    px[3], py[3] = -d, d
    nv = 4
    worst = np.empty(m)
    vals = np.empty(cap)
    empty = np.empty(0, dtype=np.intp)
    for _ in range(m + 1):
        # row maxima over the vertices, NaN-propagating; the first largest excess
        j = -1
        best = 0.0
        for i in range(m):
            c0 = C[i, 0]
            c1 = C[i, 1]
            c2 = C[i, 2]
            w = (c0 * px[0] + c1 * py[0]) + c2
            for k in range(1, nv):
                v = (c0 * px[k] + c1 * py[k]) + c2
                if w != w:
                    pass
                elif v != v or v > w:
                    w = v
            worst[i] = w
            e = w - cut_above[i]
            if j < 0:
                j, best = i, e
            elif best != best:
                pass
            elif e != e or e > best:
                j, best = i, e
        if not best > 0.0:
            # nothing left to clip (or a NaN): `worst` holds the row maxima
            break
        # Sutherland-Hodgman by row j: the part of the polygon where it is <= 0 (at most
        # 2 nv vertices, one more than nv for a convex polygon)
        if 2 * nv > cap:
            cap = 2 * nv
            gx = np.empty(cap)
            gy = np.empty(cap)
            gx[:nv] = px[:nv]
            gy[:nv] = py[:nv]
            px, py = gx, gy
            qx = np.empty(cap)
            qy = np.empty(cap)
            vals = np.empty(cap)
        c0 = C[j, 0]
        c1 = C[j, 1]
        c2 = C[j, 2]
        for k in range(nv):
            vals[k] = (c0 * px[k] + c1 * py[k]) + c2
        n_out = 0
        for k in range(nv):
            k1 = k + 1 if k + 1 < nv else 0
            ax, ay, fa = px[k], py[k], vals[k]
            bx, by, fb = px[k1], py[k1], vals[k1]
            if fa <= 0.0:
                qx[n_out], qy[n_out] = ax, ay
                n_out += 1
            if (fa <= 0.0) != (fb <= 0.0):
                t = fa / (fa - fb)
                qx[n_out] = ax + t * (bx - ax)
                qy[n_out] = ay + t * (by - ay)
                n_out += 1
        px, qx = qx, px
        py, qy = qy, py
        nv = n_out
        if nv < 3:
            return False, empty
    else:
        return False, empty
    n_keep = 0
    for i in range(m):
        w = worst[i]
        if not math.isfinite(w):
            return False, empty
        if w >= drop_below[i]:
            n_keep += 1
    keep = np.empty(n_keep, dtype=np.intp)
    n_keep = 0
    for i in range(m):
        if worst[i] >= drop_below[i]:
            keep[n_keep] = i
            n_keep += 1
    return True, keep


@numba.njit(cache=True)
def certificate(
    GY: NDArray[np.float64],
    B: NDArray[np.float64],
    sign: NDArray[np.float64],
    sides: NDArray[np.intp],
    lam: NDArray[np.float64],
    Y: NDArray[np.float64],
    primal_tol: float,
    dual_tol: float,
) -> tuple[bool, NDArray[np.float64]]:
    """``(ok, C)``: the certificate of a law from its matrix products (``_QPLaws.build``).

    ``GY`` is ``side_G @ Y`` and ``lam`` the signed multipliers (both computed by NumPy:
    matrix products stay with the BLAS in both backends). The primal rows are
    ``sign * (GY - B)``, ``primal_tol`` subtracted from the constant; the dual rows (the
    active ``sides``) ``(-sign) * lam``, ``dual_tol`` subtracted: one IEEE operation per
    step, as the reference's elementwise NumPy. ``ok`` is False when ``C`` or ``Y`` has a
    non-finite entry (the reference returns None).
    """
    m = GY.shape[0]
    C = np.empty((m, 3))
    for i in range(m):
        s = sign[i]
        C[i, 0] = s * (GY[i, 0] - B[i, 0])
        C[i, 1] = s * (GY[i, 1] - B[i, 1])
        C[i, 2] = s * (GY[i, 2] - B[i, 2]) - primal_tol
    for a in range(sides.size):
        r = sides[a]
        s = -sign[r]
        C[r, 0] = s * lam[a, 0]
        C[r, 1] = s * lam[a, 1]
        C[r, 2] = s * lam[a, 2] - dual_tol
    for i in range(m):
        for k in range(3):
            v = C[i, k]
            if not math.isfinite(v):
                return False, C
    for i in range(Y.shape[0]):
        for k in range(3):
            v = Y[i, k]
            if not math.isfinite(v):
                return False, C
    return True, C


@numba.njit(cache=True)
def active_sides(
    lam: NDArray[np.float64], up_side: NDArray[np.intp], lo_side: NDArray[np.intp]
) -> tuple[bool, NDArray[np.intp]]:
    """``(ok, sides)``: the sorted sides of the non-zero multipliers of ``lam``.

    Row ``i`` with ``lam[i] > 0`` gives its upper side ``up_side[i]``, any other non-zero
    (negative, or NaN: ``NaN != 0`` and not ``> 0``) its lower side ``lo_side[i]``, as
    the reference's comprehension does. ``ok`` is False when a side is absent (``-1``:
    the reference returns None); ``sides`` is then empty.
    """
    out = np.empty(lam.size, dtype=np.intp)
    n = 0
    for i in range(lam.size):
        v = lam[i]
        if v != 0.0:
            s = up_side[i] if v > 0 else lo_side[i]
            if s < 0:
                return False, out[:0]
            out[n] = s
            n += 1
    return True, np.sort(out[:n])


@numba.njit(cache=True)
def agrees(
    Y0: NDArray[np.float64],
    Y1: NDArray[np.float64],
    Y2: NDArray[np.float64],
    y: NDArray[np.float64],
    x0: float,
    x1: float,
    tol: float,
) -> bool:
    """Whether the law ``(Y0 x0 + Y1 x1) + Y2`` is within ``tol (1 + max |y|)`` of ``y``.

    False if ``y`` holds a NaN or the lengths differ. Entry by entry the reference's
    ``abs((a * x0 + b * x1) + c - v) <= bound`` (a NaN difference fails it).
    """
    n = y.size
    if Y0.size != n:
        return False
    top = 0.0
    for i in range(n):
        v = y[i]
        if math.isnan(v):
            return False
        a = abs(v)
        if a > top:
            top = a
    bound = tol * (1.0 + top)
    for i in range(n):  # noqa: SIM110 (a loop that Numba compiles, returning at the first)
        if not abs((Y0[i] * x0 + Y1[i] * x1) + Y2[i] - y[i]) <= bound:
            return False
    return True
