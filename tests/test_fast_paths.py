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


# -- issue 14: the serial loop's per-step work on (2,) and (N, 2) arrays ----------------------
def _widest_gap_reference(P: np.ndarray, e: np.ndarray, W: InputSet) -> np.ndarray:
    """The widest-gap evader written plainly: sorted angles, gaps, bisector, full speed."""
    from encircle.geometry import TWO_PI, angles

    d = P - e
    d = d[np.any(d != 0.0, axis=1)]
    if d.shape[0] == 0:
        return np.zeros(2)
    a = np.sort(angles(d))
    gaps = np.diff(np.concatenate([a, [a[0] + TWO_PI]]))
    k = int(np.argmax(gaps))
    heading = float(a[k] + 0.5 * gaps[k])
    unit = np.array([math.cos(heading), math.sin(heading)])
    unit[np.abs(unit) < 1e-15] = 0.0
    return W.full_speed(unit[None, :])[0]  # the array path of full_speed


@settings(max_examples=300, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    N=st.integers(1, 9),
    kind=st.integers(0, 3),
    norm=st.sampled_from(["inf", "2"]),
)
def test_widest_gap_equals_the_plain_computation(seed: int, N: int, kind: int, norm: str) -> None:
    """WidestGap (float path) = sorted angles and gaps on arrays, bit for bit."""
    from encircle.evaders import make_evader

    rng = np.random.default_rng(seed)
    P = rng.normal(size=(N, 2)) * rng.choice([1e-6, 1.0, 50.0, 1e6])
    e = rng.normal(size=2)
    if kind == 1:
        P, e = np.round(P), np.round(e)  # ties of angles, pursuers on the evader
    elif kind == 2:
        P[0] = e  # one pursuer exactly on the evader: the general path
    elif kind == 3:
        ang = 2 * math.pi * np.arange(N) / N  # equal gaps: the tie rule decides
        P = e + np.column_stack([np.cos(ang), np.sin(ang)]) * 10.0
    W = InputSet(1.0, norm)  # type: ignore[arg-type]
    lim = Limits(InputSet(1.1, norm), W, 5.0)  # type: ignore[arg-type]
    obs = Observation.make(0, e, P)
    ev = make_evader("widest-gap")
    ev.reset(obs, lim, np.random.default_rng(0))
    got = ev(obs)
    assert got.shape == (2,) and got.dtype == np.float64
    np.testing.assert_array_equal(got, _widest_gap_reference(P, e, W))


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_full_speed_of_one_direction_equals_the_array_path(norm: str) -> None:
    """InputSet.full_speed on a (2,) vector (floats) = its (n, 2) array path, bit for bit."""
    W = InputSet(1.3, norm)  # type: ignore[arg-type]
    rng = np.random.default_rng(3)
    D = np.vstack(
        [
            rng.normal(size=(2000, 2)) * rng.choice([1e-300, 1e-9, 1.0, 1e9, 1e300], (2000, 1)),
            [[0.0, 0.0], [-0.0, 0.0], [0.0, -2.0], [5e-324, 0.0], [1.0, -1.0], [-3.0, 3.0]],
            [[np.inf, 1.0], [np.nan, 0.0], [-np.inf, -np.inf]],
        ]
    )
    with np.errstate(invalid="ignore"):
        expected = W.full_speed(D)
        got = np.array([W.full_speed(d) for d in D])
    np.testing.assert_array_equal(got, expected)
    assert W.full_speed([3.0, 4.0]).shape == (2,)


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_pursuer_input_check_equals_the_plain_rule(norm: str) -> None:
    """check_pursuer_inputs: inside U unchanged, rounding projected, the rest refused."""
    from encircle import ValidationError
    from encircle.game import check_pursuer_inputs
    from encircle.sets import CONTAINS_RTOL

    U = InputSet(1.1, norm)  # type: ignore[arg-type]
    rng = np.random.default_rng(5)
    for scale in (0.5, 1.0, 1.1, 1.1 * (1 + 0.5 * CONTAINS_RTOL), 1.1 * (1 + 2 * CONTAINS_RTOL)):
        for _ in range(200):
            u = U.full_speed(rng.normal(size=(5, 2))) * (scale / 1.1) * rng.uniform(0.9, 1.0)
            norms = U.norm_of(u)
            if norms.max() <= U.radius:
                out = check_pursuer_inputs(u, U, 5, "s")
                assert out is u  # inside: returned as it is
            elif np.all(norms <= U.radius * (1 + CONTAINS_RTOL) + 1e-300):
                np.testing.assert_array_equal(check_pursuer_inputs(u, U, 5, "s"), U.project(u))
            else:
                with pytest.raises(ValidationError, match="outside U"):
                    check_pursuer_inputs(u, U, 5, "s")
    for bad in (np.nan, np.inf, -np.inf):
        u = np.zeros((5, 2))
        u[3, 1] = bad
        with pytest.raises(ValidationError, match="non-finite"):
            check_pursuer_inputs(u, U, 5, "s")
    with pytest.raises(ValidationError, match="shape"):
        check_pursuer_inputs(np.zeros((4, 2)), U, 5, "s")


