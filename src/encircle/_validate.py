"""Small validators shared by the package: every message names the field and the value."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from encircle.errors import ValidationError

__all__ = [
    "as_points",
    "as_point",
    "as_matrix2",
    "as_positive",
    "as_nonnegative",
    "as_int",
    "as_seed",
]


def _short(value: Any, width: int = 80) -> str:
    """``repr(value)`` in at most ``width`` characters, ending in ``...`` when cut."""
    text = repr(value)
    return text if len(text) <= width else text[: width - 3] + "..."


def as_points(
    value: Any, field: str, *, min_count: int = 1, error: type[ValidationError] = ValidationError
) -> NDArray[np.float64]:
    """Return ``value`` as a read-only finite float array of shape ``(N, 2)``."""
    arr = _numeric_array(value, field, "an (N, 2) array of numbers", error)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise error(f"{field} must have shape (N, 2), got shape {arr.shape}")
    if arr.shape[0] < min_count:
        raise error(f"{field} needs at least {min_count} points, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise error(f"{field} must be finite, got {_short(arr.tolist())}")
    arr.setflags(write=False)
    return arr


def as_point(
    value: Any, field: str, *, error: type[ValidationError] = ValidationError
) -> NDArray[np.float64]:
    """Return ``value`` as a read-only finite float array of shape ``(2,)``."""
    arr = _numeric_array(value, field, "a point (x, y)", error)
    if arr.shape != (2,):
        raise error(f"{field} must have shape (2,), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise error(f"{field} must be finite, got {_short(arr.tolist())}")
    arr.setflags(write=False)
    return arr


def as_matrix2(
    value: Any,
    field: str,
    *,
    definite: bool,
    error: type[ValidationError] = ValidationError,
) -> NDArray[np.float64]:
    """A symmetric 2x2 weight; positive definite if ``definite``, else semidefinite.

    A scalar ``c`` means ``c * I``.
    """
    arr = _numeric_array(value, field, "a 2x2 matrix or a scalar", error)
    if arr.ndim == 0:
        if not np.isfinite(arr):
            raise error(f"{field} must be finite, got {_short(value)}")
        arr = float(arr) * np.eye(2)
    if arr.shape != (2, 2):
        raise error(f"{field} must be a 2x2 matrix or a scalar, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise error(f"{field} must be finite, got {_short(arr.tolist())}")
    # tolerances relative to the matrix's own size (a weight's scale is free: only the
    # weights' ratios matter, so 1e-20 * I is as positive definite as I)
    scale = float(np.abs(arr).max())
    if not np.allclose(arr, arr.T, rtol=0, atol=1e-12 * scale):
        raise error(f"{field} must be symmetric, got {_short(arr.tolist())}")
    arr = 0.5 * (arr + arr.T)
    lo = float(np.linalg.eigvalsh(arr)[0])
    if definite and lo <= 1e-12 * scale:
        raise error(f"{field} must be positive definite, got {_short(arr.tolist())}")
    if not definite and lo < -1e-12 * scale:
        raise error(f"{field} must be positive semidefinite, got {_short(arr.tolist())}")
    arr.setflags(write=False)
    return np.asarray(arr, dtype=float)


def as_positive(value: Any, field: str, *, error: type[ValidationError] = ValidationError) -> float:
    """A finite float > 0."""
    x = _as_float(value, field, error)
    if not x > 0:
        raise error(f"{field} must be > 0, got {_short(value)}")
    return x


def as_nonnegative(
    value: Any, field: str, *, error: type[ValidationError] = ValidationError
) -> float:
    """A finite float >= 0."""
    x = _as_float(value, field, error)
    if not x >= 0:
        raise error(f"{field} must be >= 0, got {_short(value)}")
    return x


def as_int(
    value: Any,
    field: str,
    *,
    minimum: int,
    maximum: int | None = None,
    error: type[ValidationError] = ValidationError,
) -> int:
    """An integer in ``[minimum, maximum]`` (bools and floats are rejected)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise error(f"{field} must be an integer, got {_short(value)}")
    if value < minimum:
        raise error(f"{field} must be >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise error(f"{field} must be <= {maximum}, got {_short(value)}")
    return int(value)


def as_seed(
    value: Any, field: str, *, error: type[ValidationError] = ValidationError
) -> int | None:
    """A random seed: None, or an integer >= 0 (bools and floats are rejected)."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise error(f"{field} must be an integer >= 0 or None, got {_short(value)}")
    return int(value)


def _numeric_array(
    value: Any, field: str, what: str, error: type[ValidationError]
) -> NDArray[np.float64]:
    """A float copy of ``value``; strings, booleans and ragged input are rejected."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise error(f"{field} must be {what}, got {_short(value)}") from exc
    if raw.dtype.kind not in "iuf":
        raise error(f"{field} must be {what}, got {_short(value)}")
    try:
        return np.array(raw, dtype=float)
    except (OverflowError, TypeError, ValueError) as exc:
        raise error(f"{field} must be {what}, got {_short(value)}") from exc


def _as_float(value: Any, field: str, error: type[ValidationError]) -> float:
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise error(f"{field} must be a number, got {_short(value)}")
    try:
        x = float(value)
    except OverflowError as exc:
        raise error(f"{field} must be finite, got {_short(value)}") from exc
    except (TypeError, ValueError) as exc:
        raise error(f"{field} must be a number, got {_short(value)}") from exc
    if not np.isfinite(x):
        raise error(f"{field} must be finite, got {_short(value)}")
    return x
