"""The fast evader_cell (floats) against the array formulation it replaced, bit for bit.

``reference_cell`` is the previous implementation of
:func:`encircle.voronoi_cells.evader_cell`, kept here verbatim in its array form (numpy
subtraction, reductions, ``geometry.angles``, ``np.roll``) as the independent slow
computation: every array of the cell must be identical, NaN where NaN.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tests.references import Vertex, clip

from encircle._validate import as_point, as_points, as_positive
from encircle.errors import ValidationError
from encircle.geometry import GEOM_RTOL, angles
from encircle.scenario import Scenario
from encircle.simulate import simulate
from encircle.voronoi_cells import (
    BOUNDARY,
    ON_EVADER_TOLS,
    SUBTRACTION_ULPS,
    EvaderCell,
    evader_cell,
)


def reference_cell(evader, pursuers, box_half_size=150.0):  # type: ignore[no-untyped-def]
    """The array formulation of evader_cell (the implementation before the float one)."""
    e = as_point(evader, "evader")
    P = as_points(pursuers, "pursuers")
    b = as_positive(box_half_size, "box_half_size")
    rel_arr = P - e
    absolute = max(float(np.abs(e).max()), float(np.abs(P).max()))
    local = max(1.0, b, float(np.abs(rel_arr).max()))
    tol = GEOM_RTOL * local + SUBTRACTION_ULPS * float(np.finfo(float).eps) * absolute
    rel = rel_arr.tolist()
    n = len(rel)
    lines: list[tuple[float, float, float] | None] = []
    for dx, dy in rel:
        d = math.hypot(dx, dy)
        lines.append(None if d <= ON_EVADER_TOLS * tol else (dx / d, dy / d, 0.5 * d))
    poly: list[Vertex] = [
        (b, -b, BOUNDARY),
        (b, b, BOUNDARY),
        (-b, b, BOUNDARY),
        (-b, -b, BOUNDARY),
    ]
    for i, line in enumerate(lines):
        if line is not None:
            poly = clip(poly, line[0], line[1], line[2], i, tol)
    K = len(poly)
    owners = [o for _, _, o in poly]
    nxt = [poly[(k + 1) % K] for k in range(K)]
    length = [math.hypot(q[0] - v[0], q[1] - v[1]) for v, q in zip(poly, nxt, strict=True)]
    shared = np.full((n, 2, 2), np.nan)
    for i, line in enumerate(lines):
        if line is None:
            continue
        ax, ay, c = line
        on = [abs(ax * x + ay * y - c) <= tol for x, y, _ in poly]
        edges = [
            k for k in range(K) if owners[k] == i or (on[k] and on[(k + 1) % K] and length[k] > tol)
        ]
        if not edges:
            continue
        ends = [poly[k][:2] for k in edges] + [nxt[k][:2] for k in edges]
        along = [ay * -x + ax * y for x, y in ends]
        lo = min(range(len(ends)), key=along.__getitem__)
        hi = max(range(len(ends)), key=along.__getitem__)
        shared[i, 0] = ends[lo]
        shared[i, 1] = ends[hi]
        for k in edges:
            if owners[k] == BOUNDARY:
                owners[k] = i
    V = np.array([(x, y) for x, y, _ in poly])
    start = int(np.argmin(angles(V)))
    vertices = np.roll(V, -start, axis=0) + e
    owner_arr = np.roll(np.array(owners, dtype=np.intp), -start)
    shared = shared + e
    return EvaderCell(
        evader=e, vertices=vertices, owners=owner_arr, shared_edges=shared, box_half_size=b
    )


def assert_same_cell(a: EvaderCell, b: EvaderCell) -> None:
    """Every array identical (dtype, shape, bits; NaN where NaN)."""
    for name in ("evader", "vertices", "owners", "shared_edges"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), name
        assert np.array_equal(np.signbit(x), np.signbit(y)) or x.dtype.kind != "f", name
    assert a.box_half_size == b.box_half_size


def check(evader, pursuers, box: float = 150.0) -> None:  # type: ignore[no-untyped-def]
    fast = evader_cell(evader, pursuers, box)
    assert_same_cell(fast, reference_cell(evader, pursuers, box))
    assert not fast.vertices.flags.writeable and not fast.shared_edges.flags.writeable
    assert not fast.owners.flags.writeable and not fast.evader.flags.writeable


coords = st.floats(-60.0, 60.0, allow_nan=False, width=64)


@settings(max_examples=150, deadline=None)
@given(
    st.lists(st.tuples(coords, coords), min_size=1, max_size=9),
    st.tuples(coords, coords),
    st.sampled_from([0.5, 5.0, 40.0, 150.0]),
)
def test_random_scenes_equal_the_array_formulation(pursuers, evader, box):
    check(np.array(evader), np.array(pursuers), box)


@settings(max_examples=150, deadline=None)
@given(
    st.lists(st.tuples(st.integers(-3, 3), st.integers(-3, 3)), min_size=1, max_size=8),
    st.tuples(st.integers(-3, 3), st.integers(-3, 3)),
    st.sampled_from([1.0, 2.0, 4.0]),
)
def test_lattice_scenes_equal_the_array_formulation(pursuers, evader, box):
    # coincident, collinear, cocircular points; pursuers on the evader and its mirror images
    check(np.array(evader, dtype=float), np.array(pursuers, dtype=float), box)
    check(list(evader), pursuers, box)  # the validating path too


@pytest.mark.parametrize("offset", [0.0, -0.0, 1e6, -3e9, 1e12])
def test_far_from_the_origin(offset):
    rng = np.random.default_rng(5)
    for _ in range(30):
        P = rng.uniform(-50, 50, size=(rng.integers(1, 8), 2)) + offset
        e = rng.uniform(-20, 20, size=2) + offset
        check(e, P, float(rng.choice([5.0, 150.0])))


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_episode_states_equal_the_array_formulation(norm):
    ep = simulate(Scenario.paper(norm), "voronoi", "straight", seed=0)
    for P, e in zip(ep.pursuers, ep.evader, strict=True):
        check(e, P)


def test_signed_zeros_and_tiny_offsets():
    check(np.array([-0.0, 0.0]), np.array([[0.0, -0.0], [1.0, 0.0], [-1e-300, 1.0]]))
    check(np.array([0.0, 0.0]), np.array([[1e-12, 0.0], [0.0, 1e-12], [-3.0, -3.0]]), 2.0)


@pytest.mark.parametrize(
    ("evader", "pursuers", "box"),
    [
        ([0.0, 0.0, 0.0], [[1.0, 0.0]], 1.0),
        ([0.0, 0.0], [[1.0, math.nan]], 1.0),
        (np.array([0.0, math.inf]), np.array([[1.0, 0.0]]), 1.0),
        (np.array([0.0, 0.0]), np.array([[1.0, math.nan]]), 1.0),
        (np.array([0.0, 0.0]), np.zeros((0, 2)), 1.0),
        (np.array([0.0, 0.0]), np.array([[1.0, 0.0]]), -1.0),
        (np.array([0.0, 0.0]), np.array([[1.0, 0.0]]), math.nan),
    ],
)
def test_errors_are_the_validators(evader, pursuers, box):
    with pytest.raises(ValidationError) as fast:
        evader_cell(evader, pursuers, box)
    with pytest.raises(ValidationError) as ref:
        reference_cell(evader, pursuers, box)
    assert str(fast.value) == str(ref.value)


def test_the_cell_does_not_alias_the_input():
    e = np.array([1.0, 2.0])
    P = np.array([[5.0, 2.0], [-3.0, 2.0], [1.0, 7.0]])
    cell = evader_cell(e, P)
    e[0] = 100.0
    assert cell.evader.tolist() == [1.0, 2.0]


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_voronoi_strategy_equals_the_array_formulation(norm):
    from encircle.observation import Observation
    from encircle.strategies.voronoi import VoronoiPartition, voronoi_targets

    sc = Scenario.paper(norm)
    U = sc.limits.pursuer
    strat = VoronoiPartition(40.0)
    rng = np.random.default_rng(8)
    strat.reset(Observation.make(0, sc.evader, sc.pursuers), sc.limits, rng)
    clipped = 0
    for _ in range(300):
        P = rng.uniform(-60, 60, size=(int(rng.integers(1, 9)), 2))
        e = rng.uniform(-30, 30, size=2)
        if rng.random() < 0.2:
            P[0] = e  # a pursuer on the evader
        obs = Observation.make(0, e, P)
        got = strat.act(obs)
        cell = reference_cell(e, P, 40.0)
        d = voronoi_targets(cell) - P
        # InputSet.toward's array formulation
        n = np.max(np.abs(d), axis=-1) if norm == "inf" else np.hypot(d[:, 0], d[:, 1])
        m = np.max(np.abs(d), axis=-1)
        unit = d / np.where(m > 0, m, 1.0)[:, None]
        un = np.max(np.abs(unit), axis=-1) if norm == "inf" else np.hypot(unit[:, 0], unit[:, 1])
        full = np.where((m > 0)[:, None], unit * (U.radius / np.where(m > 0, un, 1.0))[:, None], 0)
        want = np.where((n <= U.radius)[:, None], d, full)
        assert got.shape == want.shape and np.array_equal(got.view(np.int64), want.view(np.int64))
        clipped += int(np.any(cell.owners == BOUNDARY))
    assert strat.info()["virtual_boundary_steps"] == clipped


@pytest.mark.parametrize(
    ("evader", "pursuers"),
    [
        ([-1e308, 0.0], [[1e308, 0.0], [0.0, 5.0]]),  # p - e overflows
        ([0.0, 0.0], [[1e308, 1e308], [-1e308, 5.0], [3.0, -4.0]]),  # the distance overflows
        ([1e300, -1e300], [[-1e300, 1e300], [1e300, 1e300]]),
    ],
)
def test_overflowing_coordinates_behave_as_the_array_formulation(evader, pursuers):
    # (numpy warns of the overflow in the array formulation; floats do not: the warning
    # aside, the results, or the errors, are the same)
    e, P = np.array(evader), np.array(pursuers)
    try:
        with np.errstate(all="ignore"):
            want = reference_cell(e, P)
    except Exception as exc:  # whatever it raises, the fast one must raise too
        with pytest.raises(type(exc)) as got:
            evader_cell(e, P)
        assert str(got.value) == str(exc)
    else:
        assert_same_cell(evader_cell(e, P), want)


def test_strategy_cell_is_the_last_steps_cell():
    # built on demand from the step's parts: the array formulation's cell of that state
    from encircle.observation import Observation
    from encircle.strategies.voronoi import VoronoiPartition

    sc = Scenario.paper("inf")
    strat = VoronoiPartition(60.0)
    rng = np.random.default_rng(4)
    strat.reset(Observation.make(0, sc.evader, sc.pursuers), sc.limits, rng)
    assert strat.cell is None
    for _ in range(20):
        P = rng.uniform(-60, 60, size=(int(rng.integers(1, 8)), 2))
        e = rng.uniform(-30, 30, size=2)
        strat.act(Observation.make(0, e, P))
        assert strat.cell is not None
        assert_same_cell(strat.cell, reference_cell(e, P, 60.0))
    strat.reset(Observation.make(0, sc.evader, sc.pursuers), sc.limits, rng)
    assert strat.cell is None


@pytest.mark.parametrize("box", [1e-12, 1e-3])
def test_box_within_the_tolerance_far_from_the_origin(box):
    # a box whose sides are not longer than the tolerance (coordinates ~1e12): its
    # vertices merge, and the cell is the array formulation's all the same
    e = np.array([3e12, -1e12])
    P = e + np.array([[1.0, 0.0], [-0.5, 0.7], [0.2, -2.0]])
    check(e, P, box)
