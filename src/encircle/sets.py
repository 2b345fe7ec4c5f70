"""Input sets of the agents and the single-integrator dynamics, eq. (1) of the paper.

The paper bounds inputs in the infinity norm (a box, eq. (2)); much of the pursuit
literature uses the Euclidean norm (a disk). :class:`InputSet` supports both with the same
operations: support function, membership, projection, scaling a direction to "full speed"
(the set's boundary), extreme points, and polygonal inner and outer approximations used
where a QP needs a polyhedron.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle._validate import as_nonnegative
from encircle.errors import ValidationError

__all__ = ["Norm", "NORMS", "InputSet", "step"]

Norm = Literal["inf", "2"]
NORMS: tuple[str, ...] = ("inf", "2")

#: Relative tolerance of :meth:`InputSet.contains`. Inputs are produced by projections and
#: QP solutions whose rounding error is a few ulps of the radius; 1e-9 is far above that and
#: far below any physically meaningful speed difference.
CONTAINS_RTOL = 1e-9

#: Up to this many vectors, :meth:`InputSet.toward` computes on Python floats (the same
#: operations as its array path; cheaper for a few vectors).
_FLOAT_ROWS = 64


def _as_vectors(a: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(a, dtype=float)
    if arr.shape[-1:] != (2,):
        raise ValidationError(f"expected vectors of shape (..., 2), got shape {arr.shape}")
    return arr


@dataclass(frozen=True)
class InputSet:
    """A centred ball ``{u : ||u||_norm <= radius}`` in the plane.

    Parameters
    ----------
    radius : float
        The speed bound (``u_{e,max}`` or ``u_{p,max}`` in eq. (2)); must be finite, >= 0.
    norm : {"inf", "2"}
        ``"inf"`` is the paper's box, ``"2"`` the Euclidean disk.
    """

    radius: float
    norm: Norm = "inf"

    def __post_init__(self) -> None:
        if self.norm not in NORMS:
            raise ValidationError(f"norm must be one of {NORMS}, got {self.norm!r}")
        object.__setattr__(self, "radius", as_nonnegative(self.radius, "radius"))

    # -- norms -----------------------------------------------------------------------
    def norm_of(self, u: ArrayLike) -> NDArray[np.float64]:
        """Norm of each vector of ``u`` (shape ``(..., 2)``) in this set's norm."""
        v = _as_vectors(u)
        if self.norm == "inf":
            return np.asarray(np.max(np.abs(v), axis=-1))
        return np.hypot(v[..., 0], v[..., 1])

    def dual_norm_of(self, a: ArrayLike) -> NDArray[np.float64]:
        """Dual norm of each row of ``a``: 1-norm for the box, 2-norm for the disk."""
        v = _as_vectors(a)
        if self.norm == "inf":
            return np.abs(v[..., 0]) + np.abs(v[..., 1])
        return np.hypot(v[..., 0], v[..., 1])

    # -- set operations -----------------------------------------------------------------
    def support(self, a: ArrayLike) -> NDArray[np.float64]:
        """Support function ``h(a) = max_{u in set} a . u = radius * ||a||_*``."""
        return self.radius * self.dual_norm_of(a)

    def contains(self, u: ArrayLike, rtol: float = CONTAINS_RTOL) -> NDArray[np.bool_]:
        """Whether each vector of ``u`` lies in the (closed) set, up to ``rtol * radius``."""
        return self.norm_of(u) <= self.radius * (1.0 + rtol) + 1e-300

    def project(self, u: ArrayLike) -> NDArray[np.float64]:
        """Euclidean projection of each vector of ``u`` onto the set.

        For the box this clips each coordinate; for the disk it scales radially. A vector
        already inside is returned unchanged (bit for bit).
        """
        v = _as_vectors(u)
        if self.norm == "inf":
            return np.clip(v, -self.radius, self.radius)
        n = self.norm_of(v)
        scale = np.where(n > self.radius, self.radius / np.where(n > self.radius, n, 1.0), 1.0)
        return v * scale[..., None]

    def full_speed(self, direction: ArrayLike) -> NDArray[np.float64]:
        """Scale each direction onto the set's boundary ("full speed" in this norm).

        A zero direction maps to the zero input. For the box the result is the boundary
        point on the ray (not the corner): moving "straight at" a target stays straight.
        """
        d = _as_vectors(direction)
        if d.shape == (2,):
            d0, d1 = d.item(0), d.item(1)
            if math.isfinite(d0) and math.isfinite(d1):
                return np.array(self.full_speed_xy(d0, d1))
        # normalise by the largest coordinate first: no overflow for tiny directions
        m = np.max(np.abs(d), axis=-1)
        unit = d / np.where(m > 0, m, 1.0)[..., None]
        n = np.where(m > 0, self.norm_of(unit), 1.0)
        return np.where((m > 0)[..., None], unit * (self.radius / n)[..., None], 0.0)

    def full_speed_xy(self, d0: float, d1: float) -> tuple[float, float]:
        """:meth:`full_speed` of one finite direction ``(d0, d1)``, on floats.

        The same operations as the array path (the division by the largest coordinate,
        the norm of the unit direction, by :func:`numpy.hypot` for the disk, and the
        scaling by ``radius / norm``), so the same bits; ``(0.0, 0.0)`` for a zero
        direction.
        """
        peak = max(abs(d0), abs(d1))
        if not peak > 0:
            return 0.0, 0.0
        u0, u1 = d0 / peak, d1 / peak
        size = max(abs(u0), abs(u1)) if self.norm == "inf" else float(np.hypot(u0, u1))
        s = self.radius / size
        return u0 * s, u1 * s

    def toward(self, offset: ArrayLike) -> NDArray[np.float64]:
        """Full speed along ``offset`` without overshoot: ``offset`` itself if it fits.

        This is the Direct Charge move: the input that brings the agent as close as
        possible to a target at ``offset`` along the straight line.
        """
        d = _as_vectors(offset)
        if d.ndim <= 2 and 0 < d.size <= 2 * _FLOAT_ROWS:
            flat: list[float] = d.ravel().tolist()
            if all(map(math.isfinite, flat)):
                return np.array(self.toward_flat(flat)).reshape(d.shape)
        n = self.norm_of(d)
        return np.where((n <= self.radius)[..., None], d, self.full_speed(d))

    def toward_flat(self, flat: list[float]) -> list[float]:
        """:meth:`toward` of finite vectors given flat, ``[x0, y0, x1, y1, ...]``.

        The same values, bit for bit, as the array path of :meth:`toward` (the same IEEE
        operations on each vector: the norm, and for a vector outside the set the division
        by its largest coordinate and the scaling by ``radius / norm``; the Euclidean norms
        by :func:`numpy.hypot`, as :meth:`norm_of` computes them), on Python floats: for a
        few vectors several times cheaper than the array formulation.

        Parameters
        ----------
        flat : list of float
            The coordinates of the vectors, all finite (not checked).

        Returns
        -------
        list of float
            The inputs, flat in the same order.
        """
        r = self.radius
        if self.norm == "inf":
            # the box norm is the largest coordinate, the divisor of the unit direction too.
            # The array path scales the unit direction u = (x / m, y / m) by
            # r / max(|u0|, |u1|); that maximum is exactly 1.0 (the coordinate that is the
            # maximum m gives x / |x| = +-1 exactly, the other |y| / m <= 1, rounded to at
            # most 1), so the factor is r / 1.0 = r, exactly: multiply by r directly.
            out_box: list[float] = []
            it = iter(flat)
            for x, y in zip(it, it, strict=True):
                m = max(abs(x), abs(y))
                if m <= r:
                    out_box += (x, y)
                else:
                    out_box += (x / m * r, y / m * r)
            return out_box
        xs, ys = flat[0::2], flat[1::2]
        a = np.array(flat)  # (one conversion; numpy's hypot is layout-independent)
        norms = np.hypot(a[0::2], a[1::2]).tolist()
        out: list[float] = []
        ux: list[float] = []  # the unit directions of the vectors outside, for the disk
        uy: list[float] = []
        for x, y, n in zip(xs, ys, norms, strict=True):
            if n <= r:
                out += (x, y)
                continue
            m = max(abs(x), abs(y))  # > 0: the vector is outside the set
            u0, u1 = x / m, y / m
            ux.append(u0)
            uy.append(u1)
            out += (u0, u1)  # placeholders, scaled below
        if ux:
            count = len(ux)
            u = np.array(ux + uy)
            sizes = iter(np.hypot(u[:count], u[count:]).tolist())
            k = 0
            for n in norms:
                if n > r:
                    s = r / next(sizes)
                    out[k] *= s
                    out[k + 1] *= s
                k += 2
        return out

    def extreme_points(self, n_disk: int = 16) -> NDArray[np.float64]:
        """Extreme points: the 4 corners of the box, or a sample of the circle.

        A disk has infinitely many extreme points; ``n_disk`` evenly spaced ones (including
        the axes when ``n_disk`` is a multiple of 4) are returned.
        """
        if self.norm == "inf":
            r = self.radius
            return np.array([[r, r], [-r, r], [-r, -r], [r, -r]])
        ang = 2.0 * np.pi * np.arange(n_disk) / n_disk
        return self.radius * np.column_stack([np.cos(ang), np.sin(ang)])

    def halfplanes_inner(self, sides: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(A, b)`` with ``{u : A u <= b}`` contained in the set.

        The box is returned exactly (4 rows). The disk is approximated by the regular
        ``sides``-gon inscribed in it (vertices on the circle).
        """
        if self.norm == "inf":
            A = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
            return A, np.full(4, self.radius)
        A = _polygon_normals(sides)
        return A, np.full(sides, self.radius * np.cos(np.pi / sides))

    def halfplanes_outer(self, sides: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(A, b)`` with ``{u : A u <= b}`` containing the set.

        The box is exact; the disk gets the circumscribed regular ``sides``-gon (facets
        tangent to the circle), whose circumradius is ``radius / cos(pi / sides)``.
        """
        if self.norm == "inf":
            return self.halfplanes_inner(sides)
        return _polygon_normals(sides), np.full(sides, self.radius)


def _polygon_normals(sides: int) -> NDArray[np.float64]:
    if sides < 4:
        raise ValidationError(f"polygon approximation needs at least 4 sides, got {sides}")
    ang = 2.0 * np.pi * (np.arange(sides) + 0.5) / sides
    return np.column_stack([np.cos(ang), np.sin(ang)])


def step(position: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
    """Single-integrator step of eq. (1): ``x(t+1) = x(t) + u(t)``."""
    out: NDArray[np.float64] = np.asarray(position, dtype=float) + np.asarray(u, dtype=float)
    return out
