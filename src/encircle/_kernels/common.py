"""Scalar helpers shared by the kernels: CPython's ``math.hypot``."""

from __future__ import annotations

import math
from typing import Any

import numba
from llvmlite import ir  # type: ignore[import-untyped]  # (numba's own dependency)
from numba import types
from numba.extending import intrinsic

__all__ = ["hypot"]

_SPLIT = 134217729.0  # 2**27 + 1, Veltkamp's splitting constant
_SMALLEST_NORMAL = 2.2250738585072014e-308
_TWO_M1024 = 2.0**-1024  # (subnormal, exact)
#: From this magnitude up, the rounding error of ``v * v`` is a float (no underflow):
#: ``fma(v, v, -v * v)`` and Dekker's mul12 both give it exactly (see :func:`_square`).
_EXACT_SQUARE = 2.0**-480


@numba.njit(cache=True)
def hypot(x: float, y: float) -> float:
    """CPython's ``math.hypot(x, y)`` (3.10 and later), written out for kernels.

    The algorithm of :mod:`encircle.batch._pyhypot` (CPython's ``vector_norm`` for two
    coordinates: a lossless power-of-two scaling, exact squares (Dekker's mul12, or the
    single ``fma`` of CPython 3.12's ``dl_mul`` where that is the same float:
    :func:`_square_lo`), Fast2Sum accumulation into ``csum = 1``, a square root and one
    differential correction), on scalars. Zero, infinite and NaN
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
    if m < _TWO_M1024:  # frexp's exponent below -1023
        # CPython: below 2**-1024 the scale 2**-e would overflow; the coordinates are
        # divided by the smallest normal (exact) and the norm multiplied back
        ax /= _SMALLEST_NORMAL
        ay /= _SMALLEST_NORMAL
        return _SMALLEST_NORMAL * _hypot_normal(ax, ay, ax if ax > ay else ay)
    return _hypot_normal(ax, ay, m)


def _float_bits_typer(typingctx: Any, x: Any) -> Any:
    """The IEEE bits of a float64 as an int64 (an LLVM bitcast: no arithmetic)."""
    sig = types.int64(types.float64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.bitcast(args[0], context.get_value_type(types.int64))

    return sig, codegen


def _bits_float_typer(typingctx: Any, x: Any) -> Any:
    """The float64 of the IEEE bits in an int64 (an LLVM bitcast)."""
    sig = types.float64(types.int64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.bitcast(args[0], context.get_value_type(types.float64))

    return sig, codegen


def _fma_typer(typingctx: Any, x: Any, y: Any, z: Any) -> Any:
    """``fma(x, y, z)``: ``x * y + z`` rounded once (LLVM's ``llvm.fma``, never contracted)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        ty = context.get_value_type(types.float64)
        fn = builder.module.declare_intrinsic("llvm.fma", [ty], ir.FunctionType(ty, [ty] * 3))
        return builder.call(fn, args)

    return sig, codegen


# (typed as Any: called inside kernels with the value only, numba supplies the context)
_float_bits: Any = intrinsic(_float_bits_typer)
_bits_float: Any = intrinsic(_bits_float_typer)
_fma: Any = intrinsic(_fma_typer)


@numba.njit(cache=True)
def _square_lo(v: float, hi: float) -> float:
    """The rounding error ``v * v - hi`` of ``hi = v * v`` (``|v| < 2``), exactly.

    Dekker's mul12 (Veltkamp's split, the exact partial products) is CPython's
    ``dl_mul`` for builds without a reliable ``fma``; CPython 3.12 and later compute the
    same error as ``fma(v, v, -hi)``. Both are exact (the same float) whenever the error
    is a float, which holds from :data:`_EXACT_SQUARE` up (no partial product and no
    error term underflows): there the single ``fma`` is used, a third of the latency;
    below it, mul12 as before. So the value is the mul12 value for every ``v``.
    """
    if abs(v) >= _EXACT_SQUARE:
        return float(_fma(v, v, -hi))
    c = _SPLIT * v
    hp = c - (c - v)
    lp = v - hp
    return ((hp * hp - hi) + hp * lp + lp * hp) + lp * lp


@numba.njit(cache=True)
def _inverse_scale(m: float) -> float:
    """``2**-e`` with ``e`` the exponent of ``math.frexp(m)`` (``m >= 2**-1024``, finite).

    From the bits of ``m`` when ``m`` is normal and the result is too (exact: a power of
    two built from its exponent field, frexp's ``e`` being the biased exponent minus 1022);
    otherwise by ``frexp``/``ldexp`` themselves.
    """
    biased = (_float_bits(m) >> 52) & 0x7FF
    if 1 <= biased <= 2044:
        return float(_bits_float((2045 - biased) << 52))
    _, e = math.frexp(m)
    return math.ldexp(1.0, -e)


@numba.njit(cache=True)
def _hypot_normal(ax: float, ay: float, m: float) -> float:
    scale = _inverse_scale(m)
    # the first square: csum = 1 + hi, frac1 = lo, frac2 = (1 - csum) + hi
    v = ax * scale
    hi = v * v
    lo = _square_lo(v, hi)
    csum = 1.0 + hi
    frac1 = lo
    frac2 = (1.0 - csum) + hi
    # the second square, by Fast2Sum
    v = ay * scale
    hi = v * v
    lo = _square_lo(v, hi)
    s = csum + hi
    frac2 += (csum - s) + hi
    csum = s
    frac1 += lo
    h = math.sqrt((csum - 1.0) + (frac1 + frac2))
    # the correction: -h*h added the same way; the error of (-h) * h (mul12 of -h and h)
    # is that of h * h negated, every rounding being symmetric
    hi = (-h) * h
    lo = -_square_lo(h, -hi)
    s = csum + hi
    frac2 += (csum - s) + hi
    csum = s
    frac1 += lo
    corr = (csum - 1.0) + (frac1 + frac2)
    h = h + corr / (2.0 * h)
    return h / scale
