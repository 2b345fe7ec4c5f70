"""Conformance, determinism and hand-checked behaviour of the built-in evaders."""

from __future__ import annotations

import math

import numpy as np
import pytest

from encircle.errors import RegistryError, ValidationError
from encircle.evaders import (
    EVADERS,
    Evader,
    FleeNearest,
    RandomEvader,
    Straight,
    WidestGap,
    make_evader,
)
from encircle.observation import Observation
from encircle.scenario import Limits, Scenario
from encircle.sets import InputSet

NORMS = ("inf", "2")

# (registered name, options, documented to move at full speed in a generic configuration)
CASES = [
    ("straight", {}, True),
    ("straight", {"heading": 0.3}, True),
    ("straight", {"heading": -2.0}, True),
    ("flee-nearest", {}, True),
    ("widest-gap", {}, True),
    ("random", {}, True),
    ("random", {"mode": "extreme"}, True),
    ("random", {"mode": "uniform"}, False),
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


def rollout(name: str, options: dict, norm: str, seed: int, steps: int = 50) -> np.ndarray:
    """Inputs of a 50-step game with static pursuers, the evader moving by its input."""
    position = PAPER.evader.copy()
    first = obs(position, PAPER.pursuers)
    evader = started(name, options, norm, first, seed)
    inputs = []
    for t in range(steps):
        u = evader(obs(position, PAPER.pursuers, t))
        inputs.append(u)
        position = position + u
    return np.array(inputs)


def check_valid(u, W: InputSet) -> None:
    assert isinstance(u, np.ndarray)
    assert u.shape == (2,)
    assert u.dtype == np.float64
    assert np.all(np.isfinite(u))
    assert W.contains(u)


# -- registry -----------------------------------------------------------------------------
def test_registry_names_and_every_name_is_covered():
    basic = {"flee-nearest", "random", "straight", "widest-gap"}
    assert basic <= set(EVADERS.names())
    assert {name for name, _, _ in CASES} == basic


@pytest.mark.parametrize("name", EVADERS.names())
def test_class_name_attribute_matches_registration(name):
    evader = EVADERS.get(name)()
    assert isinstance(evader, Evader)
    assert type(evader).name == name
    assert EVADERS.summary(name)


def test_make_evader_by_name_with_options():
    e = make_evader("straight", heading=0.0)
    assert isinstance(e, Straight)
    assert e.heading == 0.0
    assert isinstance(make_evader("random", mode="uniform"), RandomEvader)


def test_make_evader_returns_callables_unchanged_and_instantiates_classes():
    def policy(observation):
        return np.zeros(2)

    assert make_evader(policy) is policy
    instance = WidestGap()
    assert make_evader(instance) is instance
    assert isinstance(make_evader(FleeNearest), FleeNearest)
    assert make_evader(Straight, heading=1.0).heading == 1.0


def test_make_evader_errors():
    with pytest.raises(RegistryError, match=r"'nope'.*flee-nearest.*random.*straight.*widest-gap"):
        make_evader("nope")
    with pytest.raises(ValidationError, match="42"):
        make_evader(42)
    with pytest.raises(ValidationError, match="heading"):
        make_evader(lambda o: np.zeros(2), heading=0.0)
    with pytest.raises(ValidationError, match="unknown option 'speed'; it accepts heading"):
        make_evader("straight", speed=2.0)


@pytest.mark.parametrize("bad", ["fast", "", None, 3])
def test_random_mode_is_validated(bad):
    with pytest.raises(ValidationError, match=repr(bad)):
        RandomEvader(mode=bad)


@pytest.mark.parametrize("bad", [math.nan, math.inf, "down", None, True])
def test_straight_heading_is_validated(bad):
    with pytest.raises(ValidationError, match="heading"):
        Straight(heading=bad)


@pytest.mark.parametrize("name", EVADERS.names())
def test_use_before_reset_is_an_error(name):
    with pytest.raises(RuntimeError, match="reset"):
        EVADERS.get(name)()(obs(PAPER.evader, PAPER.pursuers))


# -- conformance --------------------------------------------------------------------------
@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize(("name", "options", "full"), CASES, ids=CASE_IDS)
def test_output_is_valid_and_at_documented_speed(name, options, full, norm):
    W = limits(norm).evader
    position = PAPER.evader.copy()
    evader = started(name, options, norm, obs(position, PAPER.pursuers), seed=3)
    for t in range(50):
        u = evader(obs(position, PAPER.pursuers, t))
        check_valid(u, W)
        if full:
            assert W.norm_of(u) == pytest.approx(W.radius, rel=1e-12)
        position = position + u


@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize(("name", "options", "full"), CASES, ids=CASE_IDS)
def test_returned_array_is_fresh(name, options, full, norm):
    o = obs(PAPER.evader, PAPER.pursuers)
    evader = started(name, options, norm, o)
    u = evader(o)
    u[:] = 1e6  # the caller may mutate its input; the evader must not be affected
    check_valid(evader(o), limits(norm).evader)


@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize(("name", "options", "full"), CASES, ids=CASE_IDS)
def test_respects_a_zero_speed_bound(name, options, full, norm):
    o = obs(PAPER.evader, PAPER.pursuers)
    evader = EVADERS.get(name)(**options)
    evader.reset(o, limits(norm, u_e=0.0), np.random.default_rng(0))
    assert np.array_equal(evader(o), np.zeros(2))


@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize(("name", "options", "full"), CASES, ids=CASE_IDS)
@pytest.mark.parametrize("config", list(DEGENERATE), ids=list(DEGENERATE))
def test_degenerate_configurations_give_valid_inputs(name, options, full, norm, config):
    evader_pos, pursuers = DEGENERATE[config]
    o = obs(evader_pos, pursuers)
    evader = started(name, options, norm, o)
    for _ in range(3):
        check_valid(evader(o), limits(norm).evader)


# -- determinism --------------------------------------------------------------------------
@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize(("name", "options", "full"), CASES, ids=CASE_IDS)
def test_same_seed_same_bits(name, options, full, norm):
    a = rollout(name, options, norm, seed=12345)
    b = rollout(name, options, norm, seed=12345)
    assert a.shape == (50, 2)
    assert np.array_equal(a, b)


@pytest.mark.parametrize("norm", NORMS)
def test_reset_restarts_the_random_sequence(norm):
    o = obs(PAPER.evader, PAPER.pursuers)
    evader = RandomEvader("uniform")
    evader.reset(o, limits(norm), np.random.default_rng(7))
    first = [evader(o) for _ in range(5)]
    evader.reset(o, limits(norm), np.random.default_rng(7))
    again = [evader(o) for _ in range(5)]
    assert np.array_equal(first, again)


@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize("mode", ["extreme", "uniform"])
def test_random_depends_on_the_seed(norm, mode):
    a = rollout("random", {"mode": mode}, norm, seed=1)
    b = rollout("random", {"mode": mode}, norm, seed=2)
    assert not np.array_equal(a, b)


# -- hand-checked behaviour ---------------------------------------------------------------
@pytest.mark.parametrize("norm", NORMS)
def test_flee_nearest_moves_away_from_the_nearest(norm):
    o = obs([0.0, 0.0], [[1.0, 0.0], [0.0, 5.0], [-7.0, 0.0], [0.0, -3.0]])
    u = started("flee-nearest", {}, norm, o)(o)
    assert np.array_equal(u, [-1.0, 0.0])


def test_flee_nearest_diagonal_box_and_disk():
    o = obs([1.0, 1.0], [[2.0, 3.0], [9.0, 9.0]])  # nearest offset (1, 2)
    box = started("flee-nearest", {}, "inf", o)(o)
    assert np.allclose(box, [-0.5, -1.0], rtol=0, atol=1e-15)
    disk = started("flee-nearest", {}, "2", o)(o)
    assert np.allclose(disk, -np.array([1.0, 2.0]) / math.sqrt(5.0), rtol=0, atol=1e-15)


def test_flee_nearest_skips_a_pursuer_on_the_evader():
    o = obs([0.0, 0.0], [[0.0, 0.0], [0.0, 2.0], [0.0, -9.0]])
    assert np.array_equal(started("flee-nearest", {}, "inf", o)(o), [0.0, -1.0])


@pytest.mark.parametrize("norm", NORMS)
def test_widest_gap_heads_into_the_widest_gap(norm):
    # directions 0, 90 and 180 degrees: the widest gap is 180..360, bisected at 270
    o = obs([1.0, 1.0], [[4.0, 1.0], [1.0, 3.0], [-2.0, 1.0]])
    u = started("widest-gap", {}, norm, o)(o)
    assert np.allclose(u, [0.0, -1.0], rtol=0, atol=1e-12)


def test_widest_gap_wrapping_gap_and_box_scaling():
    # directions 100, 200 and 300 degrees: the widest gap 300..460 wraps through 0; its
    # bisector is 20 degrees, reached in the box at x = u_e (|cos 20| > |sin 20|)
    deg = np.deg2rad([100.0, 200.0, 300.0])
    o = obs([0.0, 0.0], 3.0 * np.column_stack([np.cos(deg), np.sin(deg)]))
    u = started("widest-gap", {}, "inf", o)(o)
    h = math.radians(20.0)
    assert np.allclose(u, [1.0, math.tan(h)], rtol=0, atol=1e-12)
    u2 = started("widest-gap", {}, "2", o)(o)
    assert np.allclose(u2, [math.cos(h), math.sin(h)], rtol=0, atol=1e-12)


def test_widest_gap_single_direction_flees_straight_away():
    o = obs([0.0, 0.0], [[0.0, 2.0], [0.0, 5.0], [0.0, 0.0]])
    u = started("widest-gap", {}, "2", o)(o)
    assert np.allclose(u, [0.0, -1.0], rtol=0, atol=1e-12)


@pytest.mark.parametrize("config", ["all-on-evader", "single-pursuer-on-evader"])
@pytest.mark.parametrize("name", ["flee-nearest", "widest-gap"])
def test_no_direction_means_standing_still(name, config):
    evader_pos, pursuers = DEGENERATE[config]
    o = obs(evader_pos, pursuers)
    assert np.array_equal(started(name, {}, "inf", o)(o), np.zeros(2))


def test_straight_heading_zero_box():
    o = obs(PAPER.evader, PAPER.pursuers)
    evader = Straight(heading=0.0)
    evader.reset(o, limits("inf", u_e=0.7), np.random.default_rng(0))
    assert np.array_equal(evader(o), [0.7, 0.0])


@pytest.mark.parametrize("norm", NORMS)
def test_straight_default_is_exactly_down(norm):
    o = obs(PAPER.evader, PAPER.pursuers)
    assert np.array_equal(started("straight", {}, norm, o)(o), [0.0, -1.0])


def test_straight_box_moves_along_heading_not_to_a_corner():
    o = obs(PAPER.evader, PAPER.pursuers)
    u = started("straight", {"heading": math.atan2(1.0, 2.0)}, "inf", o)(o)
    assert np.allclose(u, [1.0, 0.5], rtol=0, atol=1e-15)


def test_random_extreme_box_hits_every_corner_uniformly():
    o = obs(PAPER.evader, PAPER.pursuers)
    evader = started("random", {"mode": "extreme"}, "inf", o, seed=5)
    draws = np.array([evader(o) for _ in range(4000)])
    corners, counts = np.unique(draws, axis=0, return_counts=True)
    assert {tuple(c) for c in corners} == {(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)}
    assert np.all(np.abs(counts - 1000) < 150)  # ~5 standard deviations


def test_random_extreme_disk_angles_are_uniform():
    o = obs(PAPER.evader, PAPER.pursuers)
    evader = started("random", {"mode": "extreme"}, "2", o, seed=5)
    draws = np.array([evader(o) for _ in range(4000)])
    theta = np.mod(np.arctan2(draws[:, 1], draws[:, 0]), 2 * math.pi)
    counts, _ = np.histogram(theta, bins=8, range=(0.0, 2 * math.pi))
    assert np.all(np.abs(counts - 500) < 110)


@pytest.mark.parametrize("norm", NORMS)
def test_random_uniform_fills_the_set(norm):
    o = obs(PAPER.evader, PAPER.pursuers)
    evader = started("random", {"mode": "uniform"}, norm, o, seed=5)
    draws = np.array([evader(o) for _ in range(4000)])
    W = limits(norm).evader
    assert np.all(W.contains(draws))
    assert np.allclose(draws.mean(axis=0), 0.0, atol=0.06)
    if norm == "inf":
        # uniform per coordinate: a quarter of the draws in each quadrant of the box
        inner = np.mean(np.all(np.abs(draws) <= 0.5, axis=1))
        assert inner == pytest.approx(0.25, abs=0.03)
    else:
        # uniform on the area: P(|u| <= r/2) = 1/4 (a radial-uniform sampler would give 1/2)
        inner = np.mean(np.hypot(draws[:, 0], draws[:, 1]) <= 0.5)
        assert inner == pytest.approx(0.25, abs=0.03)


def test_widest_gap_heading_equals_the_array_formula():
    """The float path's heading, bit for bit, against numpy's mod / arctan2 / sort / argmax.

    Offsets on the axes (``arctan2`` of ``+-0.0``, ``+-pi``) and just below the positive x
    axis (an angle that ``mod`` rounds up to ``2 pi``, wrapped to 0) are included.
    """
    from encircle.evaders.basic import _widest_gap_heading

    rng = np.random.default_rng(11)
    two_pi = 2.0 * math.pi
    special = np.array(
        [[1.0, 0.0], [1.0, -0.0], [-1.0, 0.0], [-1.0, -0.0], [0.0, 1.0], [-0.0, -1.0],
         [1.0, -1e-17], [3.0, -1e-300], [-2.0, 1e-300]]
    )  # fmt: skip
    for _ in range(3000):
        n = int(rng.integers(1, 9))
        P = rng.standard_normal((n, 2)) * 10.0 ** rng.integers(-6, 6)
        k = int(rng.integers(0, 3))
        if k:
            P[:k] = special[rng.integers(0, len(special), size=k)][: min(k, n)]
        e = np.zeros(2) if rng.random() < 0.5 else rng.uniform(-1, 1, size=2)
        d = (P + e) - e
        if not np.all(np.any(d != 0.0, axis=1)):
            continue
        obs = Observation(0, e, P + e)
        a = np.mod(np.arctan2(d[:, 1], d[:, 0]), two_pi)
        a = np.sort(np.where(a >= two_pi, 0.0, a))
        gaps = np.diff(np.concatenate([a, [a[0] + two_pi]]))
        j = int(np.argmax(gaps))
        want = float(a[j] + 0.5 * gaps[j])
        got = _widest_gap_heading(obs)
        assert got is not None
        assert got == want and math.copysign(1.0, got) == math.copysign(1.0, want)
