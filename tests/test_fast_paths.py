"""The speed-only rewrites give the same bits as the straightforward code they replace."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from encircle import InputSet, Limits, Scenario, TubeSettings, simulate
from encircle.geometry import convex_hull, geom_tol, hull_margin, hull_margins, nearest_distance
from encircle.observation import Observation
from encircle.partition import AnglePartition
from encircle.strategies import EGPTubeMPC
from encircle.tube import SectorTube


def _configs(draw_seed: int, T: int, N: int, kind: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(draw_seed)
    P = rng.normal(size=(T, N, 2)) * 10
    if kind == 1:
        P = np.round(P)  # coincident and collinear points
    elif kind == 2:
        P[:, :, 1] = 2.0 * P[:, :, 0]  # all collinear
    elif kind == 3:
        P[:, 1:] = P[:, :1]  # all coincident
    E = rng.normal(size=(T, 2)) * 5
    if kind == 1 and N >= 2:
        E[::2] = P[::2, 0]  # the evader at a vertex
        E[1::3] = 0.5 * (P[1::3, 0] + P[1::3, 1])  # on a segment between two pursuers
    return P, E


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    T=st.integers(1, 6),
    N=st.integers(1, 9),
    kind=st.integers(0, 3),
)
def test_hull_margins_equal_the_per_step_function(seed: int, T: int, N: int, kind: int) -> None:
    P, E = _configs(seed, T, N, kind)
    expected = np.array([hull_margin(P[t], E[t]) for t in range(T)])
    np.testing.assert_array_equal(hull_margins(P, E), expected)


def test_convex_hull_is_counter_clockwise_without_repeats() -> None:
    pts = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0], [1.0, 1.0], [2.0, 1.0]])
    np.testing.assert_array_equal(
        convex_hull(pts), [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]
    )
    np.testing.assert_array_equal(convex_hull([[1.0, 1.0], [1.0, 1.0]]), [[1.0, 1.0]])


@pytest.mark.parametrize("strategy", ["egp-tmpc", "direct-charge"])
@pytest.mark.parametrize("evader", ["widest-gap", "random"])
def test_episode_metrics_equal_the_per_step_functions(strategy: str, evader: str) -> None:
    """Vectorised metrics of simulate() = hull_margin, geom_tol, nearest_distance per step."""
    ep = simulate(Scenario.paper().with_(max_steps=120), strategy, evader, seed=1)
    P, E = ep.pursuers, ep.evader
    T = P.shape[0]
    margins = np.array([hull_margin(P[t], E[t]) for t in range(T)])
    tols = np.array([geom_tol(P[t], E[t]) for t in range(T)])
    nearest = np.array([nearest_distance(P[t], E[t]) for t in range(T)])
    np.testing.assert_array_equal(ep.hull_margin, margins)
    np.testing.assert_array_equal(ep.encircled, margins >= -tols)
    np.testing.assert_array_equal(ep.nearest_distance, nearest)


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_team_step_equals_each_guardians_tube_control(norm: str) -> None:
    """EGPTubeMPC.act (floats, control_xy) = SectorTube.control(p_i - e).u, bit for bit.

    The tube QP's own input: ``guidance="none"`` (the guided default projects a guidance
    input instead, see tests/strategies/test_egp_tmpc_guided.py).
    """
    sc = Scenario.paper(norm)  # type: ignore[arg-type]
    a, b = EGPTubeMPC(guidance="none"), EGPTubeMPC(guidance="none")
    obs = Observation.make(0, sc.evader, sc.pursuers)
    rng = np.random.default_rng(0)
    a.reset(obs, sc.limits, rng)
    b.reset(obs, sc.limits, rng)
    e, p = sc.evader.copy(), sc.pursuers.copy()
    W = sc.limits.evader
    for t in range(60):
        o = Observation.make(t, e, p)
        u = a.act(o)
        for tube, i in zip(b.tubes, b.guardians, strict=True):
            np.testing.assert_array_equal(u[i], tube.control(p[i] - e).u)
        p = p + u
        e = e + W.full_speed(rng.normal(size=2))


@pytest.mark.slow
@pytest.mark.parametrize("norm", ["inf", "2"])
@pytest.mark.parametrize("up", [1.1, 1.0])
def test_law_cache_agrees_with_the_solver_path(norm: str, up: float) -> None:
    """The explicit-law fast path and warm-started DAQP alone: the same inputs to 1e-9."""
    rest = (2 * math.pi - 1.4) / 3
    A = AnglePartition(0.5, np.array([1.4, rest, rest, rest])).halfplanes(0)
    lim = Limits(InputSet(up, norm), InputSet(1.0, norm), 5.0)  # type: ignore[arg-type]
    fast = SectorTube(A, lim, TubeSettings())
    slow = SectorTube(A, lim, TubeSettings(), max_laws=0)
    x = -(A[0] + A[1]) * 50
    fast.reset(x)
    slow.reset(x)
    ext = lim.evader.extreme_points(32)
    for _ in range(400):
        s_fast, s_slow = fast.control(x), slow.control(x)
        np.testing.assert_allclose(s_fast.u, s_slow.u, atol=1e-9, rtol=0)
        np.testing.assert_allclose(s_fast.z0, s_slow.z0, atol=1e-9, rtol=0)
        assert s_fast.source == s_slow.source
        x = x + s_fast.u + ext[int(np.argmax(ext @ A[int(np.argmax(A @ x))]))]
        assert np.all(A @ x <= 0.0)
    stats = fast.law_stats
    # slack mode: nearly every step from a law; hold mode against the worst case: the
    # designed holds (QP emptied by rounding) go to the solver, which says so
    assert stats["laws"] >= 1 and stats["hits"] > (300 if fast.mode == "slack" else 0)
    assert slow.law_stats["hits"] == 0
    plan_fast, plan_slow = fast.plan, slow.plan
    assert plan_fast is not None and plan_slow is not None
    np.testing.assert_allclose(plan_fast[0], plan_slow[0], atol=1e-9, rtol=0)


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_scalar_direct_charge_equals_toward(norm: str) -> None:
    """The chasers' float path of EGPTubeMPC = InputSet.toward, bit for bit."""
    from encircle.strategies.egp_tmpc import _toward

    U = InputSet(1.1, norm)  # type: ignore[arg-type]
    rng = np.random.default_rng(7)
    D = np.vstack(
        [
            rng.normal(size=(3000, 2))
            * rng.choice([1e-300, 1e-9, 0.5, 1.1, 3.0, 1e3, 1e300], (3000, 1)),
            [[0.0, 0.0], [1.1, 0.0], [0.0, -1.1], [1.1, 1.1], [-2.0, 2.0], [1e-320, 0.0]],
            [[0.7778174593052023, 0.7778174593052023], [3.0, -3.0]],
        ]
    )
    expected = U.toward(D)
    got = np.array([_toward(U, float(a), float(b)) for a, b in D])
    np.testing.assert_array_equal(got, expected)
