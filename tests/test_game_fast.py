"""The game loop's shortcuts against independent computations, bit for bit.

* :func:`encircle.batch.metrics.hull_margins` (the gathered cross products, the successor
  found by a sum, every edge's exact distance for an episode's few states) against
  :func:`encircle.geometry.hull_margin` state by state and
  :func:`encircle.geometry.hull_margins`; :func:`encircle.metrics.step_metrics` against the
  scalar functions.
* :func:`encircle.game.read_only_copy` (a float array on an immutable ``bytes``) and
  :meth:`encircle.game.Game.observe` against ``copy`` and the dataclass.
* The widest-gap evader's fast heading (which reads the read-only copies) against its
  general path written out.
* The noise stream spawned only when there is noise, and the evader's lazy default
  generator.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

import encircle
from encircle import Scenario
from encircle.batch import metrics as bm
from encircle.errors import UsageError
from encircle.evaders.base import Evader
from encircle.evaders.basic import WidestGap, _widest_gap_heading
from encircle.game import Game, Noise, read_only_copy
from encircle.geometry import (
    TWO_PI,
    geom_tol,
    hull_margin,
    hull_margins,
    nearest_distance,
)
from encircle.metrics import step_metrics
from encircle.observation import Observation


def _states(rng: np.random.Generator, S: int, n: int, scale: float) -> tuple:
    """Random states with coincident, collinear and on-the-boundary cases mixed in."""
    P = rng.uniform(-1.0, 1.0, (S, n, 2)) * scale
    E = rng.uniform(-1.0, 1.0, (S, 2)) * scale * 0.7
    P[::7, 1] = P[::7, 0]  # coincident pursuers
    P[::5, 2] = 0.5 * (P[::5, 0] + P[::5, 1])  # three collinear
    E[::9] = P[::9, 0]  # the evader on a pursuer
    E[::11] = 0.5 * (P[::11, 0] + P[::11, 1])  # on a segment (an edge or a diagonal)
    E[::13] = 5.0 * scale  # far outside
    return P, E


@pytest.mark.parametrize("n", [3, 4, 5, 6, 9])
@pytest.mark.parametrize("scale", [1e-3, 1.0, 90.0, 1e120])
@pytest.mark.parametrize("S", [1, 64, bm.EXACT_ALL_STATES + 1])
def test_hull_margins_match_the_scalar_code(n: int, scale: float, S: int) -> None:
    rng = np.random.default_rng(n * 1000 + S)
    P, E = _states(rng, S, n, scale)
    if scale == 90.0:
        P, E = np.round(P), np.round(E)  # integer grids: exact ties and zero margins
    with np.errstate(all="ignore"):
        got = bm.hull_margins(P, E)
        per_state = bm.hull_margins(P, E, per_state=True)
        want = hull_margins(P, E)
        want_each = np.array([hull_margin(P[s], E[s]) for s in range(S)])
    assert got.tobytes() == want.tobytes()
    assert per_state.tobytes() == want_each.tobytes()


def test_paper_episode_margins_state_by_state() -> None:
    ep = encircle.simulate(Scenario.paper("inf"), "voronoi", "widest-gap", seed=0)
    P, E = ep.pursuers, ep.evader
    assert P.shape[0] <= bm.EXACT_ALL_STATES  # the path that computes every edge exactly
    margins, encircled, nearest = step_metrics(P, E)
    each = np.array([hull_margin(P[t], E[t]) for t in range(P.shape[0])])
    assert margins.tobytes() == each.tobytes()
    tol = np.array([geom_tol(P[t], E[t]) for t in range(P.shape[0])])
    assert np.array_equal(encircled, each >= -tol)
    near = np.array([nearest_distance(P[t], E[t]) for t in range(P.shape[0])])
    assert nearest.tobytes() == near.tobytes()


@pytest.mark.parametrize("n", [3, 5, 7])
def test_gathered_cross_products_are_the_written_out_formula(n: int) -> None:
    hi, lo, _, _, other = bm._tables(n)
    rng = np.random.default_rng(n)
    P = rng.normal(size=(11, n, 2)) * 40.0
    XY = P.transpose(2, 1, 0).reshape(2 * n, -1)
    D = XY[hi] - XY[lo]
    cross = D[0] * D[1] - D[2] * D[3]
    for r, (a, b, c) in enumerate(itertools.combinations(range(n), 3)):
        for s in range(P.shape[0]):
            (xa, ya), (xb, yb), (xc, yc) = P[s, a], P[s, b], P[s, c]
            want = (xb - xa) * (yc - ya) - (yb - ya) * (xc - xa)
            assert cross[r, s] == want and math.copysign(1, cross[r, s]) == math.copysign(1, want)
    # the pursuer j of each ordered pair (i, j), i major
    assert other.reshape(n, n - 1).tolist() == [[j for j in range(n) if j != i] for i in range(n)]


@pytest.mark.parametrize(
    "a",
    [
        np.arange(10.0).reshape(5, 2),
        np.array([0.5, -0.0]),
        np.zeros((3, 5, 4))[1, :, 0:2] + 1.5,  # a strided slice (double-integrator rows)
        np.arange(6).reshape(3, 2),  # integers: converted
        [[1.0, 2.0], [3.0, float("inf")]],  # a list
    ],
)
def test_read_only_copy(a: object) -> None:
    want = np.array(a, dtype=float)
    got = read_only_copy(a)  # type: ignore[arg-type]
    assert type(got) is np.ndarray and got.dtype == np.float64 and got.shape == want.shape
    assert got.tobytes() == want.tobytes() and got.flags.c_contiguous and got.flags.aligned
    assert not got.flags.writeable
    with pytest.raises(ValueError):
        got.setflags(write=True)
    with pytest.raises(ValueError):
        got[...] = 0.0
    if isinstance(a, np.ndarray) and a.dtype == np.float64:
        before = got.tobytes()
        a[...] = -7.0  # the copy does not follow the source
        assert got.tobytes() == before


def test_observe_is_the_dataclass() -> None:
    P = np.array([[1.0, 2.0], [-3.0, 4.0], [0.5, -6.0]])
    E = np.array([0.25, -0.5])
    V = np.array([[0.1, 0.0], [0.0, 0.2], [-0.3, 0.1]])
    for vel in (None, V):
        got = Game.observe(7, E, P) if vel is None else Game.observe(7, E, P, vel)
        want = Observation(7, E, P, vel)
        assert type(got) is Observation
        # the fields, plus the mark of an observation of validated state (strategies then
        # skip their check of it: encircle.observation.checked_observation)
        assert [f.name for f in dataclasses.fields(got)] == [
            k for k in vars(got) if k != "_checked"
        ]
        assert vars(got)["_checked"] is True and "_checked" not in vars(want)
        assert got.t == 7 and got.evader.tobytes() == E.tobytes()
        assert got.pursuers.tobytes() == P.tobytes()
        assert (got.pursuer_velocities is None) == (vel is None)
        assert repr(got) == repr(want)
        assert got.relative.tobytes() == want.relative.tobytes()
        assert dataclasses.replace(got, t=8).t == 8
        with pytest.raises(dataclasses.FrozenInstanceError):
            got.t = 3  # type: ignore[misc]
        assert got != want  # eq=False: identity, as for the dataclass
        for arr in (got.evader, got.pursuers):
            assert arr is not E and arr is not P and not arr.flags.writeable


def _general_heading(P: np.ndarray, e: np.ndarray) -> float | None:
    """The general path of WidestGap, written out (angles, sorted gaps, first widest)."""
    d = P - e
    d = d[np.any(d != 0.0, axis=1)]
    if d.shape[0] == 0 or not np.all(np.isfinite(d)):
        return None
    w = np.mod(np.arctan2(d[:, 1], d[:, 0]), TWO_PI)
    a = np.sort(np.where(w < TWO_PI, w, 0.0))
    gaps = np.diff(np.concatenate([a, [a[0] + TWO_PI]]))
    k = int(np.argmax(gaps))
    return float(a[k] + 0.5 * gaps[k])


@pytest.mark.parametrize("seed", range(6))
def test_widest_gap_fast_heading_is_the_general_one(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(200):
        n = int(rng.integers(1, 8))
        P = np.round(rng.normal(size=(n, 2)) * 30.0, int(rng.integers(0, 3)))
        e = np.round(rng.normal(size=2) * 5.0, 1)
        if rng.random() < 0.3:
            P[0, int(rng.integers(2))] = e[0] if rng.random() < 0.5 else e[1]
        if rng.random() < 0.2:
            P[-1] = e  # a coincident pursuer: the fast path declines
        obs = Observation(0, e, P)
        fast = _widest_gap_heading(obs)
        offsets = P - e
        if np.any(np.all(offsets == 0.0, axis=1)):
            assert fast is None
            continue
        want = _general_heading(P, e)
        assert fast is not None and want is not None
        assert fast.hex() == want.hex()
    nan = Observation(0, np.zeros(2), np.array([[1.0, float("nan")], [2.0, 1.0]]))
    assert _widest_gap_heading(nan) is None


def test_widest_gap_output_on_paper_states() -> None:
    sc = Scenario.paper("2")
    ep = encircle.simulate(sc, "egp-tmpc", "widest-gap", seed=0)
    ev = WidestGap()
    game = Game(sc)
    ev.reset(game.observe(0, ep.evader[0], ep.pursuers[0]), game.limits, np.random.default_rng(0))
    for t in range(ep.steps):
        u = ev(game.observe(t, ep.evader[t], ep.pursuers[t]))
        h = _general_heading(ep.pursuers[t], ep.evader[t])
        assert h is not None
        c, s = math.cos(h), math.sin(h)
        c, s = (0.0 if abs(c) < 1e-15 else c), (0.0 if abs(s) < 1e-15 else s)
        assert u.tobytes() == game.W.full_speed(np.array([c, s])).tobytes()
        # the recorded input is the evader's, projected onto W (rounding of the disk)
        assert game.evader_input(u, "w").tobytes() == ep.evader_inputs[t].tobytes()


def test_two_streams_do_not_depend_on_a_third() -> None:
    for seed in (0, 5, 2**40 + 3):
        two = np.random.SeedSequence(seed).spawn(2)
        three = np.random.SeedSequence(seed).spawn(3)
        for a, b in zip(two, three[:2], strict=True):
            assert a.generate_state(8).tolist() == b.generate_state(8).tolist()
            ra, rb = np.random.default_rng(a), np.random.default_rng(b)
            assert ra.random(4).tobytes() == rb.random(4).tobytes()


def test_noise_without_a_generator() -> None:
    quiet = Noise(Scenario.paper("inf"))
    assert not quiet.active
    P, E = np.ones((5, 2)), np.zeros(2)
    assert quiet.observe(E, P) == (E, P)
    noisy = Noise(dataclasses.replace(Scenario.paper("inf"), position_noise=0.1))
    assert noisy.active
    with pytest.raises(UsageError):
        noisy.observe(E, P)
    noisy.rng = np.random.default_rng(1)
    seen_e, _ = noisy.observe(E, P)
    assert np.max(np.abs(seen_e)) <= 0.1


def test_noisy_episode_draws_the_third_stream() -> None:
    sc = dataclasses.replace(
        Scenario.paper("inf"), position_noise=0.01, input_noise=0.02, max_steps=15
    )
    ep = encircle.simulate(sc, "voronoi", "straight", seed=4)
    # the same game played by hand with the three streams of the seed
    _, _, third = np.random.SeedSequence(4).spawn(3)
    noise = Noise(sc, np.random.default_rng(third))
    strat = encircle.strategies.make_strategy("voronoi", sc)
    game = Game(sc)
    rng_s = np.random.default_rng(np.random.SeedSequence(4).spawn(2)[0])
    P, E = np.array(sc.pursuers, dtype=float), np.array(sc.evader, dtype=float)
    strat.reset(game.observe(0, *noise.observe(E, P)), game.limits, rng_s)
    for t in range(ep.steps):
        assert P.tobytes() == ep.pursuers[t].tobytes()
        up = noise.apply(game.pursuer_inputs(strat.act(game.observe(t, *noise.observe(E, P))), "v"))
        P, E = P + up, E + ep.evader_inputs[t]
    assert P.tobytes() == ep.pursuers[ep.steps].tobytes()


def test_evader_default_generator_is_lazy_and_the_same() -> None:
    ev = Evader()
    assert "_rng" in vars(ev) and vars(ev)["_rng"] is None
    assert ev.rng.random(3).tobytes() == np.random.default_rng(0).random(3).tobytes()
    given = np.random.default_rng(9)
    ev.reset(Observation(0, np.zeros(2), np.ones((3, 2))), Scenario.paper("inf").limits, given)
    assert ev.rng is given
