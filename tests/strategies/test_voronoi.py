"""The Voronoi partition baseline: hand-checked inputs, degenerate cases, registry, episodes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from encircle import STRATEGIES, Scenario, UsageError, ValidationError, make_strategy, simulate
from encircle.observation import Observation
from encircle.scenario import Limits
from encircle.sets import InputSet
from encircle.strategies import VoronoiPartition
from encircle.voronoi_cells import DEFAULT_BOX_HALF_SIZE

NORMS = ("inf", "2")


def limits(norm: str, u_p: float = 1.1) -> Limits:
    return Limits(pursuer=InputSet(u_p, norm), evader=InputSet(1.0, norm), capture_radius=5.0)


def inputs(evader, pursuers, norm: str, box: float = 100.0) -> np.ndarray:
    o = Observation.make(0, evader, pursuers)
    strat = VoronoiPartition(box_half_size=box)
    strat.reset(o, limits(norm), np.random.default_rng(0))
    u = strat.act(o)
    assert u.shape == (len(pursuers), 2) and u.dtype == np.float64
    assert np.all(limits(norm).pursuer.contains(u))
    return u


def full(direction, norm: str, r: float = 1.1) -> np.ndarray:
    d = np.asarray(direction, dtype=float)
    if norm == "inf":
        return r * d / np.max(np.abs(d))
    return r * d / np.hypot(*d)


# -- hand-checked configurations ----------------------------------------------------------
# evader at the origin; bisectors x <= 20, y <= 30, x + y >= -20: the cell is the triangle
# (20, 30), (-50, 30), (20, -40); (100, 100) (bisector x + y <= 100) is not a neighbour
BOUNDED = [[40.0, 0.0], [0.0, 60.0], [-20.0, -20.0], [100.0, 100.0]]
BOUNDED_MIDPOINTS = [[20.0, -5.0], [-15.0, 30.0], [-15.0, -5.0]]


@pytest.mark.parametrize("norm", NORMS)
def test_bounded_cell_by_hand(norm):
    u = inputs([0.0, 0.0], BOUNDED, norm)
    P = np.array(BOUNDED)
    for i, mid in enumerate(BOUNDED_MIDPOINTS):
        np.testing.assert_allclose(u[i], full(np.array(mid) - P[i], norm), rtol=0, atol=1e-12)
    np.testing.assert_allclose(u[3], full(-P[3], norm), rtol=0, atol=1e-12)  # at the evader


def test_bounded_cell_box_norm_numbers():
    u = inputs([0.0, 0.0], BOUNDED, "inf")
    # pursuer 0: (20, -5) - (40, 0) = (-20, -5) -> (-1.1, -0.275); pursuer 2: (5, 15) ->
    # (11/30, 1.1); the non-neighbour (100, 100) charges diagonally: (-1.1, -1.1)
    np.testing.assert_allclose(u[0], [-1.1, -0.275], rtol=0, atol=1e-12)
    np.testing.assert_allclose(u[2], [1.1 / 3.0, 1.1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(u[3], [-1.1, -1.1], rtol=0, atol=1e-12)


@pytest.mark.parametrize("norm", NORMS)
def test_unbounded_cell_uses_the_virtual_box(norm):
    # evader outside the hull of (20, 10), (20, -10): bisectors 2x + y <= 25, 2x - y <= 25
    # meet at (12.5, 0) and reach the box side y = +-100 at x = -37.5
    P = np.array([[20.0, 10.0], [20.0, -10.0]])
    u = inputs([0.0, 0.0], P, norm, box=100.0)
    mids = np.array([[-12.5, 50.0], [-12.5, -50.0]])
    expected = [full(mids[0] - P[0], norm), full(mids[1] - P[1], norm)]
    np.testing.assert_allclose(u, expected, rtol=0, atol=1e-12)
    if norm == "inf":
        np.testing.assert_allclose(u[0], [-0.89375, 1.1], rtol=0, atol=1e-12)  # (-32.5, 40)


def test_box_size_matters_only_when_the_cell_is_cut():
    a = inputs([0.0, 0.0], BOUNDED, "2", box=100.0)
    b = inputs([0.0, 0.0], BOUNDED, "2", box=1e4)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    P = [[20.0, 10.0], [20.0, -10.0]]
    assert not np.allclose(inputs([0.0, 0.0], P, "2", box=50.0), inputs([0.0, 0.0], P, "2"))


@pytest.mark.parametrize("norm", NORMS)
def test_degenerate_configurations(norm):
    # a pursuer on the evader (zero input), coincident pursuers (same input), collinear
    # points and a zero-length edge (the corner pursuer (20, 20) heads for the evader)
    P = [
        [0.0, 0.0],
        [20.0, 0.0],
        [20.0, 0.0],
        [0.0, 20.0],
        [-20.0, 0.0],
        [0.0, -20.0],
        [20.0, 20.0],
        [40.0, 0.0],
    ]
    u = inputs([0.0, 0.0], P, norm)
    assert np.array_equal(u[0], [0.0, 0.0])
    assert np.array_equal(u[1], u[2])
    np.testing.assert_allclose(u[1], [-1.1, 0.0], atol=1e-12)  # toward (10, 0)
    np.testing.assert_allclose(u[6], full([-1.0, -1.0], norm), atol=1e-12)  # zero-length edge
    np.testing.assert_allclose(u[7], [-1.1, 0.0], atol=1e-12)  # hidden behind (20, 0)


def test_collinear_through_the_evader():
    u = inputs([0.0, 0.0], [[-10.0, 0.0], [20.0, 0.0], [50.0, 0.0]], "inf")
    # targets: the midpoints (-5, 0) and (10, 0) of the strip's sides; (50, 0) charges
    np.testing.assert_allclose(u, [[1.1, 0.0], [-1.1, 0.0], [-1.1, 0.0]], atol=1e-12)


def test_no_overshoot_when_the_target_is_within_a_step():
    # the midpoint (1, 0) is 1 away: the pursuer lands on it exactly
    u = inputs([0.0, 0.0], [[2.0, 0.0], [-2.0, 0.0], [0.0, 2.0], [0.0, -2.0]], "inf")
    np.testing.assert_array_equal(u[0], [-1.0, 0.0])


@pytest.mark.parametrize("norm", NORMS)
def test_full_speed_is_the_boundary_of_U(norm):
    s = Scenario.paper(norm)
    o = Observation.make(0, s.evader, s.pursuers)
    strat = VoronoiPartition()
    strat.reset(o, s.limits, np.random.default_rng(0))
    u = strat.act(o)
    np.testing.assert_allclose(s.limits.pursuer.norm_of(u), 1.1, rtol=1e-12)
    assert strat.cell is not None and strat.cell.neighbours.all()


# -- registry and validation --------------------------------------------------------------
def test_registered_and_built_with_options():
    assert "voronoi" in STRATEGIES.names()
    assert STRATEGIES.summary("voronoi")
    s = Scenario.paper()
    strat = make_strategy("voronoi", s)
    assert isinstance(strat, VoronoiPartition) and strat.name == "voronoi"
    assert strat.box_half_size == DEFAULT_BOX_HALF_SIZE
    assert make_strategy("voronoi", s, box_half_size=60.0).box_half_size == 60.0
    with pytest.raises(ValidationError, match="unknown option 'size'; it accepts box_half_size"):
        make_strategy("voronoi", s, size=3.0)


@pytest.mark.parametrize("bad", [0.0, -5.0, math.nan, "wide", None])
def test_box_size_is_validated(bad):
    with pytest.raises(ValidationError, match="box_half_size"):
        VoronoiPartition(box_half_size=bad)


def test_act_before_reset():
    o = Observation.make(0, [0.0, 0.0], [[1.0, 0.0]])
    with pytest.raises(UsageError, match="reset"):
        VoronoiPartition().act(o)


# -- episodes -----------------------------------------------------------------------------
@pytest.mark.parametrize("norm", NORMS)
def test_paper_episode_is_deterministic_and_reported(norm):
    s = Scenario.paper(norm).with_(max_steps=60)  # type: ignore[arg-type]
    a = simulate(s, "voronoi", "random", seed=5)
    b = simulate(s, "voronoi", "random", seed=5)
    for name in ("pursuers", "evader", "pursuer_inputs", "hull_margin"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert a.strategy == "voronoi"
    assert a.info["box_half_size"] == DEFAULT_BOX_HALF_SIZE
    assert a.info["steps"] == a.steps
    assert 0 <= a.info["virtual_boundary_steps"] <= a.steps


def test_escaped_evader_cell_is_cut_by_the_box():
    # the evader starts outside the pursuers' hull: every step uses the virtual boundary
    s = Scenario(
        pursuers=[[30.0, 10.0], [30.0, -10.0], [40.0, 0.0]], evader=[0.0, 0.0], max_steps=8
    )
    ep = simulate(s, "voronoi", "straight", seed=0)
    assert ep.info["virtual_boundary_steps"] == ep.steps == 8
    assert not ep.encircled.any()
