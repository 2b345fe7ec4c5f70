"""The dominance evader: contract, degenerate inputs, the re-planning guarantee, simulation.

Captures are checked directly from the positions (``min_i ||p_i - e||_2 <= r_c``), not
through :mod:`encircle.capture_bound`.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import encircle
from encircle import Scenario
from encircle.capture_bound import capture_time_bound
from encircle.errors import UsageError, ValidationError
from encircle.evaders import Evader
from encircle.evaders.dominance import DominanceEvader
from encircle.observation import Observation
from encircle.scenario import Limits
from encircle.sets import InputSet

NORMS = ("inf", "2")
PAPER = Scenario.paper()

DEGENERATE = {
    "all-on-evader": ([0.0, 0.0], [[0.0, 0.0]] * 4),
    "coincident-pursuers": ([0.0, 0.0], [[3.0, 4.0]] * 5),
    "coincident-far": ([0.0, 0.0], [[30.0, 40.0]] * 5),
    "evader-on-a-pursuer": ([1.0, 2.0], [[1.0, 2.0], [10.0, 0.0], [-5.0, 5.0], [0.0, -9.0]]),
    "single-pursuer": ([0.0, 0.0], [[20.0, -10.0]]),
    "single-pursuer-on-evader": ([7.0, 7.0], [[7.0, 7.0]]),
    "collinear-through-evader": ([0.0, 0.0], [[-10.0, 0.0], [20.0, 0.0], [50.0, 0.0]]),
    "symmetric-square": ([0.0, 0.0], [[9.0, 0.0], [0.0, 9.0], [-9.0, 0.0], [0.0, -9.0]]),
    "axis-aligned-grid": ([0.0, 0.0], [[20.0, 20.0], [-20.0, 20.0], [20.0, -20.0], [-20.0, -20.0]]),
    "pursuer-subnormally-close": ([0.0, 0.0], [[5e-324, 0.0], [10.0, 0.0], [0.0, -10.0]]),
    "huge-coordinates": ([1e12, -1e12], [[1e12 + 9, -1e12], [1e12, -1e12 + 9], [-1e12, 0.0]]),
}


def limits(norm: str, u_e: float = 1.0, u_p: float = 1.1, r_c: float = 5.0) -> Limits:
    return Limits(pursuer=InputSet(u_p, norm), evader=InputSet(u_e, norm), capture_radius=r_c)


def started(norm: str, o: Observation, **options) -> DominanceEvader:
    ev = DominanceEvader(**options)
    ev.reset(o, limits(norm), np.random.default_rng(0))
    return ev


def check_valid(u, W: InputSet) -> None:
    assert isinstance(u, np.ndarray) and u.shape == (2,) and u.dtype == np.float64
    assert np.all(np.isfinite(u)) and W.contains(u)


def captured(P, e, r_c) -> bool:
    return bool(np.min(np.linalg.norm(np.asarray(P) - e, axis=1)) <= r_c)


# -- contract -----------------------------------------------------------------------------
def test_is_an_evader_named_dominance():
    assert issubclass(DominanceEvader, Evader) and DominanceEvader.name == "dominance"


def test_use_before_reset():
    with pytest.raises(UsageError, match="reset"):
        DominanceEvader()(Observation.make(0, PAPER.evader, PAPER.pursuers))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"horizon": 0}, "horizon"),
        ({"horizon": "long"}, "horizon"),
        ({"refine_iters": -1}, "refine_iters"),
        ({"refine_iters": 1.5}, "refine_iters"),
    ],
)
def test_options_are_validated(kwargs, field):
    with pytest.raises(ValidationError, match=field):
        DominanceEvader(**kwargs)


def test_options_are_keyword_only():
    with pytest.raises(TypeError):
        DominanceEvader(100)  # type: ignore[misc]


@pytest.mark.parametrize("norm", NORMS)
def test_first_move_is_an_escape_no_pursuer_can_catch_before_the_bound(norm):
    sc = Scenario.paper(norm)
    o = Observation.make(0, sc.evader, sc.pursuers)
    ev = started(norm, o)
    u = ev(o)
    check_valid(u, limits(norm).evader)
    T = capture_time_bound(sc).steps
    # every pursuer can be anywhere in p_i + s U at step s: check the distance to that set
    U = 1.1
    for s in range(1, T):
        y = sc.evader + s * u - sc.pursuers
        if norm == "2":
            dist = np.maximum(np.linalg.norm(y, axis=1) - s * U, 0.0)
        else:
            dist = np.linalg.norm(y - np.clip(y, -s * U, s * U), axis=1)
        assert dist.min() > 5.0
    assert ev.last_bound is not None and ev.last_bound.steps == T


@pytest.mark.parametrize("norm", NORMS)
def test_returned_array_is_fresh(norm):
    o = Observation.make(0, PAPER.evader, PAPER.pursuers)
    ev = started(norm, o)
    first = ev(o)
    first[:] = 1e6
    check_valid(ev(o), limits(norm).evader)


@pytest.mark.parametrize("norm", NORMS)
def test_respects_a_zero_speed_bound(norm):
    o = Observation.make(0, PAPER.evader, PAPER.pursuers)
    ev = DominanceEvader()
    ev.reset(o, limits(norm, u_e=0.0), np.random.default_rng(0))
    assert np.array_equal(ev(o), np.zeros(2))


@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize("r_c", [5.0, 0.5])
@pytest.mark.parametrize("config", list(DEGENERATE), ids=list(DEGENERATE))
def test_degenerate_configurations_give_valid_inputs(norm, r_c, config):
    e, P = DEGENERATE[config]
    o = Observation.make(0, e, P)
    ev = DominanceEvader()
    ev.reset(o, limits(norm, r_c=r_c), np.random.default_rng(0))
    for t in range(2):
        u = ev(Observation.make(t, e, P))
        check_valid(u, limits(norm).evader)
        if captured(P, np.asarray(e), r_c):  # nothing to escape: stand still
            assert np.array_equal(u, np.zeros(2)) and ev.last_bound.steps == 0


@pytest.mark.parametrize("norm", NORMS)
def test_faster_evader_moves_at_most_at_pursuer_speed(norm):
    o = Observation.make(0, PAPER.evader, PAPER.pursuers)
    ev = DominanceEvader()
    ev.reset(o, limits(norm, u_e=2.0), np.random.default_rng(0))
    u = ev(o)
    assert InputSet(1.1, norm).contains(u) and ev.last_bound.reduced


# -- determinism and the re-planning guarantee --------------------------------------------
def rollout(norm: str, seed: int, n: int, steps: int):
    """The evader against pursuers moving at random inside U (seeded), positions checked."""
    rng = np.random.default_rng(seed)
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    rad = rng.uniform(25.0, 45.0, n)
    P = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])
    e = np.zeros(2)
    L = limits(norm, r_c=2.0)
    ev = DominanceEvader()
    ev.reset(Observation.make(0, e, P), L, np.random.default_rng(seed))
    bounds, moves = [], []
    for t in range(steps):
        o = Observation.make(t, e, P)
        u = ev(o)
        moves.append(u)
        bounds.append(ev.last_bound.steps)
        push = L.pursuer.project(rng.normal(size=(n, 2)) + 0.8 * (e - P) / 10.0)
        P, e = P + push, e + u
        if captured(P, e, 2.0):
            return bounds, np.array(moves), t + 1
    return bounds, np.array(moves), None


@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize(("seed", "n"), [(0, 5), (1, 10)])
def test_replanned_bound_drops_by_at_most_one_and_capture_never_beats_it(norm, seed, n):
    bounds, _, capture = rollout(norm, seed, n, steps=25)
    assert all(b1 >= b0 - 1 for b0, b1 in itertools.pairwise(bounds))
    if capture is not None:
        assert capture >= bounds[0]


@pytest.mark.parametrize("norm", NORMS)
def test_deterministic_bit_for_bit_and_rng_free(norm):
    _, a, _ = rollout(norm, 3, 5, steps=6)
    _, b, _ = rollout(norm, 3, 5, steps=6)
    assert a.tobytes() == b.tobytes()
    o = Observation.make(0, PAPER.evader, PAPER.pursuers)
    outs = []
    for seed in (0, 99):
        ev = DominanceEvader()
        ev.reset(o, limits(norm), np.random.default_rng(seed))
        outs.append(ev(o).tobytes())
    assert outs[0] == outs[1]


def test_reset_forgets_the_previous_game():
    o = Observation.make(0, PAPER.evader, PAPER.pursuers)
    ev = started("inf", o)
    first = ev(o)
    ev(Observation.make(1, PAPER.evader + first, PAPER.pursuers))
    ev.reset(o, limits("inf"), np.random.default_rng(0))
    assert ev.last_bound is None
    assert np.array_equal(ev(o), first)


# -- in the simulator -----------------------------------------------------------------------
def first_capture(ep, r_c: float) -> int | None:
    hits = [t for t in range(ep.pursuers.shape[0]) if captured(ep.pursuers[t], ep.evader[t], r_c)]
    return hits[0] if hits else None


@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize(
    ("strategy", "scale"),
    # egp-tmpc's tube QPs make a full paper game slow: here on the paper scenario shrunk
    # about the evader (bound ~20 steps); the paper scenario itself is in the slow test
    [("direct-charge", 1.0), ("voronoi", 1.0), ("egp-tmpc", 0.3)],
)
def test_no_built_in_strategy_captures_before_the_bound(norm, strategy, scale):
    sc = Scenario.paper(norm)
    sc = sc.with_(pursuers=scale * sc.pursuers)
    T = capture_time_bound(sc).steps
    ep = encircle.simulate(sc, strategy, DominanceEvader(), seed=0, max_steps=T + 3)
    first = first_capture(ep, 5.0)
    assert first is None or first >= T
    assert ep.capture_step == first


@pytest.mark.slow
@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize("strategy", ["direct-charge", "voronoi", "egp-tmpc"])
def test_full_games_against_the_built_in_strategies(norm, strategy):
    sc = Scenario.paper(norm)
    T = capture_time_bound(sc).steps
    ep = encircle.simulate(sc, strategy, DominanceEvader(), seed=0)
    first = first_capture(ep, 5.0)
    assert first is None or first >= T
    assert ep.capture_step == first
