"""Scalar helpers shared by the kernels: CPython's ``math.hypot``."""

from __future__ import annotations

import math

import numba

__all__ = ["hypot"]

_SPLIT = 134217729.0  # 2**27 + 1, Veltkamp's splitting constant
_SMALLEST_NORMAL = 2.2250738585072014e-308


@numba.njit(cache=True)
def hypot(x: float, y: float) -> float:
    """CPython's ``math.hypot(x, y)`` (3.10 and later), written out for kernels.

    The algorithm of :mod:`encircle.batch._pyhypot` (CPython's ``vector_norm`` for two
    coordinates: a lossless power-of-two scaling, exact squares by Dekker's mul12, Fast2Sum
    accumulation into ``csum = 1``, a square root and one differential correction), on
    scalars. Zero, infinite and NaN
    inputs take CPython's branches. Bit for bit with ``math.hypot`` for every pair whose
    larger magnitude is at least ``2**-1024``; below that (distances under 1e-308, far
    inside any capture radius) the last bit may differ. Compiled inside kernels; as plain
    Python it is checked against ``math.hypot`` by the tests.
    """
    ax = abs(x)
    ay = abs(y)
    m = ax if ax > ay else ay
    if math.isinf(ax) or math.isinf(ay):
        return math.inf
    if math.isnan(m) or math.isnan(ax) or math.isnan(ay):
        return math.nan
    if m == 0.0:
        return 0.0
    _, e = math.frexp(m)
    if e < -1023:
        # CPython: below 2**-1024 the scale 2**-e would overflow; the coordinates are
        # divided by the smallest normal (exact) and the norm multiplied back
        ax /= _SMALLEST_NORMAL
        ay /= _SMALLEST_NORMAL
        return _SMALLEST_NORMAL * _hypot_normal(ax, ay, ax if ax > ay else ay)
    return _hypot_normal(ax, ay, m)


@numba.njit(cache=True)
def _hypot_normal(ax: float, ay: float, m: float) -> float:
    _, e = math.frexp(m)
    scale = math.ldexp(1.0, -e)
    # the first square: csum = 1 + hi, frac1 = lo, frac2 = (1 - csum) + hi
    v = ax * scale
    c = _SPLIT * v
    hp = c - (c - v)
    lp = v - hp
    hi = v * v
    lo = ((hp * hp - hi) + hp * lp + lp * hp) + lp * lp
    csum = 1.0 + hi
    frac1 = lo
    frac2 = (1.0 - csum) + hi
    # the second square, by Fast2Sum
    v = ay * scale
    c = _SPLIT * v
    hp = c - (c - v)
    lp = v - hp
    hi = v * v
    lo = ((hp * hp - hi) + hp * lp + lp * hp) + lp * lp
    s = csum + hi
    frac2 += (csum - s) + hi
    csum = s
    frac1 += lo
    h = math.sqrt((csum - 1.0) + (frac1 + frac2))
    # the correction: -h*h added the same way
    c = _SPLIT * h
    hh = c - (c - h)
    hl = h - hh
    nh = -hh
    nl = -hl
    hi = (-h) * h
    lo = ((nh * hh - hi) + nh * hl + nl * hh) + nl * hl
    s = csum + hi
    frac2 += (csum - s) + hi
    csum = s
    frac1 += lo
    corr = (csum - 1.0) + (frac1 + frac2)
    h = h + corr / (2.0 * h)
    return h / scale
