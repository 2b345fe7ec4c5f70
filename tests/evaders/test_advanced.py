"""The advanced evaders: contract, determinism, hand-checked behaviour, and a conformance run
of every registered evader against every registered strategy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from encircle import STRATEGIES, Scenario, simulate
from encircle.errors import RegistryError, UsageError, ValidationError
from encircle.evaders import (
    EVADERS,
    Evader,
    LookAhead,
    MaxMin,
    Repulsion,
    VoronoiCentroid,
    VoronoiVertex,
    Zigzag,
    make_evader,
)
from encircle.evaders.advanced import _hull_margins
from encircle.geometry import hull_margin
from encircle.observation import Observation
from encircle.scenario import Limits
from encircle.sets import InputSet

NORMS = ("inf", "2")
ADVANCED = ("voronoi-centroid", "voronoi-vertex", "repulsion", "max-min", "zigzag", "lookahead")

# (registered name, options, documented to move at full speed against static paper pursuers)
CASES = [
    ("voronoi-centroid", {}, False),  # stops at the centroid once within a step
    ("voronoi-centroid", {"box_half_size": 60.0}, False),
    ("voronoi-vertex", {}, False),
    ("repulsion", {}, True),
    ("repulsion", {"power": 0.0}, True),
    ("repulsion", {"power": 2.5}, True),
    ("max-min", {}, True),
    ("max-min", {"headings": 5}, True),
    ("zigzag", {}, True),
    ("zigzag", {"period": 3, "amplitude": 1.0}, True),
    ("lookahead", {}, True),
    ("lookahead", {"depth": 1, "horizon": 3, "headings": 0}, True),
    ("lookahead", {"model": "voronoi", "depth": 1, "horizon": 2, "headings": 4}, True),
    ("dominance", {}, False),  # may move below full speed when that survives longest
]
CASE_IDS = [f"{n}-{'-'.join(f'{k}={v}' for k, v in o.items()) or 'default'}" for n, o, _ in CASES]

PAPER = Scenario.paper()

DEGENERATE = {
    "all-on-evader": ([0.0, 0.0], [[0.0, 0.0]] * 4),
    "coincident-pursuers": ([0.0, 0.0], [[3.0, 4.0]] * 5),
    "evader-on-a-pursuer": ([1.0, 2.0], [[1.0, 2.0], [10.0, 0.0], [-5.0, 5.0], [0.0, -9.0]]),
    "single-pursuer": ([0.0, 0.0], [[2.0, -1.0]]),
    "single-pursuer-on-evader": ([7.0, 7.0], [[7.0, 7.0]]),
    "collinear-through-evader": ([0.0, 0.0], [[-1.0, 0.0], [2.0, 0.0], [5.0, 0.0]]),
    "evader-on-an-edge": ([0.5, 0.0], [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]),
    "evader-at-a-vertex": ([1.0, 1.0], [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]),
    "symmetric-square": ([0.0, 0.0], [[9.0, 0.0], [0.0, 9.0], [-9.0, 0.0], [0.0, -9.0]]),
    "pursuer-subnormally-close": ([0.0, 0.0], [[5e-324, 0.0], [10.0, 0.0], [0.0, -10.0]]),
    "huge-coordinates": ([1e12, -1e12], [[1e12 + 1, -1e12], [1e12, -1e12 + 1], [-1e12, 0.0]]),
}


def limits(norm: str, u_e: float = 1.0) -> Limits:
    return Limits(pursuer=InputSet(1.1, norm), evader=InputSet(u_e, norm), capture_radius=5.0)


def obs(evader, pursuers, t: int = 0) -> Observation:
    return Observation.make(t, evader, pursuers)


def started(name: str, options: dict, norm: str, observation: Observation, seed: int = 0):
    evader = EVADERS.get(name)(**options)
    evader.reset(observation, limits(norm), np.random.default_rng(seed))
    return evader


def rollout(name: str, options: dict, norm: str, seed: int, steps: int = 30) -> np.ndarray:
    """Inputs of a game against static paper pursuers, the evader moving by its input."""
    position = PAPER.evader.copy()
    evader = started(name, options, norm, obs(position, PAPER.pursuers), seed)
    out = []
    for t in range(steps):
        u = evader(obs(position, PAPER.pursuers, t))
        out.append(u)
        position = position + u
    return np.array(out)


def check_valid(u, W: InputSet) -> None:
    assert isinstance(u, np.ndarray)
    assert u.shape == (2,) and u.dtype == np.float64
    assert np.all(np.isfinite(u))
    assert W.contains(u)


def angle_between(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    c = float(a @ b) / (np.hypot(*a) * np.hypot(*b))
    return math.acos(max(-1.0, min(1.0, c)))


# -- registry -----------------------------------------------------------------------------
def test_all_six_registered_with_summaries_and_classes():
    classes = [VoronoiCentroid, VoronoiVertex, Repulsion, MaxMin, Zigzag, LookAhead]
    for name, cls in zip(ADVANCED, classes, strict=True):
        assert name in EVADERS.names()
        assert EVADERS.get(name) is cls and cls.name == name
        assert EVADERS.summary(name)
        assert isinstance(make_evader(name), Evader)
    assert {n for n, _, _ in CASES} == {*ADVANCED, "dominance"}
    # the core four are still there
    assert {"straight", "flee-nearest", "widest-gap", "random"} <= set(EVADERS.names())


@pytest.mark.parametrize("name", ADVANCED)
def test_use_before_reset(name):
    with pytest.raises(UsageError, match="reset"):
        EVADERS.get(name)()(obs(PAPER.evader, PAPER.pursuers))


@pytest.mark.parametrize(
    ("cls", "kwargs", "field"),
    [
        (VoronoiCentroid, {"box_half_size": 0.0}, "box_half_size"),
        (VoronoiVertex, {"box_half_size": -1.0}, "box_half_size"),
        (VoronoiVertex, {"box_half_size": "big"}, "box_half_size"),
        (Repulsion, {"power": -1.0}, "power"),
        (Repulsion, {"power": math.nan}, "power"),
        (MaxMin, {"headings": 0}, "headings"),
        (MaxMin, {"headings": 2.5}, "headings"),
        (Zigzag, {"period": 1}, "period"),
        (Zigzag, {"amplitude": 4.0}, "amplitude"),
        (Zigzag, {"amplitude": -0.1}, "amplitude"),
        (LookAhead, {"depth": 0}, "depth"),
        (LookAhead, {"depth": 3, "horizon": 2}, "horizon"),
        (LookAhead, {"headings": -1}, "headings"),
        (LookAhead, {"model_reset": "never"}, "model_reset"),
        (LookAhead, {"model": 3}, "model"),
    ],
)
def test_options_are_validated(cls, kwargs, field):
    with pytest.raises(ValidationError, match=field):
        cls(**kwargs)


def test_lookahead_model_must_be_registered():
    with pytest.raises(RegistryError, match=r"'nope'.*direct-charge.*egp-tmpc.*voronoi"):
        LookAhead(model="nope")
    with pytest.raises(ValidationError, match="unknown option 'speed'; it accepts model, depth"):
        make_evader("lookahead", speed=3)


# -- contract -----------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize(("name", "options", "full"), CASES, ids=CASE_IDS)
def test_output_is_valid_and_at_documented_speed(name, options, full, norm):
    W = limits(norm).evader
    inputs = rollout(name, options, norm, seed=3)
    for u in inputs:
        check_valid(u, W)
    if full:
        np.testing.assert_allclose(W.norm_of(inputs), W.radius, rtol=1e-12)
    assert np.any(inputs != 0.0)


@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize(("name", "options", "full"), CASES, ids=CASE_IDS)
def test_returned_array_is_fresh(name, options, full, norm):
    o = obs(PAPER.evader, PAPER.pursuers)
    evader = started(name, options, norm, o)
    first = evader(o)
    first[:] = 1e6
    check_valid(evader(o), limits(norm).evader)


@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize("name", ADVANCED)
def test_respects_a_zero_speed_bound(name, norm):
    o = obs(PAPER.evader, PAPER.pursuers)
    evader = EVADERS.get(name)()
    evader.reset(o, limits(norm, u_e=0.0), np.random.default_rng(0))
    assert np.array_equal(evader(o), np.zeros(2))


@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize(("name", "options", "full"), CASES, ids=CASE_IDS)
@pytest.mark.parametrize("config", list(DEGENERATE), ids=list(DEGENERATE))
def test_degenerate_configurations_give_valid_inputs(name, options, full, norm, config):
    evader_pos, pursuers = DEGENERATE[config]
    o = obs(evader_pos, pursuers)
    evader = started(name, options, norm, o)
    for t in range(2):
        check_valid(evader(obs(evader_pos, pursuers, t)), limits(norm).evader)


# -- determinism --------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize(("name", "options", "full"), CASES, ids=CASE_IDS)
def test_same_seed_same_bits(name, options, full, norm):
    a = rollout(name, options, norm, seed=12345)
    b = rollout(name, options, norm, seed=12345)
    assert a.shape == (30, 2)
    assert np.array_equal(a, b)


@pytest.mark.parametrize("norm", NORMS)
def test_lookahead_uses_its_seed_and_reset_restarts_it(norm):
    if norm == "2":  # in the box the corners usually win, whatever the sampled headings
        a = rollout("lookahead", {}, norm, seed=1)
        b = rollout("lookahead", {}, norm, seed=2)
        assert not np.array_equal(a, b)  # the heading sample is rotated at random each step
    o = obs(PAPER.evader, PAPER.pursuers)
    evader = LookAhead()
    evader.reset(o, limits(norm), np.random.default_rng(7))
    first = [evader(o) for _ in range(4)]
    evader.reset(o, limits(norm), np.random.default_rng(7))
    assert np.array_equal(first, [evader(o) for _ in range(4)])


# -- hand-checked behaviour ---------------------------------------------------------------
# evader at the origin; bisectors x <= 2, y <= 3, x + y >= -2: the cell is the triangle
# (2, 3), (-5, 3), (2, -4), centroid (-1/3, 2/3), farthest vertex (-5, 3)
TRIANGLE = [[4.0, 0.0], [0.0, 6.0], [-2.0, -2.0]]


@pytest.mark.parametrize("norm", NORMS)
def test_voronoi_centroid_within_a_step_lands_on_it(norm):
    o = obs([0.0, 0.0], TRIANGLE)
    u = started("voronoi-centroid", {}, norm, o)(o)
    np.testing.assert_allclose(u, [-1.0 / 3.0, 2.0 / 3.0], rtol=0, atol=1e-12)


def test_voronoi_centroid_far_is_full_speed_toward_it():
    o = obs([0.0, 0.0], 10.0 * np.array(TRIANGLE))  # centroid (-10/3, 20/3)
    np.testing.assert_allclose(started("voronoi-centroid", {}, "inf", o)(o), [-0.5, 1.0])
    disk = started("voronoi-centroid", {}, "2", o)(o)
    np.testing.assert_allclose(disk, np.array([-1.0, 2.0]) / math.sqrt(5.0), atol=1e-12)


def test_voronoi_centroid_flees_an_unbounded_side():
    # two pursuers to the right, evader outside their hull: the cut cell's centroid is left
    o = obs([0.0, 0.0], [[2.0, 1.0], [2.0, -1.0]])
    evader = VoronoiCentroid(box_half_size=10.0)
    evader.reset(o, limits("2"), np.random.default_rng(0))
    u = evader(o)
    # centroid of (1.25, 0), (-3.75, 10), (-10, 10), (-10, -10), (-3.75, -10): (-5.506, 0)
    np.testing.assert_allclose(u, [-1.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("norm", NORMS)
def test_voronoi_vertex_heads_for_the_farthest_vertex(norm):
    o = obs([0.0, 0.0], 10.0 * np.array(TRIANGLE))  # vertices (20,30), (-50,30), (20,-40)
    u = started("voronoi-vertex", {}, norm, o)(o)
    expected = [-1.0, 0.6] if norm == "inf" else np.array([-5.0, 3.0]) / math.sqrt(34.0)
    np.testing.assert_allclose(u, expected, rtol=0, atol=1e-12)


def test_voronoi_vertex_within_a_step_lands_on_it():
    o = obs([0.0, 0.0], [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.2], [0.0, -1.0]])
    # the cell is [-0.5, 0.5] x [-0.5, 0.6]; farthest vertices (+-0.5, 0.6), first (0.5, 0.6)
    u = started("voronoi-vertex", {}, "inf", o)(o)
    np.testing.assert_allclose(u, [0.5, 0.6], rtol=0, atol=1e-12)


@pytest.mark.parametrize(("power", "expected_box"), [(1.0, [-1.0 / 3.0, 1.0]), (0.0, [-1.0, 1.0])])
def test_repulsion_weights_by_inverse_distance(power, expected_box):
    # pursuers 3 to the right and 1 below: pushes (-1, 0) / 3**power and (0, 1)
    o = obs([0.0, 0.0], [[3.0, 0.0], [0.0, -1.0]])
    evader = Repulsion(power=power)
    evader.reset(o, limits("inf"), np.random.default_rng(0))
    np.testing.assert_allclose(evader(o), expected_box, rtol=0, atol=1e-12)
    evader.reset(o, limits("2"), np.random.default_rng(0))
    d = np.array(expected_box)
    np.testing.assert_allclose(evader(o), d / np.hypot(*d), rtol=0, atol=1e-12)


def test_repulsion_ignores_coincident_pursuer_and_cancels_to_zero():
    o = obs([0.0, 0.0], [[0.0, 0.0], [0.0, 4.0]])
    np.testing.assert_array_equal(started("repulsion", {}, "inf", o)(o), [0.0, -1.0])
    sq = obs(*DEGENERATE["symmetric-square"])
    assert np.array_equal(started("repulsion", {}, "inf", sq)(sq), np.zeros(2))


def test_max_min_runs_to_the_far_corner_or_heading():
    # one pursuer at (10, 0) charges to (8.9, 0); in the box the corners (-1, +-1) are the
    # farthest reachable points (tie: (-1, 1) comes first), on the disk it is (-1, 0)
    o = obs([0.0, 0.0], [[10.0, 0.0]])
    np.testing.assert_array_equal(started("max-min", {}, "inf", o)(o), [-1.0, 1.0])
    np.testing.assert_allclose(started("max-min", {}, "2", o)(o), [-1.0, 0.0], atol=1e-12)


def test_max_min_accounts_for_the_charge():
    # pursuers at (3, 0) and (-3.3, 0): after the charge they are at (1.9, 0) and (-2.2, 0);
    # the best sampled move keeps away from both: straight up or down (up comes first)
    o = obs([0.0, 0.0], [[3.0, 0.0], [-3.3, 0.0]])
    u = started("max-min", {"headings": 4}, "2", o)(o)
    np.testing.assert_allclose(u, [0.0, 1.0], atol=1e-12)


@pytest.mark.parametrize("norm", NORMS)
def test_zigzag_square_wave_around_the_widest_gap(norm):
    # directions 0, 90, 180 degrees: the escape direction is 270 (down)
    o = obs([1.0, 1.0], [[4.0, 1.0], [1.0, 3.0], [-2.0, 1.0]])
    evader = Zigzag(period=4, amplitude=math.pi / 4)
    evader.reset(o, limits(norm), np.random.default_rng(0))
    s = 1.0 if norm == "inf" else math.sqrt(0.5)
    expected = [[s, -s], [s, -s], [-s, -s], [-s, -s], [s, -s]]
    for t, exp in enumerate(expected):
        np.testing.assert_allclose(evader(obs([1.0, 1.0], o.pursuers, t)), exp, atol=1e-12)


def test_zigzag_without_amplitude_is_widest_gap():
    o = obs([1.0, 1.0], [[4.0, 1.0], [1.0, 3.0], [-2.0, 1.0]])
    zig = started("zigzag", {"amplitude": 0.0}, "2", o)
    gap = started("widest-gap", {}, "2", o)
    for t in range(6):
        ot = obs([1.0, 1.0], o.pursuers, t)
        np.testing.assert_allclose(zig(ot), gap(ot), atol=1e-15)


def test_lookahead_flees_a_single_pursuer():
    # one pursuer at (10, 3): the best move maximises the distance it reaches
    o = obs([0.0, 0.0], [[10.0, 3.0]])
    np.testing.assert_array_equal(started("lookahead", {}, "inf", o)(o), [-1.0, -1.0])
    for seed in range(4):
        u = started("lookahead", {}, "2", o, seed=seed)(o)
        # 8 rotated headings + 4 axis points: a candidate within 22.5 degrees of "away"
        assert angle_between(u, [-10.0, -3.0]) <= math.pi / 8 + 1e-12


@pytest.mark.parametrize("norm", NORMS)
def test_lookahead_breaks_direct_charge_sooner_than_straight(norm):
    s = Scenario.paper(norm).with_(max_steps=45)  # type: ignore[arg-type]
    ahead = simulate(s, "direct-charge", "lookahead", seed=0)
    straight = simulate(s, "direct-charge", "straight", seed=0)
    assert ahead.first_violation is not None and straight.first_violation is not None
    assert ahead.first_violation < straight.first_violation


def test_vectorised_rollouts_equal_the_model_path():
    """The vectorised Direct Charge rollouts equal querying a DirectCharge object."""

    class ThroughModel(LookAhead):
        def _vectorised(self) -> bool:
            return False

    for norm in NORMS:
        s = Scenario.paper(norm).with_(max_steps=12)  # type: ignore[arg-type]
        fast = simulate(s, "direct-charge", LookAhead(depth=2, horizon=4, headings=4), seed=4)
        model = ThroughModel(depth=2, horizon=4, headings=4)
        slow = simulate(s, "direct-charge", model, seed=4)
        assert np.array_equal(fast.evader_inputs, slow.evader_inputs)
        assert model.model_resets == slow.steps and model.model_fallbacks == 0


def test_lookahead_model_resets_and_fallbacks():
    s = Scenario.paper().with_(max_steps=6)
    per_step = LookAhead(model="egp-tmpc", depth=1, horizon=2, headings=4)
    simulate(s, "egp-tmpc", per_step, seed=0)
    assert per_step.info() == {"model_resets": 6, "model_fallbacks": 0}
    once = LookAhead(model="egp-tmpc", depth=1, horizon=2, headings=4, model_reset="once")
    simulate(s, "egp-tmpc", once, seed=0)
    assert once.info() == {"model_resets": 1, "model_fallbacks": 0}
    # outside the hull there is no EGP: the model cannot start, Direct Charge stands in
    out = Scenario(
        pursuers=[[30.0, 10.0], [30.0, -10.0], [40.0, 5.0], [40.0, -5.0]],
        evader=[0.0, 0.0],
        max_steps=5,
    )
    fallback = LookAhead(model="egp-tmpc", depth=1, horizon=2, headings=4)
    simulate(out, "direct-charge", fallback, seed=0)
    assert fallback.model_fallbacks == 5 and fallback.model_resets == 5
    reference = LookAhead(depth=1, horizon=2, headings=4)
    a = simulate(out, "direct-charge", reference, seed=0)
    b = simulate(
        out, "direct-charge", LookAhead(model="egp-tmpc", depth=1, horizon=2, headings=4), seed=0
    )
    assert np.array_equal(a.evader_inputs, b.evader_inputs)


# -- conformance: every registered evader against every registered strategy ----------------
@pytest.mark.slow
@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize("strategy", STRATEGIES.names())
def test_every_evader_plays_every_strategy(strategy, norm):
    s = Scenario.paper(norm).with_(max_steps=40)  # type: ignore[arg-type]
    W, U = s.limits.evader, s.limits.pursuer
    for evader in EVADERS.names():
        ep = simulate(s, strategy, evader, seed=0)
        assert ep.steps == 40 or ep.captured, (strategy, evader)
        assert np.all(np.isfinite(ep.evader)) and np.all(np.isfinite(ep.pursuers))
        assert np.all(W.contains(ep.evader_inputs)), (strategy, evader)
        assert np.all(U.contains(ep.pursuer_inputs.reshape(-1, 2))), (strategy, evader)
        assert ep.evader_policy == evader and ep.strategy == strategy
        if strategy == "egp-tmpc":  # the guarantee, whatever the evader
            assert ep.encirclement_kept, (evader, ep.summary())


# -- the batched hull margin of the look-ahead scoring -------------------------------------
small = st.floats(-20.0, 20.0, allow_nan=False, width=64)


@settings(max_examples=150, deadline=None)
@given(
    st.lists(st.tuples(small, small), min_size=1, max_size=6),
    st.tuples(small, small),
)
def test_batched_hull_margin_equals_hull_margin(pursuers, evader):
    P = np.array(pursuers, dtype=float)
    q = np.array(evader, dtype=float)
    got = _hull_margins(P[None], q[None])[0]
    assert got == pytest.approx(hull_margin(P, q), abs=1e-9)


@pytest.mark.parametrize("config", list(DEGENERATE), ids=list(DEGENERATE))
def test_batched_hull_margin_degenerate(config):
    e, P = DEGENERATE[config]
    P, e = np.array(P, dtype=float), np.array(e, dtype=float)
    tol = 1e-9 * max(1.0, float(np.abs(P).max()))
    assert _hull_margins(P[None], e[None])[0] == pytest.approx(hull_margin(P, e), abs=tol)


def test_batched_hull_margin_many_states_at_once():
    rng = np.random.default_rng(0)
    P = rng.normal(size=(300, 5, 2)) * 40.0
    P[::7, 3] = P[::7, 1]  # coincident pursuers
    P[::11, :, 1] = 2.0 * P[::11, :, 0]  # collinear pursuers
    q = rng.normal(size=(300, 2)) * 30.0
    ref = np.array([hull_margin(P[k], q[k]) for k in range(300)])
    np.testing.assert_allclose(_hull_margins(P, q), ref, rtol=0, atol=1e-9)
    assert (ref < 0).any() and (ref > 0).any()
