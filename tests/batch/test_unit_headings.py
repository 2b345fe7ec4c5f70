"""``unit_headings`` against :func:`math.cos` / :func:`math.sin` of each heading."""

from __future__ import annotations

import math

import numpy as np

from encircle.batch._common import HEADING_SNAP, unit_headings


def _previous(heading: np.ndarray) -> np.ndarray:
    """The per-element tuples of the previous implementation."""
    hs = heading.tolist()
    out = np.array([(math.cos(h), math.sin(h)) for h in hs], dtype=float).reshape(-1, 2)
    out[np.abs(out) < HEADING_SNAP] = 0.0
    return out


def test_unit_headings_are_the_scalar_functions() -> None:
    rng = np.random.default_rng(3)
    h = rng.uniform(-20.0, 20.0, 5000)
    h[:8] = [0.0, -0.0, math.pi, -math.pi, 0.5 * math.pi, 2.0 * math.pi, 1e-300, -1e-16]
    h[8:16] = math.pi * np.arange(-4, 4)  # components near zero: snapped
    h[16:20] = [1e22, -1e22, 5e-324, 1e300]  # hard argument reductions, a subnormal
    got = unit_headings(h)
    assert got.shape == (5000, 2)
    assert got.tobytes() == _previous(h).tobytes()
    assert unit_headings(h[::-3]).tobytes() == _previous(h[::-3]).tobytes()  # strided


def test_unit_headings_of_no_heading() -> None:
    got = unit_headings(np.empty(0))
    assert got.shape == (0, 2) and got.dtype == np.float64
