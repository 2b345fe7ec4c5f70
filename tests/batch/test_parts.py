"""The batched engine's parts against the scalar code they replicate, and its errors.

Each vectorised piece is compared, bit for bit, with the scalar function it stands for on
random and degenerate inputs (coincident and collinear pursuers, pursuers on the evader,
lattice points, tiny boxes); the NumPy behaviours the pieces rely on (``vecdot`` of
2-vectors, row-wise sums, block draws of a generator) are checked on their own.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import encircle
from encircle.batch import simulate_batch, simulate_batch_table
from encircle.batch._common import EpisodeConstants
from encircle.batch._pyhypot import py_hypot
from encircle.batch.cells import evader_cells
from encircle.batch.engine import check_pursuer_inputs
from encircle.batch.metrics import hull_margins, step_metrics
from encircle.batch.strategies import ScalarStrategies, make_batch_strategy
from encircle.geometry import hull_margin
from encircle.geometry import hull_margins as geometry_hull_margins
from encircle.metrics import step_metrics as scalar_step_metrics
from encircle.voronoi_cells import evader_cell


def _states(rng: np.random.Generator, S: int, N: int) -> tuple[np.ndarray, np.ndarray]:
    P = rng.uniform(-100, 100, (S, N, 2))
    E = rng.uniform(-120, 120, (S, 2))
    k = S // 8
    P[:k, 1] = P[:k, 0]  # coincident pursuers
    P[k : 2 * k, 2] = 0.5 * (P[k : 2 * k, 0] + P[k : 2 * k, 1])  # collinear
    P[2 * k : 3 * k] = np.round(P[2 * k : 3 * k] / 25) * 25  # lattice: ties everywhere
    E[2 * k : 3 * k] = np.round(E[2 * k : 3 * k] / 25) * 25
    P[3 * k : 4 * k, 0] = E[3 * k : 4 * k]  # a pursuer on the evader
    P[4 * k : 5 * k] = E[4 * k : 5 * k, None] + rng.uniform(-1e-6, 1e-6, (k, N, 2))
    return P, E


def test_py_hypot_is_math_hypot() -> None:
    rng = np.random.default_rng(0)
    n = 20_000
    x = rng.standard_normal(n) * np.exp2(rng.integers(-50, 50, n).astype(float))
    y = rng.standard_normal(n) * np.exp2(rng.integers(-50, 50, n).astype(float))
    x[:100], y[:100] = 0.0, rng.standard_normal(100)
    x[100:200] = np.arange(100.0)
    y[100:200] = np.arange(100.0) * 0.75  # exact Pythagorean cases
    x[200:210] = 1e-310  # subnormal: left to math.hypot
    got = py_hypot(x, y)
    want = np.array([math.hypot(a, b) for a, b in zip(x.tolist(), y.tolist(), strict=True)])
    assert got.tobytes() == want.tobytes()


@pytest.mark.parametrize("spread", [0, 4, 300])
def test_py_hypot_is_math_hypot_on_normal_inputs(spread: int) -> None:
    # every largest coordinate normal and finite (the unmasked path), coordinates from
    # equal magnitudes to far apart (one square vanishing beside the other), signs mixed
    rng = np.random.default_rng(spread + 7)
    n = 20_000
    x = rng.standard_normal(n) * np.exp2(rng.integers(-spread, spread + 1, n).astype(float))
    y = rng.standard_normal(n) * np.exp2(rng.integers(-spread, spread + 1, n).astype(float))
    x[:50], y[:50] = 3.0 * np.arange(1, 51), -4.0 * np.arange(1, 51)  # exact results
    y[50:100] = 0.0  # one coordinate zero, the other not
    y[100:150] = -0.0
    got = py_hypot(x.reshape(100, 200), y.reshape(100, 200))
    want = np.array([math.hypot(a, b) for a, b in zip(x.tolist(), y.tolist(), strict=True)])
    assert got.shape == (100, 200)
    assert got.ravel().tobytes() == want.tobytes()


def test_py_hypot_of_zeros_and_specials() -> None:
    x = np.array([0.0, -0.0, 0.0, -0.0, 5e-324, 1e300, np.inf, 1.0])
    y = np.array([0.0, 0.0, -0.0, -0.0, 0.0, 1e300, 2.0, -np.inf])
    got = py_hypot(x, y)
    want = np.array([math.hypot(a, b) for a, b in zip(x.tolist(), y.tolist(), strict=True)])
    assert got.tobytes() == want.tobytes()


def test_vecdot_is_the_dot_of_two_vectors() -> None:
    # encircle.geometry.segment_distance computes `a @ b` of 2-vectors (one fused product
    # on some machines); the batched margins rely on numpy.vecdot using the same kernel
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(5000, 2)) * 100, rng.normal(size=(5000, 2)) * 100
    want = np.array([float(a[i] @ b[i]) for i in range(a.shape[0])])
    assert np.vecdot(a, b).tobytes() == want.tobytes()


def test_row_sums_add_like_one_row() -> None:
    rng = np.random.default_rng(2)
    for c in range(1, 14):
        X = rng.normal(size=(200, c)) * 10.0 ** rng.uniform(-8, 8, (200, c))
        rows = np.array([X[r].sum() for r in range(200)])
        assert X.sum(axis=1).tobytes() == rows.tobytes()
        Y = rng.normal(size=(200, c, 2)) * 10.0 ** rng.uniform(-8, 8, (200, c, 2))
        rows2 = np.array([Y[r].sum(axis=0) for r in range(200)])
        assert Y.sum(axis=1).tobytes() == rows2.tobytes()


def test_block_draws_are_the_per_step_draws() -> None:
    for draw in (
        lambda g, k: g.integers(4, size=k),
        lambda g, k: g.uniform(-1.5, 1.5, size=(k, 2)),
        lambda g, k: g.uniform(0.0, 2 * math.pi, size=k),
    ):
        a, b = np.random.default_rng(3), np.random.default_rng(3)
        block = draw(a, 64)
        steps = np.array([draw(b, 1)[0] for _ in range(64)])
        assert np.asarray(block).tobytes() == steps.tobytes()


@pytest.mark.slow
@pytest.mark.parametrize("N", [3, 5, 8])
def test_hull_margins_equal_geometry(N: int) -> None:
    rng = np.random.default_rng(N)
    P, E = _states(rng, 800, N)
    want = np.array([hull_margin(P[s], E[s]) for s in range(P.shape[0])])
    assert hull_margins(P, E, per_state=True).tobytes() == want.tobytes()
    assert hull_margins(P, E).tobytes() == geometry_hull_margins(P, E).tobytes()
    for got, ref in zip(step_metrics(P, E), scalar_step_metrics(P, E), strict=True):
        assert got.tobytes() == ref.tobytes()


@pytest.mark.parametrize("N", [3, 5, 7])
def test_cells_equal_evader_cell(N: int) -> None:
    rng = np.random.default_rng(10 + N)
    P, E = _states(rng, 240, N)
    b = np.full(P.shape[0], 150.0)
    b[-30:] = rng.uniform(0.5, 20.0, 30)  # boxes that cut the cell
    cells = evader_cells(E, P, b)
    VX, VY = cells.vertices()
    mids, nb, clipped = cells.midpoints, cells.neighbours, cells.clipped
    cen, far = cells.centroids(), cells.farthest_vertices()
    for s in range(P.shape[0]):
        ref = evader_cell(E[s], P[s], b[s])
        K = ref.vertices.shape[0]
        assert int(cells.count[s]) == K
        assert np.column_stack([VX[s, :K], VY[s, :K]]).tobytes() == ref.vertices.tobytes()
        assert np.array_equal(nb[s], ref.neighbours)
        assert mids[s].tobytes() == ref.midpoints.tobytes()
        assert bool(clipped[s]) == ref.clipped
        assert cen[s].tobytes() == ref.centroid.tobytes()
        assert far[s].tobytes() == ref.farthest_vertex().tobytes()


@pytest.mark.parametrize("S", [8, 120])
def test_cells_of_the_same_arrays_again_equal_evader_cell(S: int) -> None:
    # a second call with the same arrays (the strategy's, then the evader's) gives the
    # cells of those states; new values in them, or other box sizes, give the new cells
    rng = np.random.default_rng(31 + S)
    P, E = _states(rng, S, 5)
    b = np.full(S, 150.0)

    def same_as_scalar(cells, E, P, b) -> None:  # type: ignore[no-untyped-def]
        VX, VY = cells.vertices()
        mids = cells.midpoints
        for s in range(S):
            ref = evader_cell(E[s], P[s], b[s])
            K = ref.vertices.shape[0]
            assert int(cells.count[s]) == K
            assert np.column_stack([VX[s, :K], VY[s, :K]]).tobytes() == ref.vertices.tobytes()
            assert mids[s].tobytes() == ref.midpoints.tobytes()

    first = evader_cells(E, P, b)
    again = evader_cells(E, P, np.full(S, 150.0))
    same_as_scalar(again, E, P, b)
    assert not again.X.flags.writeable and not again.shared.flags.writeable
    P[:, 0] += 7.0  # in place: the same objects, new values
    moved = evader_cells(E, P, b)
    assert moved is not first
    same_as_scalar(moved, E, P, b)
    small = np.full(S, 3.0)
    same_as_scalar(evader_cells(E, P, small), E, P, small)


def test_the_cells_kept_for_a_call_again_are_each_threads_own() -> None:
    # batches may be played in several threads at once (a Dask worker with several
    # threads): a thread never gets the cells another thread kept
    import threading

    rng = np.random.default_rng(5)
    P, E = _states(rng, 40, 5)
    b = np.full(40, 150.0)
    mine = evader_cells(E, P, b)
    assert evader_cells(E, P, b) is mine  # kept for this thread
    got: list[object] = []
    worker = threading.Thread(target=lambda: got.append(evader_cells(E, P, b)))
    worker.start()
    worker.join()
    assert got and got[0] is not mine  # computed afresh in the other thread
    theirs = got[0]
    for name in ("X", "Y", "owners", "count", "shared"):
        assert getattr(theirs, name).tobytes() == getattr(mine, name).tobytes()
    assert evader_cells(E, P, b) is mine  # the other thread's call left this one's alone


def test_scalar_fallback_equals_vectorised_strategy() -> None:
    scenarios = [encircle.Scenario.paper(), encircle.Scenario.paper("2")]
    c = EpisodeConstants.of(scenarios)
    vec = make_batch_strategy("voronoi", c)
    fallback = ScalarStrategies("voronoi", c, "voronoi", {})
    rng = np.random.default_rng(4)
    for b, sc in enumerate(scenarios):
        obs = encircle.Observation(0, sc.evader, sc.pursuers)
        vec.reset(b, obs, sc.limits, rng)
        fallback.reset(b, obs, sc.limits, rng)
    idx = np.arange(2)
    E = np.array([sc.evader for sc in scenarios])
    P = np.array([sc.pursuers for sc in scenarios])
    t = np.zeros(2, dtype=np.intp)
    assert vec.act(t, idx, E, P)[0].tobytes() == fallback.act(t, idx, E, P)[0].tobytes()
    assert [vec.info(b) for b in idx] == [fallback.info(b) for b in idx]


def test_episodes_that_never_step_equal_simulate() -> None:
    sc = encircle.Scenario.paper()
    caught = sc.with_(pursuers=[[1.0, 0.0], *sc.pursuers[1:].tolist()])
    for strategy in ("voronoi", "egp-tmpc"):
        got = simulate_batch([caught, sc], strategy, "straight", [0, 1], max_steps=0)
        for ep, s in zip(got, (caught, sc), strict=True):
            ref = encircle.simulate(s, strategy, "straight", seed=0, max_steps=0)
            assert (ep.steps, ep.capture_step, ep.info) == (ref.steps, ref.capture_step, ref.info)
            assert ep.pursuers.tobytes() == ref.pursuers.tobytes()
    ep = simulate_batch([caught], "voronoi", "straight", [0])[0]
    assert ep.capture_step == 0 and ep.steps == 0


def test_a_start_without_egp_is_an_error_or_a_status() -> None:
    outside = encircle.Scenario.paper().with_(evader=[200.0, 0.0])
    with pytest.raises(encircle.NotEncircledError, match="episode 1"):
        simulate_batch([encircle.Scenario.paper(), outside], "egp-tmpc", "straight", [0, 1])
    table = simulate_batch_table(
        [encircle.Scenario.paper(), outside], "egp-tmpc", "straight", [0, 1], max_steps=5
    )
    assert table.status == ["played", "no-egp"]
    assert "egp-tmpc cannot start" in table.message[1]
    rows = list(table.rows())
    assert rows[1]["captured"] is False and rows[1]["min_hull_margin"] is None
    assert rows[0]["steps"] == 5


def test_input_checks_name_the_strategy_and_the_episode() -> None:
    scenarios = [encircle.Scenario.paper(), encircle.Scenario.paper("2")]
    c = EpisodeConstants.of(scenarios)
    idx = np.array([0, 1])
    u = np.zeros((2, 5, 2))
    u[1, 3] = (1.1, 0.1)  # outside the disk of radius 1.1
    with pytest.raises(encircle.ValidationError, match=r"'mine'.*pursuer 3 in episode 1"):
        check_pursuer_inputs(u, idx, c, 5, "mine")
    u[1, 3] = (1.1 * (1 + 1e-12), 0.0)  # outside by rounding only: projected
    out = check_pursuer_inputs(u, idx, c, 5, "mine")
    assert out[1, 3].tolist() == [1.1, 0.0]
    u[0, 0] = np.nan
    with pytest.raises(encircle.ValidationError, match="non-finite"):
        check_pursuer_inputs(u, idx, c, 5, "mine")


def test_rejects_bad_batches() -> None:
    paper = encircle.Scenario.paper()
    four = paper.with_(pursuers=paper.pursuers[:4])
    with pytest.raises(encircle.ValidationError, match="same number of pursuers"):
        simulate_batch([paper, four], "voronoi", "straight", [0, 1])
    with pytest.raises(encircle.ValidationError, match="one entry per scenario"):
        simulate_batch([paper, paper], "voronoi", "straight", [0])
    with pytest.raises(encircle.ValidationError, match=r"seeds\[1\]"):
        simulate_batch([paper, paper], "voronoi", "straight", [0, -1])
    with pytest.raises(encircle.ValidationError, match="max_steps"):
        simulate_batch(paper, "voronoi", "straight", [0], max_steps=-1)
    with pytest.raises(encircle.ValidationError, match="seeds are needed"):
        simulate_batch(paper, "voronoi", "straight", None)
    with pytest.raises(encircle.RegistryError, match="widest-gap"):
        simulate_batch(paper, "voronoi", "no-such-evader", [0])
    with pytest.raises(encircle.RegistryError, match="voronoi"):
        simulate_batch(paper, "no-such-strategy", "straight", [0])
    assert simulate_batch([], "voronoi", "straight", []) == []
    with pytest.raises(encircle.ValidationError, match="unknown option 'bogus'"):
        simulate_batch(paper, "voronoi", "straight", [0], strategy_options={"bogus": 1})
    with pytest.raises(encircle.ValidationError, match=r"unknown option 'headin'.*heading"):
        simulate_batch(paper, "voronoi", "straight", [0], evader_options={"headin": 1.0})


@pytest.mark.parametrize("table", [False, True])
def test_refuses_what_the_single_evader_game_refuses(table: bool) -> None:
    # what simulate() refuses (its Game) is refused by the batch too, naming the scenario
    paper = encircle.Scenario.paper()
    play = simulate_batch_table if table else simulate_batch
    two = paper.with_(evaders=[[0.0, 0.0], [30.0, 1.0]], evader=None)
    slow = paper.with_(evaders=[[0.0, 0.0]], evader=None, evader_speeds=[0.5])
    for bad, match in ((two, "has 2 evaders"), (slow, r"evader_speeds = \[0.5\] differs")):
        with pytest.raises(encircle.ScenarioError, match=match):
            encircle.simulate(bad, "voronoi", "straight", 0)
        with pytest.raises(encircle.ScenarioError, match=r"scenarios\[1\]: .*" + match):
            play([paper, bad], "voronoi", "straight", [0, 1], max_steps=3)
    # an evader speed equal to the bound is the same game
    same = paper.with_(evaders=[[0.0, 0.0]], evader=None, evader_speeds=[1.0])
    got = simulate_batch([same], "voronoi", "straight", [0], max_steps=3)[0]
    want = encircle.simulate(paper, "voronoi", "straight", 0, max_steps=3)
    assert got.pursuers.tobytes() == want.pursuers.tobytes()


@pytest.mark.parametrize("seed", [0, 1])
def test_cells_of_lattice_states_equal_evader_cell(seed: int) -> None:
    # small-integer lattice states with box sizes on the lattice: bisectors through box
    # corners and earlier vertices (vertices on the line, entries and exits at the last
    # vertex, polygons of different lengths in one batch), coincident pursuers and
    # pursuers at the evader's mirror images; the shared edges and owners too
    rng = np.random.default_rng(70 + seed)
    S, N = 400, 5
    E = rng.integers(-2, 3, (S, 2)).astype(float)
    P = rng.integers(-4, 5, (S, N, 2)).astype(float)
    P[::7, 1] = P[::7, 0]  # coincident pursuers
    b = rng.integers(1, 4, S).astype(float)
    b[::5] = 0.5
    cells = evader_cells(E, P, b)
    VX, VY = cells.vertices()
    shared = cells.shared
    for s in range(S):
        ref = evader_cell(E[s], P[s], b[s])
        K = ref.vertices.shape[0]
        assert int(cells.count[s]) == K
        assert np.column_stack([VX[s, :K], VY[s, :K]]).tobytes() == ref.vertices.tobytes()
        start = int(cells.start[s])
        owners = np.roll(cells.owners[s, :K], -start)
        assert owners.tobytes() == ref.owners.tobytes()
        assert np.array_equal(np.isnan(shared[s]), np.isnan(ref.shared_edges))
        ok = ~np.isnan(ref.shared_edges)
        assert shared[s][ok].tobytes() == ref.shared_edges[ok].tobytes()
