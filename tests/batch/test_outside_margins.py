"""The margins of evaders outside the hull against the previous implementation.

:func:`encircle.batch.metrics._outside_margins` now gathers the hull's edges state by state
from the ``(S, n, 2)`` pursuers with one-index ``numpy.take`` and finds each state's
minimum over them in pursuer order; the previous implementation (kept here) gathered them
from the ``(n, S)`` coordinate rows. Both must give the same bytes on any edges, including
degenerate ones (zero-length edges, the evader on an edge or a vertex, signed zeros,
subnormal products, overflow to inf and NaN).
"""

from __future__ import annotations

import numpy as np
import pytest

from encircle import kernels
from encircle.batch.metrics import _outside_margins, hull_margins
from encircle.geometry import hull_margins as geometry_hull_margins
from encircle.kernels import Backend


def _previous(P: np.ndarray, E: np.ndarray, succ: np.ndarray, on: np.ndarray) -> np.ndarray:
    """The margins as the previous ``_outside_margins`` computed them (every state)."""
    S, n = P.shape[0], P.shape[1]
    XY = P.transpose(2, 1, 0).reshape(2 * n, S)
    xi, yi = XY[:n], XY[n:]
    flat = succ * S + np.arange(S)
    ex = xi.ravel()[flat] - xi
    ey = yi.ravel()[flat] - yi
    outside = np.arange(S)
    e_from, e_rows = np.nonzero(on[:, outside])
    s_idx = outside[e_rows]
    a = np.stack([xi[e_from, s_idx], yi[e_from, s_idx]], axis=1)
    ab = np.stack([ex[e_from, s_idx], ey[e_from, s_idx]], axis=1)
    qa = E[s_idx] - a
    denom = np.vecdot(ab, ab)
    nz = denom != 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.vecdot(qa, ab) / np.where(nz, denom, 1.0)
    t = np.where(nz, np.minimum(1.0, np.maximum(0.0, t)), 0.0)
    rest = qa - t[:, None] * ab
    dist = np.hypot(rest[:, 0], rest[:, 1])
    nearest = np.full(S, np.inf)
    np.minimum.at(nearest, s_idx, dist)
    out: np.ndarray = -nearest[outside]
    return out


def _edges(rng: np.random.Generator, S: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Random vertex masks (at least one vertex per state) and successors."""
    on = rng.random((n, S)) < 0.6
    on[rng.integers(0, n, S), np.arange(S)] = True
    succ = rng.integers(0, n, (n, S))
    return succ, on


def _current(P: np.ndarray, E: np.ndarray, succ: np.ndarray, on: np.ndarray) -> np.ndarray:
    out = np.full(P.shape[0], 7.0)
    _outside_margins(P, E, succ, on, np.arange(P.shape[0]), out)
    return out


@pytest.mark.parametrize("n", [3, 5, 12])
def test_outside_margins_are_the_previous_ones(n: int) -> None:
    rng = np.random.default_rng(n)
    S = 4000
    P = rng.uniform(-100, 100, (S, n, 2))
    E = rng.uniform(-150, 150, (S, 2))
    k = S // 8
    P[:k, 1] = P[:k, 0]  # coincident pursuers: zero-length edges
    P[k : 2 * k] = np.round(P[k : 2 * k] / 25) * 25  # lattice: exact ties
    E[k : 2 * k] = np.round(E[k : 2 * k] / 25) * 25
    E[2 * k : 3 * k] = P[2 * k : 3 * k, 0]  # the evader on a vertex
    E[3 * k : 4 * k] = 0.5 * (P[3 * k : 4 * k, 0] + P[3 * k : 4 * k, 1])  # on an edge
    P[4 * k : 5 * k] *= 1e-300  # tiny, subnormal products
    P[5 * k : 6 * k] = np.where(P[5 * k : 6 * k] > 0, 0.0, -0.0)  # signed zeros
    E[5 * k : 6 * k] = np.where(E[5 * k : 6 * k] > 0, 0.0, -0.0)
    succ, on = _edges(rng, S, n)
    got = _current(P, E, succ, on)
    assert got.tobytes() == _previous(P, E, succ, on).tobytes()


def test_outside_margins_on_overflowing_states() -> None:
    # products overflow to inf and inf / inf makes NaN: the same values (and NaNs)
    rng = np.random.default_rng(99)
    S, n = 2000, 6
    P = rng.uniform(-1, 1, (S, n, 2)) * 10.0 ** rng.uniform(140, 170, (S, 1, 1))
    E = rng.uniform(-1, 1, (S, 2)) * 10.0 ** rng.uniform(140, 170, (S, 1))
    succ, on = _edges(rng, S, n)
    with np.errstate(all="ignore"):
        got = _current(P, E, succ, on)
        want = _previous(P, E, succ, on)
    assert np.isnan(want).any() and np.isfinite(want).any()
    assert got.tobytes() == want.tobytes()


@pytest.mark.parametrize("backend", ["python", "numba"])
def test_outside_margins_of_real_hulls(backend: Backend) -> None:
    # states with the evader outside the hull, through hull_margins (either pass)
    if backend == "numba" and not kernels.available():
        pytest.skip("Numba is not installed")
    rng = np.random.default_rng(5)
    S, n = 3000, 7
    P = rng.uniform(-10, 10, (S, n, 2))
    E = rng.uniform(-40, 40, (S, 2))
    E[:100] = 0.5 * (P[:100, 0] + P[:100, 1])  # on a segment (on the hull's, sometimes)
    want = np.array([geometry_hull_margins(P[s][None], E[s][None])[0] for s in range(S)])
    assert (want < 0).sum() > S // 2
    with kernels.use(backend):
        got = hull_margins(P, E)
    assert got.tobytes() == want.tobytes()
