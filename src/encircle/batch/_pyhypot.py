""":func:`math.hypot` of many pairs at once, with the same bits as the scalar call.

CPython's ``math.hypot(x, y)`` (3.10 and later) is not the C library's ``hypot`` that
:func:`numpy.hypot` calls: the two differ in the last bit for about 0.5% of inputs. The
scalar Voronoi cell (:mod:`encircle.voronoi_cells`) uses ``math.hypot``, so the batched
cell needs its values. CPython computes it as follows (its ``vector_norm``, documented in
``Modules/mathmodule.c``), with ``m = max(|x|, |y|)``:

1. ``m == 0`` gives 0; otherwise ``scale = 2**-e`` with ``m = f * 2**e``, ``0.5 <= f < 1``
   (``frexp``), a lossless scaling;
2. each scaled coordinate ``v`` is squared exactly (``hi = v*v`` and its rounding error
   ``lo``), and the squares are added to ``csum = 1.0`` by Fast2Sum (``csum + hi`` and its
   exact error), the errors in two separate accumulators ``frac1`` (of the squares) and
   ``frac2`` (of the sums);
3. ``h = sqrt((csum - 1.0) + (frac1 + frac2))``, then one differential correction: ``-h*h``
   is added the same way and ``h += ((csum - 1.0) + (frac1 + frac2)) / (2.0 * h)``;
4. the result is ``h / scale``.

Every step is an IEEE operation on doubles, so it vectorises exactly; the exact product
error is Dekker's ``mul12`` (Veltkamp splitting), which gives the same error as the fused
multiply-add CPython may use (the error of a product is exactly representable). Inputs
whose largest magnitude is subnormal or not finite are left to :func:`math.hypot` itself.

The first call checks the vectorised values against :func:`math.hypot` on a fixed sample
(including ties and extreme exponents); if any differs (another interpreter's algorithm),
every later call uses :func:`math.hypot` element by element.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["py_hypot"]

F64 = NDArray[np.float64]

_SPLIT = 134217729.0  # 2**27 + 1, Veltkamp's splitting constant
_SMALLEST_NORMAL = float(np.finfo(float).tiny)


def _square(v: F64) -> tuple[F64, F64]:
    """``(v*v, exact rounding error of v*v)`` (Dekker's mul12 with Veltkamp splitting)."""
    c = _SPLIT * v
    hi_part = c - (c - v)
    lo_part = v - hi_part
    p = v * v
    err = ((hi_part * hi_part - p) + hi_part * lo_part + lo_part * hi_part) + lo_part * lo_part
    return p, err


def _neg_square(h: F64) -> tuple[F64, F64]:
    """``(-h*h, exact rounding error)``: mul12 of ``-h`` and ``h``."""
    c = _SPLIT * h
    hh = c - (c - h)
    hl = h - hh
    nh, nl = -hh, -hl  # the split of -h is minus the split of h
    p = (-h) * h
    err = ((nh * hh - p) + nh * hl + nl * hh) + nl * hl
    return p, err


def _vector_hypot(x: F64, y: F64) -> F64:
    ax, ay = np.abs(x), np.abs(y)
    m = np.maximum(ax, ay)
    ok = np.isfinite(m) & (m >= _SMALLEST_NORMAL)
    every = bool(ok.all())  # the common case: no masking needed (np.where is a full pass)
    # frexp's exponent e of a normal m is its biased exponent minus 1022; 2**-e exactly
    bits = (m if every else np.where(ok, m, 1.0)).view(np.int64)
    e = ((bits >> 52) & 0x7FF) - 1022
    scale = ((1023 - e) << 52).view(np.float64)
    # the first square added to csum = 1 with frac1 = frac2 = 0: 0.0 + z is z bit for bit
    # unless z is -0.0, and neither error term can be (see _first_term)
    csum, frac1, frac2 = _first_term(ax if every else np.where(ok, ax, 0.0), scale)
    hi, lo = _square((ay if every else np.where(ok, ay, 0.0)) * scale)
    s = csum + hi
    frac2 += (csum - s) + hi
    csum = s
    frac1 += lo
    h = np.sqrt((csum - 1.0) + (frac1 + frac2))
    hi, lo = _neg_square(h)
    s = csum + hi
    frac2 += (csum - s) + hi
    csum = s
    frac1 += lo
    corr = (csum - 1.0) + (frac1 + frac2)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = h + corr / (2.0 * h)
        h /= scale
    zero = m == 0.0
    out: F64 = np.where(zero, 0.0, h) if zero.any() else h
    if not every:
        bad = np.flatnonzero(~ok & ~zero)
        for k in bad.tolist():
            out.flat[k] = math.hypot(float(x.flat[k]), float(y.flat[k]))
    return out


def _first_term(a: F64, scale: F64) -> tuple[F64, F64, F64]:
    """``(csum, frac1, frac2)`` after adding the first square ``(a * scale)**2`` to 1.

    CPython starts from ``csum = 1.0``, ``frac1 = frac2 = 0.0`` and adds ``0.0 + lo`` and
    ``0.0 + ((1.0 - s) + hi)``; those additions of zero return their other operand, bit
    for bit, unless it is ``-0.0``: ``lo`` ends with ``+ lo_part * lo_part`` (``+0.0`` or
    positive, so never ``-0.0``), and ``(1.0 - s) + hi`` adds ``hi >= +0.0`` to a
    difference that is ``+0.0`` when zero (round to nearest), so neither is ``-0.0``.
    """
    hi, lo = _square(a * scale)
    s = 1.0 + hi
    return s, lo, (1.0 - s) + hi


def _loop_hypot(x: F64, y: F64) -> F64:
    vals = [math.hypot(a, b) for a, b in zip(x.ravel().tolist(), y.ravel().tolist(), strict=True)]
    return np.array(vals, dtype=float).reshape(x.shape)


def _sample() -> tuple[F64, F64]:
    rng = np.random.default_rng(20211)
    n = 4096
    x = rng.standard_normal(n) * np.exp2(rng.integers(-60, 60, n).astype(float))
    y = rng.standard_normal(n) * np.exp2(rng.integers(-60, 60, n).astype(float))
    ints = rng.integers(-1000, 1000, (2, 512)).astype(float)  # Pythagorean-like ties
    special = np.array(
        [[0.0, 0.0], [3.0, 4.0], [-0.0, 5.0], [1e300, 1e300], [1e-300, 3e-300], [1.0, 1e-30]]
    )
    xs = np.concatenate([x, ints[0], special[:, 0]])
    ys = np.concatenate([y, ints[1], special[:, 1]])
    return xs, ys


_VECTOR_OK: bool | None = None


def py_hypot(x: F64, y: F64) -> F64:
    """``math.hypot(x[k], y[k])`` for every element, as an array of ``x``'s shape.

    Parameters
    ----------
    x, y : ndarray
        Arrays of one shape.

    Returns
    -------
    ndarray
        Bit for bit the values of :func:`math.hypot`.
    """
    global _VECTOR_OK
    xa = np.asarray(x, dtype=float)
    ya = np.asarray(y, dtype=float)
    if _VECTOR_OK is None:
        sx, sy = _sample()
        _VECTOR_OK = bool(np.array_equal(_vector_hypot(sx, sy), _loop_hypot(sx, sy)))
    if _VECTOR_OK:
        return _vector_hypot(xa, ya)
    return _loop_hypot(xa, ya)