def test_capture_test_equals_nearest_distance() -> None:
    """Game.captured (float min) = nearest_distance <= r_c, at and around the radius."""
    from encircle.game import Game

    sc = Scenario.paper()
    game = Game(sc)
    rng = np.random.default_rng(11)
    r = game.capture_radius
    for _ in range(2000):
        P = rng.normal(size=(sc.n_pursuers, 2)) * 6
        e = rng.normal(size=2)
        if rng.uniform() < 0.3:  # a pursuer exactly at the capture radius
            phi = rng.uniform(0, 2 * math.pi)
            P[0] = e + r * np.array([math.cos(phi), math.sin(phi)])
        assert game.captured(P, e) == (nearest_distance(P, e) <= r)


def test_certified_backend_builds_its_margin_lp_only_when_asked() -> None:
    """The margin LP is built at the first "infeasible" answer, and then certifies it."""
    from encircle.tube.solvers import make_backend
    from encircle.tube.solvers.scaling import CertifiedBackend

    H, f = np.eye(2), np.zeros(2)
    A = np.array([[1.0, 1.0]])
    cb = CertifiedBackend(make_backend("daqp", 1e-10))
    cb.setup(H, f, A, 2)
    assert cb._lp is None
    ok = cb.solve(np.array([1.0, 1.0, 1.0]), np.array([-1.0, -1.0, -1.0]))
    assert ok.optimal and cb._lp is None  # an optimal answer needs no certificate
    # y0 + y1 >= 3 with y in [-1, 1]^2: empty, the LP confirms it
    empty = cb.solve(np.array([1.0, 1.0, 1e30]), np.array([-1.0, -1.0, 3.0]))
    assert empty.status == "infeasible" and cb._lp is not None


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_active_sides_equal_the_array_formula(norm: str) -> None:
    """LawCache.active_sides (floats) = sort(where(lam > 0, up, lo)[lam != 0]), or None."""
    from encircle.tube.explicit import LawCache

    rest = (2 * math.pi - 1.4) / 3
    A = AnglePartition(0.5, np.array([1.4, rest, rest, rest])).halfplanes(0)
    lim = Limits(InputSet(1.1, norm), InputSet(1.0, norm), 5.0)  # type: ignore[arg-type]
    tube = SectorTube(A, lim, TubeSettings())
    cache = LawCache(tube.parametric_qp, 16, 1e3)
    d = cache._data
    m = d.up_side.size
    rng = np.random.default_rng(2)
    seen = {True: 0, False: 0}
    for k in range(500):
        lam = rng.normal(size=m) * (rng.uniform(size=m) < 0.2)
        if k % 2:  # multipliers on present sides only: a usable active set
            lam[(lam > 0) & (d.up_side < 0)] = 0.0
            lam[(lam < 0) & (d.lo_side < 0)] = 0.0
        lam[rng.uniform(size=m) < 0.02] = -0.0
        idx = np.flatnonzero(lam)
        want = np.where(lam[idx] > 0, d.up_side[idx], d.lo_side[idx])
        got = cache.active_sides(lam)
        seen[bool(np.any(want < 0))] += 1
        if np.any(want < 0):
            assert got is None
        else:
            assert got is not None and got.dtype == np.intp
            np.testing.assert_array_equal(got, np.sort(want))
    assert seen[True] > 50 and seen[False] > 50
