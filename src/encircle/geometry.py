"""Planar geometry of encirclement: hulls, signed margins, capture, evader-frame angles.

Conventions
-----------
* The hull is the **closed** convex hull of the pursuers (Definition 1): an evader on an
  edge or at a vertex is encircled.
* Degenerate hulls are handled: coincident pursuers collapse to one vertex; collinear
  pursuers give a segment (or a point), which encircles only the points on it.
* Angles are measured in the evader-centred frame, counter-clockwise from the +x axis, in
  ``[0, 2*pi)``.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle._validate import as_nonnegative
from encircle.errors import ValidationError

__all__ = [
    "GEOM_RTOL",
    "SUBTRACTION_ULPS",
    "TWO_PI",
    "geom_tol",
    "geom_tols",
    "convex_hull",
    "hull_margin",
    "hull_margins",
    "is_encircled",
    "is_captured",
    "nearest_distance",
    "angles",
    "wrap_angle",
    "max_angular_gap",
    "segment_distance",
]

TWO_PI = 2.0 * math.pi

#: Relative tolerance of containment tests. Positions carry rounding error of a few ulps of
#: their magnitude (~1e-16 relative); 1e-9 relative to the configuration's scale is far above
#: that and far below any distance that matters to pursuit.
GEOM_RTOL = 1e-9

#: Rounding allowance of the subtraction ``p^i - e``, in ulps of the largest absolute
#: coordinate: a handful of ulps is the exact bound; 64 leaves room for the arithmetic that
#: follows and is still ~1e-14 relative. The part of :func:`geom_tol` that grows with the
#: distance from the origin (a game far from the origin has positions rounded to ulps of
#: its coordinates, not of its size).
SUBTRACTION_ULPS = 64.0

_ABS_RTOL = SUBTRACTION_ULPS * float(np.finfo(float).eps)


#: Largest coordinate magnitude the geometry accepts. Cross products of coordinates must
#: stay finite in float64 (max ~1.8e308), so coordinates are limited to 1e150.
MAX_COORD = 1e150


def _points(value: ArrayLike, field: str, *, single: bool = False) -> NDArray[np.float64]:
    """Validated float copy: shape (N, 2) with N >= 1 (or (2,)), finite, within MAX_COORD."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValidationError(f"{field} must be numeric coordinates, got {value!r:.80}") from exc
    ok = (
        arr.shape == (2,)
        if single
        else (arr.ndim == 2 and arr.shape[1:] == (2,) and arr.shape[0] > 0)
    )
    if not ok:
        want = "(2,)" if single else "(N, 2) with N >= 1"
        raise ValidationError(f"{field} must have shape {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValidationError(f"{field} must be finite, got {arr.tolist()!r:.80}")
    if np.any(np.abs(arr) > MAX_COORD):
        worst = float(arr.flat[int(np.argmax(np.abs(arr)))])
        raise ValidationError(
            f"{field} coordinates must be within +-{MAX_COORD:g} (beyond it their squares "
            f"overflow), got {worst!r}"
        )
    return arr


def geom_tol(pursuers: ArrayLike = (), evader: ArrayLike | None = None) -> float:
    """Absolute tolerance of a configuration's containment tests (Definition 1).

    ``GEOM_RTOL * max(1, local) + SUBTRACTION_ULPS * eps * absolute``, with ``local`` the
    largest ``|p^i - e|`` coordinate (the size of the configuration around the evader) and
    ``absolute`` the largest ``|coordinate|`` of the pursuers and the evader. The first term
    is relative to the configuration's size above unit scale, absolute (``GEOM_RTOL``)
    below it: for configurations whose size is near or below ``GEOM_RTOL`` it is not small
    compared with the configuration, and callers should pass their own tolerance (e.g.
    ``tol`` of :func:`is_encircled`). The second is the rounding of the positions
    themselves, a few ulps of their magnitude: a game moved far from the origin keeps the
    tolerance of its size (the verdict does not change with the origin) plus ~1e-14 of its
    distance from the origin.

    Parameters
    ----------
    pursuers : array_like, shape (..., N, 2)
        Pursuer positions (one configuration, or a stack of them).
    evader : array_like, shape (..., 2), optional
        The evader's position (of each configuration); without it ``local`` is the
        largest ``|coordinate|`` of the pursuers.

    Returns
    -------
    float
        The largest tolerance over the configurations given.
    """
    P = np.asarray(pursuers, dtype=float)
    absolute = float(np.max(np.abs(P))) if P.size else 0.0
    if evader is None:
        local = absolute
    else:
        E = np.asarray(evader, dtype=float)
        if E.size:
            absolute = max(absolute, float(np.max(np.abs(E))))
        local = float(np.max(np.abs(P - E[..., None, :]))) if P.size and E.size else 0.0
    return GEOM_RTOL * max(local, 1.0) + _ABS_RTOL * absolute


def geom_tols(pursuers: NDArray[np.float64], evader: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`geom_tol` of each state of a stack, ``(T, N, 2)`` and ``(T, 2)``: shape ``(T,)``.

    The same operations on each state as :func:`geom_tol` (maxima are exact in any
    order), so the same bits.
    """
    P = np.asarray(pursuers, dtype=float)
    E = np.asarray(evader, dtype=float)
    T = E.shape[0]
    if P.shape[1] == 0:
        absolute = np.abs(E).max(axis=1)
        flat: NDArray[np.float64] = GEOM_RTOL * np.ones(T) + _ABS_RTOL * absolute
        return flat
    absolute = np.maximum(np.abs(P).max(axis=(1, 2)), np.abs(E).max(axis=1))
    local = np.abs(P - E[:, None, :]).max(axis=(1, 2))
    out: NDArray[np.float64] = GEOM_RTOL * np.maximum(local, 1.0) + _ABS_RTOL * absolute
    return out


def wrap_angle(a: ArrayLike) -> NDArray[np.float64]:
    """Map angles to ``[0, 2*pi)``."""
    out = np.mod(np.asarray(a, dtype=float), TWO_PI)
    # np.mod can return exactly 2*pi for tiny negative inputs
    return np.where(out >= TWO_PI, 0.0, out)


#: The default origin of :func:`angles` (recognised by identity: ``p - (+0.0)`` is ``p``).
_ORIGIN = (0.0, 0.0)


def angles(points: ArrayLike, origin: ArrayLike = _ORIGIN) -> NDArray[np.float64]:
    """Angle of each point seen from ``origin``, in ``[0, 2*pi)`` (``alpha_i`` of Sec. IV-A).

    A point at the origin has no direction; its angle is reported as 0.
    """
    if (
        origin is _ORIGIN
        and type(points) is np.ndarray
        and points.dtype == np.float64
        and points.ndim >= 1
        and points.shape[-1] == 2
        and np.isfinite(points).all()
    ):
        # the default origin: the offsets p - (0, 0) are the points themselves, bit for bit
        return wrap_angle(np.arctan2(points[..., 1], points[..., 0]))
    try:
        p = np.asarray(points, dtype=float)
        o = np.asarray(origin, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValidationError(f"points and origin must be numeric, got {points!r:.60}") from exc
    shapes_ok = p.ndim >= 1 and p.shape[-1] == 2 and o.shape in ((2,), p.shape)
    if not (shapes_ok and np.all(np.isfinite(p)) and np.all(np.isfinite(o))):
        shape = p.shape
        raise ValidationError(f"points and origin must be finite (..., 2) coordinates, got {shape}")
    d = p - o
    if not np.all(np.isfinite(d)):
        raise ValidationError(
            f"points and origin must be finite (..., 2) coordinates, got {d.shape}"
        )
    return wrap_angle(np.arctan2(d[..., 1], d[..., 0]))


def convex_hull(points: ArrayLike) -> NDArray[np.float64]:
    """Vertices of the convex hull, counter-clockwise, without repeated or collinear points.

    Andrew's monotone chain. Returns 1 vertex for coincident input, 2 for collinear input.
    """
    pts = _points(points, "points")
    return np.array(_hull_vertices(pts.tolist()))


#: Relative error bound of the floating-point orientation determinant below, with its rounded
#: differences: each difference and product is within half an ulp, so the computed value is
#: within about 4.5 machine epsilons of ``|l| + |r|`` of the exact one (Shewchuk's filter
#: with the differences not exact); 1e-15 is above that. Below it, and below the absolute
#: floor (products that may have underflowed), the sign is decided in exact rationals.
_ORIENT_REL = 1e-15
_ORIENT_ABS = 1e-290


def _left_turn(ox: float, oy: float, ax: float, ay: float, px: float, py: float) -> bool:
    """Whether ``o -> a -> p`` turns strictly left (counter-clockwise), decided exactly.

    The floating-point determinant decides when it is clearly away from zero; otherwise the
    exact rational determinant does. So every call with the same three points gives the
    same, true answer, whatever their order in the two chains (with rounded orientations
    the two chains of the monotone chain can disagree and keep a point twice).
    """
    left = (ax - ox) * (py - oy)
    right = (ay - oy) * (px - ox)
    det = left - right
    bound = _ORIENT_REL * (abs(left) + abs(right)) + _ORIENT_ABS
    if det > bound:
        return True
    if det < -bound:
        return False
    fo_x, fo_y = Fraction(ox), Fraction(oy)
    exact = (Fraction(ax) - fo_x) * (Fraction(py) - fo_y) - (Fraction(ay) - fo_y) * (
        Fraction(px) - fo_x
    )
    return exact > 0


def _hull_vertices(pts: list[list[float]]) -> list[tuple[float, float]]:
    """Monotone chain on Python floats (the hot path of :func:`hull_margin`).

    Plain floats and tuples: for the few points of a pursuit team this is several times
    faster than any array formulation, and the arithmetic is the same IEEE arithmetic.
    """
    uniq = sorted({(x, y) for x, y in pts})
    if len(uniq) <= 2:
        return uniq
    lower: list[tuple[float, float]] = []
    for p in uniq:
        px, py = p
        while len(lower) >= 2:
            (ox, oy), (ax, ay) = lower[-2], lower[-1]
            if _left_turn(ox, oy, ax, ay, px, py):
                break
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(uniq):
        px, py = p
        while len(upper) >= 2:
            (ox, oy), (ax, ay) = upper[-2], upper[-1]
            if _left_turn(ox, oy, ax, ay, px, py):
                break
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def segment_distance(q: ArrayLike, a: ArrayLike, b: ArrayLike) -> float:
    """Euclidean distance from ``q`` to the segment ``[a, b]``."""
    qv, av, bv = (_points(v, n, single=True) for v, n in ((q, "q"), (a, "a"), (b, "b")))
    ab = bv - av
    denom = float(ab @ ab)
    s = 0.0 if denom == 0.0 else min(1.0, max(0.0, float((qv - av) @ ab) / denom))
    return float(np.hypot(*(qv - av - s * ab)))


def hull_margin(pursuers: ArrayLike, evader: ArrayLike) -> float:
    """Signed distance from the evader to the boundary of the pursuers' convex hull.

    Positive inside (the distance to the nearest edge), zero on the boundary, negative
    outside (minus the distance to the hull). A degenerate hull (a segment or a point) has
    no interior, so the margin is never positive there.
    """
    hull = convex_hull(pursuers)
    q = _points(evader, "evader", single=True)
    n = len(hull)
    if n == 1:
        return -float(np.hypot(*(q - hull[0])))
    if n == 2:
        return -segment_distance(q, hull[0], hull[1])
    nxt = np.roll(hull, -1, axis=0)
    signed = _edge_distances(hull, nxt, q[0], q[1])
    if np.all(signed >= 0):
        return float(signed.min())
    return -min(segment_distance(q, hull[i], nxt[i]) for i in range(n))


def _edge_distances(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    qx: NDArray[np.float64] | np.float64,
    qy: NDArray[np.float64] | np.float64,
) -> NDArray[np.float64]:
    """Signed distances of ``q`` to the lines of the edges ``a -> b`` (left positive)."""
    edge = b - a
    length = np.hypot(edge[:, 0], edge[:, 1])
    # inward normal of a counter-clockwise polygon is the edge rotated by +90 degrees
    out: NDArray[np.float64] = (edge[:, 0] * (qy - a[:, 1]) - edge[:, 1] * (qx - a[:, 0])) / length
    return out


def hull_margins(pursuers: ArrayLike, evader: ArrayLike) -> NDArray[np.float64]:
    """:func:`hull_margin` of every step of a trajectory, bit for bit the same values.

    Parameters
    ----------
    pursuers : array_like, shape (T, N, 2)
    evader : array_like, shape (T, 2)

    Returns
    -------
    ndarray, shape (T,)

    Notes
    -----
    The hulls are built per step (monotone chain on floats), then the signed distances to
    all the hulls' edges are computed in one vectorised pass with the same elementwise
    operations as :func:`hull_margin`; steps with the evader outside or a degenerate hull
    go through :func:`hull_margin` itself.
    """
    P = np.asarray(pursuers, dtype=float)
    E = np.asarray(evader, dtype=float)
    if P.ndim != 3 or P.shape[2] != 2 or P.shape[1] == 0 or E.shape != (P.shape[0], 2):
        raise ValidationError(
            f"pursuers must have shape (T, N, 2) and evader (T, 2), got {P.shape} and {E.shape}"
        )
    T = P.shape[0]
    out = np.empty(T)
    if T == 0:
        return out
    hulls = [_hull_vertices(step) for step in P.tolist()]
    sizes = np.array([len(h) for h in hulls])
    full = np.flatnonzero(sizes >= 3)
    for t in np.flatnonzero(sizes < 3):
        out[t] = hull_margin(P[t], E[t])
    if full.size:
        flat: list[float] = []
        for t in full.tolist():
            for v in hulls[t]:
                flat += v
        a = np.array(flat).reshape(-1, 2)
        reps = sizes[full]
        ends = np.cumsum(reps)
        starts = ends - reps
        nxt = np.arange(1, a.shape[0] + 1)
        nxt[ends - 1] = starts  # each hull's last vertex is followed by its first
        b = a[nxt]
        q = np.repeat(E[full], reps, axis=0)
        signed = _edge_distances(a, b, q[:, 0], q[:, 1])
        low = np.minimum.reduceat(signed, starts)
        inside = low >= 0
        out[full[inside]] = low[inside]
        for t in full[~inside]:
            out[t] = hull_margin(P[t], E[t])
    return out


def is_encircled(pursuers: ArrayLike, evader: ArrayLike, tol: float | None = None) -> bool:
    """Whether the evader lies in the closed convex hull (Definition 1), up to ``tol``.

    Parameters
    ----------
    pursuers : array_like, shape (N, 2)
        Finite coordinates, ``N >= 1``.
    evader : array_like, shape (2,)
        Finite coordinates.
    tol : float or None, optional
        Absolute tolerance: the evader is encircled when :func:`hull_margin` ``>= -tol``.
        A finite real number ``>= 0`` (not a bool). ``None`` (the default) means
        :func:`geom_tol` of the configuration, ``GEOM_RTOL * max(1, size)`` plus the
        coordinates' rounding (see there): relative above unit scale but *absolute*
        (``1e-9``) below it, so for a configuration whose size is near or below ``1e-9``
        the default accepts points far outside the hull relative to its size (e.g. every
        evader within ``1e-9`` of a hull of size ``1e-100``); pass an explicit ``tol``
        there. Below about ``1e-150`` the products
        in :func:`hull_margin` underflow (the margin of a point outside can come out as
        ``0.0``), so rescale such configurations instead.

    Returns
    -------
    bool

    Raises
    ------
    ValidationError
        If the coordinates are invalid, or ``tol`` is not None and not a finite real number
        ``>= 0``.
    """
    margin = hull_margin(pursuers, evader)  # validates the input
    t = geom_tol(pursuers, evader) if tol is None else as_nonnegative(tol, "tol")
    return margin >= -t


def nearest_distance(pursuers: ArrayLike, evader: ArrayLike) -> float:
    """Euclidean distance from the evader to the nearest pursuer."""
    d = _points(pursuers, "pursuers") - _points(evader, "evader", single=True)
    return float(np.min(np.hypot(d[:, 0], d[:, 1])))


def is_captured(pursuers: ArrayLike, evader: ArrayLike, capture_radius: float) -> bool:
    """Capture condition (Definition 2): some ``||p^i - e||_2 <= r_c``.

    Parameters
    ----------
    pursuers : array_like, shape (N, 2)
        Finite coordinates, ``N >= 1``.
    evader : array_like, shape (2,)
        Finite coordinates.
    capture_radius : float
        ``r_c``: a finite real number ``>= 0`` (not a bool). The test is exact (no
        tolerance); ``0`` means capture only when a pursuer is at the evader.

    Returns
    -------
    bool

    Raises
    ------
    ValidationError
        If the coordinates are invalid, or ``capture_radius`` is not a finite real number
        ``>= 0``.
    """
    r_c = as_nonnegative(capture_radius, "capture_radius")
    return nearest_distance(pursuers, evader) <= r_c


def max_angular_gap(points: ArrayLike, origin: ArrayLike = (0.0, 0.0)) -> float:
    """Largest angular gap between consecutive directions of the points around ``origin``.

    The origin is strictly inside the hull iff this gap is ``< pi`` (and no point is at the
    origin). Returns ``2*pi`` for fewer than two distinct directions.
    """
    a = np.sort(np.reshape(angles(points, origin), -1))
    if a.size < 2:
        return TWO_PI
    gaps = np.diff(np.concatenate([a, [a[0] + TWO_PI]]))
    return float(gaps.max())
