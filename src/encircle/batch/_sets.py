"""Input-set operations of :class:`encircle.sets.InputSet` for many episodes at once.

Every function takes per-row radii ``r`` and a per-row flag ``box`` (True: the paper's
infinity-norm box, False: the Euclidean disk), broadcast against the leading axes of the
vectors, and performs the same floating-point operations, in the same order, as the
single-set method it names, so each row's result is bit for bit the scalar one:

* the box norm is ``max(|u_0|, |u_1|)`` (a maximum is exact), the disk's ``numpy.hypot``;
* :func:`full_speed` divides by the largest coordinate, then multiplies by
  ``radius / norm`` of that unit vector;
* :func:`project` clips (box) or scales by ``radius / norm`` (disk), and leaves a vector
  inside unchanged.

Where the rows mix both norms, both branches are evaluated and each row's own one is
selected (``numpy.where``); where every row has the same norm only that one is evaluated
(the same values: ``numpy.hypot`` costs several times a maximum, and most batches are of
one norm). No branch can divide by zero or overflow, so no floating-point warning is
raised.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["norm_of", "full_speed", "toward", "project", "contains"]

F64 = NDArray[np.float64]
Mask = NDArray[np.bool_]


def norm_of(v: F64, box: Mask) -> F64:
    """:meth:`~encircle.sets.InputSet.norm_of` of each vector ``v[..., :]``."""
    v0, v1 = v[..., 0], v[..., 1]
    kind = _one_kind(box)
    if kind is True:
        return _shaped(np.maximum(np.abs(v0), np.abs(v1)), v0, box)
    if kind is False:
        return _shaped(np.hypot(v0, v1), v0, box)
    out: F64 = np.where(box, np.maximum(np.abs(v0), np.abs(v1)), np.hypot(v0, v1))
    return out


def _one_kind(box: Mask) -> bool | None:
    """True if every row is a box, False if every row is a disk, None if they mix."""
    if box.all():
        return True
    if not box.any():
        return False
    return None


def _shaped(value: F64, *operands: NDArray[np.generic]) -> F64:
    """``value`` with the shape ``numpy.where`` would give for ``operands`` (a new array)."""
    shape = np.broadcast(*operands).shape  # (the shape numpy.broadcast_shapes gives)
    if value.shape == shape:
        return value
    out: F64 = np.broadcast_to(value, shape).copy()
    return out


def full_speed(d: F64, r: F64, box: Mask) -> F64:
    """:meth:`~encircle.sets.InputSet.full_speed` of each direction (0 maps to 0)."""
    m = np.maximum(np.abs(d[..., 0]), np.abs(d[..., 1]))
    pos = m > 0
    unit = d / np.where(pos, m, 1.0)[..., None]
    n = np.where(pos, norm_of(unit, box), 1.0)
    out: F64 = np.where(pos[..., None], unit * (r / n)[..., None], 0.0)
    return out


def toward(d: F64, r: F64, box: Mask) -> F64:
    """:meth:`~encircle.sets.InputSet.toward`: ``d`` itself if it fits, else full speed."""
    out: F64 = np.where((norm_of(d, box) <= r)[..., None], d, full_speed(d, r, box))
    return out


def project(v: F64, r: F64, box: Mask) -> F64:
    """:meth:`~encircle.sets.InputSet.project` of each vector onto its set."""
    rr = r[..., None]
    clipped = np.clip(v, -rr, rr)
    if _one_kind(box) is True:
        return _shaped(clipped, clipped, box[..., None])
    n = np.hypot(v[..., 0], v[..., 1])
    big = n > r
    scale = np.where(big, r / np.where(big, n, 1.0), 1.0)
    out: F64 = np.where(box[..., None], clipped, v * scale[..., None])
    return out


def contains(v: F64, r: F64, box: Mask, rtol: float) -> Mask:
    """:meth:`~encircle.sets.InputSet.contains` of each vector, up to ``rtol * radius``."""
    out: Mask = norm_of(v, box) <= r * (1.0 + rtol) + 1e-300
    return out
