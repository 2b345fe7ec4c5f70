"""The batched engine's shortcuts against the scalar computations they stand for.

Each shortcut of :mod:`encircle.batch.metrics`, :mod:`encircle.batch._sets` and
:func:`encircle.batch.engine.nearest_within` promises the scalar code's values bit for bit;
the states here are the hard ones for those promises: exact ties between edges (regular
polygons around their centre), an evader on an edge, near-collinear pursuers, scales from
1e-8 to near the largest coordinate the geometry accepts, and distances on the capture
radius itself.
"""

from __future__ import annotations

import numpy as np
import pytest

from encircle.batch import _sets
from encircle.batch.engine import nearest_within
from encircle.batch.metrics import hull_margins
from encircle.geometry import MAX_COORD, hull_margin
from encircle.geometry import hull_margins as geometry_hull_margins
from encircle.sets import InputSet


def _hard_states(n: int, scale: float, S: int, rng: np.random.Generator) -> tuple:
    turn = rng.uniform(0.0, 1.0, size=(S, 1)) * (rng.random((S, 1)) < 0.5)
    ang = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)[None, :] + turn
    P = scale * np.stack([np.cos(ang), np.sin(ang)], axis=2)
    jitter = rng.random((S, 1, 1)) < 0.3
    P = (
        P
        + scale
        * rng.choice([1e-15, 1e-13, 1e-9], size=(S, 1, 1))
        * rng.normal(size=P.shape)
        * jitter
    )
    E = scale * rng.normal(size=(S, 2)) * rng.choice([0.0, 1e-14, 0.1, 0.7, 2.0], size=(S, 1))
    on_edge = rng.random(S) < 0.1
    E[on_edge] = 0.5 * (P[on_edge, 0] + P[on_edge, 1])
    return P, E


@pytest.mark.parametrize("n", [3, 4, 5, 7, 12])
@pytest.mark.parametrize("scale", [1e-8, 1.0, 1e3, 1e75, MAX_COORD / 10])
def test_hull_margins_equal_the_scalar_margins_on_ties_and_scales(n: int, scale: float) -> None:
    rng = np.random.default_rng(n * 1000 + int(np.log10(scale) + 20))
    P, E = _hard_states(n, scale, 400, rng)
    with np.errstate(over="ignore", invalid="ignore"):
        want_traj = geometry_hull_margins(P, E)
        want_state = np.array([hull_margin(P[s], E[s]) for s in range(len(E))])
        got_traj = hull_margins(P, E)
        got_state = hull_margins(P, E, per_state=True)
    assert got_traj.tobytes() == want_traj.tobytes()
    assert got_state.tobytes() == want_state.tobytes()


def test_regular_polygon_ties_are_exact() -> None:
    # the evader at the centre of a regular polygon is equally far from every edge line
    # (up to rounding): the margin must be the scalar code's minimum, not a neighbour's
    rng = np.random.default_rng(3)
    for n in (4, 6, 8):
        ang = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
        P = np.stack([np.cos(ang), np.sin(ang)], axis=1)[None] * rng.uniform(1, 50, (200, 1, 1))
        E = np.zeros((200, 2))
        want = np.array([hull_margin(P[s], E[s]) for s in range(200)])
        assert hull_margins(P, E, per_state=True).tobytes() == want.tobytes()


def _scalar_within(d: np.ndarray, r: np.ndarray) -> np.ndarray:
    return np.array(
        [min(float(np.hypot(*row)) for row in d[s]) <= float(r[s]) for s in range(len(r))]
    )


def test_nearest_within_is_the_hypot_decision_on_the_radius() -> None:
    rng = np.random.default_rng(11)
    S, N = 3000, 5
    r = rng.choice([1e-120, 1e-3, 1.0, 5.0, 1e6, 1e130], size=S)
    d = rng.normal(size=(S, N, 2)) * r[:, None, None] * rng.uniform(0.5, 3.0, (S, 1, 1))
    # put the nearest pursuer on the radius, one ulp inside or outside, or on it exactly
    k = rng.integers(0, N, size=S)
    unit = rng.normal(size=(S, 2))
    unit /= np.hypot(unit[:, 0], unit[:, 1])[:, None]
    nudge = rng.choice([-2, -1, 0, 1, 2], size=S)
    length = r * (1.0 + nudge * np.finfo(float).eps)
    d[np.arange(S), k] = unit * length[:, None]
    axis = rng.random(S) < 0.2  # on an axis: hypot exact
    d[axis, k[axis]] = np.stack([r[axis], np.zeros(axis.sum())], axis=1)
    assert np.array_equal(nearest_within(d, r), _scalar_within(d, r))
    # huge offsets (squares overflow) and tiny ones (squares underflow)
    d2 = d * 1e160
    assert np.array_equal(nearest_within(d2, r), _scalar_within(d2, r))
    d3 = d * 1e-200
    assert np.array_equal(nearest_within(d3, r), _scalar_within(d3, r))


@pytest.mark.parametrize("mix", ["box", "disk", "mixed"])
def test_input_set_rows_equal_input_set(mix: str) -> None:
    rng = np.random.default_rng({"box": 1, "disk": 2, "mixed": 3}[mix])
    S, N = 300, 4
    box = {"box": np.ones(S, bool), "disk": np.zeros(S, bool), "mixed": rng.random(S) < 0.5}[mix]
    r = rng.uniform(0.1, 3.0, size=S)
    v = rng.normal(size=(S, N, 2)) * rng.choice([0.0, 0.5, 2.0, 10.0], size=(S, N, 1))
    sets = [InputSet(float(r[s]), "inf" if box[s] else "2") for s in range(S)]
    norms = _sets.norm_of(v, box[:, None])
    proj = _sets.project(v, r[:, None], box[:, None])
    full = _sets.full_speed(v, r[:, None], box[:, None])
    tow = _sets.toward(v, r[:, None], box[:, None])
    for s in range(S):
        for i in range(N):
            assert norms[s, i] == sets[s].norm_of(v[s, i])
            assert proj[s, i].tobytes() == np.asarray(sets[s].project(v[s, i])).tobytes()
            assert full[s, i].tobytes() == np.asarray(sets[s].full_speed(v[s, i])).tobytes()
            assert tow[s, i].tobytes() == np.asarray(sets[s].toward(v[s, i])).tobytes()
