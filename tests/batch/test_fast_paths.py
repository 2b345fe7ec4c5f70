"""The batched engine's fast paths (issue 14) against what they stand for, bit for bit.

* the cell's helpers (:mod:`encircle.batch.cells`): the successor rotation, the dedupe
  test and the shared-edge extremes, against the plain gathers and masked ``argmin`` /
  ``argmax`` they replace, on random masks with several edges per pursuer; and whole
  cells on thin wedges cut just past the tolerance, where the scalar clip's ``_dedupe``
  merges vertices (the rare rows replayed by the scalar replica);
* the transposed hull margins (:mod:`encircle.batch.metrics`) on the same states;
* the engine's generators (:func:`encircle.batch.engine._episode_generators`) against
  ``SeedSequence(seed).spawn(3)`` as :func:`encircle.simulate` draws them, and whole
  batches whose policies declare they draw nothing (``uses_rng = False``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import encircle
from encircle import kernels
from encircle.batch import cells, simulate_batch
from encircle.batch._common import EpisodeConstants
from encircle.batch.cells import evader_cells
from encircle.batch.engine import _UNUSED_RNG, _episode_generators
from encircle.batch.evaders import make_batch_evader
from encircle.batch.metrics import hull_margins
from encircle.batch.strategies import make_batch_strategy
from encircle.geometry import GEOM_RTOL, hull_margin
from encircle.geometry import hull_margins as geometry_hull_margins
from encircle.voronoi_cells import SUBTRACTION_ULPS, _dedupe, evader_cell


def _thin_wedges(count: int, seed: int = 3, N: int = 5) -> tuple[np.ndarray, ...]:
    """States whose cell has an acute vertex (20 to 40 degrees) cut 0.9 to 3 tolerances deep.

    Two bisectors meet at the acute vertex, a third cuts its tip: the cut's entry and exit
    points are closer than the tolerance, so the scalar ``_dedupe`` merges them.
    """
    rng = np.random.default_rng(seed)
    Es, Ps, bs = [], [], []
    for _ in range(count):
        b = 10.0
        beta = math.radians(rng.uniform(70.0, 80.0))
        Vx = 1.0 / math.cos(beta)
        E = rng.uniform(-5, 5, 2)
        absolute = float(np.abs(E).max()) + 2 * Vx
        tol = (
            GEOM_RTOL * max(1.0, b, 2 * Vx)
            + SUBTRACTION_ULPS * float(np.finfo(float).eps) * absolute
        )
        h = tol * rng.uniform(0.9, 3.0)
        lines = [(beta, 1.0), (-beta, 1.0), (0.0, Vx - h)]
        while len(lines) < N:
            lines.append((rng.uniform(0, 2 * math.pi), rng.uniform(4.0, 9.0)))
        order = rng.permutation(N)
        rot = rng.uniform(0, 2 * math.pi) if rng.random() < 0.5 else 0.0
        P = np.array([[2 * c * math.cos(a + rot), 2 * c * math.sin(a + rot)] for a, c in lines])
        Es.append(E)
        Ps.append(P[order] + E)
        bs.append(b)
    return np.array(Es), np.array(Ps), np.array(bs)


def test_successor_is_the_gather_of_the_next_vertex() -> None:
    rng = np.random.default_rng(0)
    n, K = 300, 9
    cnt = rng.integers(1, K + 1, n).astype(np.intp)
    a = rng.normal(size=(n, K))
    kk = np.arange(K)[None, :]
    nxt = np.where(kk + 1 < cnt[:, None], kk + 1, 0)
    valid = kk < cnt[:, None]
    got = cells._successor(a, cnt)
    assert got[valid].tobytes() == cells._row_gather(a, nxt)[valid].tobytes()
    b = rng.normal(size=(n, 4, K)) > 0
    got3 = cells._successor(b, cnt)
    for i in range(4):
        want = cells._row_gather(b[:, i, :], nxt)
        assert np.array_equal(got3[:, i, :][valid], want[valid])


def test_dedupe_flat_finds_the_rows_dedupe_changes() -> None:
    rng = np.random.default_rng(1)
    n, L = 2000, 7
    tol = np.where(rng.random(n) < 0.5, 1e-6, 4e-7)  # the screen uses the largest
    X = rng.uniform(-1, 1, (n, L))
    Y = rng.uniform(-1, 1, (n, L))
    cnt = rng.integers(3, L + 1, n).astype(np.intp)
    # consecutive or wrap-around vertices within (and just past) the tolerance
    near = rng.integers(0, n, 600)
    j = rng.integers(1, L, 600)
    d = rng.uniform(0.5, 1.5, 600) * 1e-6 / math.sqrt(2.0)
    X[near, j] = X[near, j - 1] + d
    Y[near, j] = Y[near, j - 1] + d
    wrap = rng.integers(0, n, 300)
    last = cnt[wrap] - 1
    X[wrap, last] = X[wrap, 0] - rng.uniform(0.5, 1.5, 300) * 1e-6
    Y[wrap, last] = Y[wrap, 0]
    # a row's first vertex next to the previous row's last: adjacent once stored flat,
    # but no pair of either polygon
    seam = rng.integers(1, n, 200)
    X[seam, 0] = X[seam - 1, cnt[seam - 1] - 1] + 1e-8
    Y[seam, 0] = Y[seam - 1, cnt[seam - 1] - 1]
    # the rows stored one after the other, with some empty rows between them
    keep = np.arange(L)[None, :] < cnt[:, None]
    cnt_flat = cnt.copy()
    empty = rng.random(n) < 0.05
    cnt_flat[empty] = 0
    keep &= ~empty[:, None]
    first = np.cumsum(cnt_flat) - cnt_flat
    got = cells._dedupe_flat(X[keep], Y[keep], first, cnt_flat, tol)
    assert not got[empty].any()
    cnt = cnt_flat
    for r in range(n):
        poly = [(float(X[r, k]), float(Y[r, k]), 0) for k in range(int(cnt[r]))]
        changed = _dedupe(poly, float(tol[r])) != poly
        assert bool(got[r]) == changed, r
    assert got.any() and not got.all()


def test_edge_ends_are_the_masked_extremes() -> None:
    rng = np.random.default_rng(2)
    n, N, K = 400, 5, 8
    X, Y = rng.normal(size=(n, K)), rng.normal(size=(n, K))
    X[:50] = np.round(X[:50])  # ties between ends
    Y[:50] = np.round(Y[:50])
    cnt = rng.integers(3, K + 1, n).astype(np.intp)
    Xn, Yn = cells._successor(X, cnt), cells._successor(Y, cnt)
    ang = rng.uniform(0, 2 * math.pi, (n, N))
    ax, ay = np.cos(ang), np.sin(ang)
    valid = np.arange(K)[None, :] < cnt[:, None]
    edges = np.zeros((n, N, K), dtype=bool)
    for r in range(n):
        for i in range(N):
            m = int(rng.choice([0, 1, 1, 1, 2, 3]))  # several edges in some states
            ks = rng.choice(int(cnt[r]), size=min(m, int(cnt[r])), replace=False)
            edges[r, i, ks] = True
    edges &= valid[:, None, :]
    ecount = cells._count_last(edges)
    assert np.array_equal(ecount, edges.sum(axis=2))
    lo, hi = cells._edge_ends(X, Y, Xn, Yn, cnt, ax, ay, edges, ecount)
    # the reference: the ends of all edges (starts, then ends), masked, first extreme
    ex2, ey2 = np.concatenate([X, Xn], axis=1), np.concatenate([Y, Yn], axis=1)
    along = ay[:, :, None] * -ex2[:, None, :] + ax[:, :, None] * ey2[:, None, :]
    mask = np.concatenate([edges, edges], axis=2)
    want_lo = np.argmin(np.where(mask, along, np.inf), axis=2)
    want_hi = np.argmax(np.where(mask, along, -np.inf), axis=2)
    some = ecount > 0
    assert np.array_equal(lo[some], want_lo[some])
    assert np.array_equal(hi[some], want_hi[some])
    assert (ecount > 1).any()


@pytest.fixture
def reference_backend() -> object:
    """The numpy paths these tests look inside (the kernels have their own tests)."""
    with kernels.use("python"):
        yield


@pytest.mark.usefixtures("reference_backend")
def test_cells_with_merged_vertices_equal_evader_cell(monkeypatch: pytest.MonkeyPatch) -> None:
    E, P, b = _thin_wedges(400)
    replayed = []
    clip_row = cells._clip_row

    def counted(*args: object) -> object:
        replayed.append(1)
        return clip_row(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(cells, "_clip_row", counted)
    got = evader_cells(E, P, b)
    assert replayed  # the rare rows were met
    VX, VY = got.vertices()
    mids, nb, cen, far = got.midpoints, got.neighbours, got.centroids(), got.farthest_vertices()
    for s in range(E.shape[0]):
        ref = evader_cell(E[s], P[s], b[s])
        K = ref.vertices.shape[0]
        assert int(got.count[s]) == K
        assert np.column_stack([VX[s, :K], VY[s, :K]]).tobytes() == ref.vertices.tobytes()
        assert np.array_equal(nb[s], ref.neighbours)
        assert mids[s].tobytes() == ref.midpoints.tobytes()
        assert cen[s].tobytes() == ref.centroid.tobytes()
        assert far[s].tobytes() == ref.farthest_vertex().tobytes()


@pytest.mark.parametrize("share", [0.0, 2.0])
def test_cells_equal_evader_cell_whether_uncut_states_are_gathered_or_not(
    monkeypatch: pytest.MonkeyPatch, share: float
) -> None:
    # share 0: every state goes through every clip, cut or not; share 2: only the cut
    # ones (gathered); boxes of several sizes so that some lines cut few states
    monkeypatch.setattr(cells, "_GATHER_SHARE", share)
    E, P, b = _thin_wedges(100)
    rng = np.random.default_rng(21)
    P2 = rng.uniform(-100, 100, (200, 5, 2))
    E2 = rng.uniform(-120, 120, (200, 2))
    b2 = rng.choice([0.5, 5.0, 40.0, 150.0], 200)
    E, P, b = np.concatenate([E, E2]), np.concatenate([P, P2]), np.concatenate([b, b2])
    got = evader_cells(E, P, b)
    VX, VY = got.vertices()
    mids, owners = got.midpoints, got.owners
    for s in range(E.shape[0]):
        ref = evader_cell(E[s], P[s], b[s])
        K = ref.vertices.shape[0]
        assert int(got.count[s]) == K
        assert np.column_stack([VX[s, :K], VY[s, :K]]).tobytes() == ref.vertices.tobytes()
        start = int(got.start[s])
        assert np.array_equal(np.roll(owners[s, :K], -start), ref.owners)
        assert mids[s].tobytes() == ref.midpoints.tobytes()


@pytest.mark.usefixtures("reference_backend")
def test_few_states_take_the_scalar_cells_with_the_same_fields(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # below SCALAR_BELOW states the cells come from the scalar code; what they store (the
    # evader-centred vertices in clipping order, owners, counts, shared edges) and what
    # the strategy and the evaders read from them must be the vectorised pass's, bit for
    # bit, on wedges whose vertices merge and on coincident, collinear, lattice states
    E1, P1, b1 = _thin_wedges(120)
    rng = np.random.default_rng(12)
    P2 = rng.uniform(-100, 100, (120, 5, 2))
    E2 = rng.uniform(-120, 120, (120, 2))
    P2[:15, 1] = P2[:15, 0]  # coincident pursuers
    P2[15:30] = np.round(P2[15:30] / 25) * 25  # lattice
    E2[15:30] = np.round(E2[15:30] / 25) * 25
    P2[30:45, 0] = E2[30:45]  # a pursuer on the evader
    b2 = np.where(rng.random(120) < 0.3, rng.uniform(0.5, 20.0, 120), 150.0)
    E, P, b = np.concatenate([E1, E2]), np.concatenate([P1, P2]), np.concatenate([b1, b2])
    assert E.shape[0] >= cells.SCALAR_BELOW
    whole = evader_cells(E, P, b)  # vectorised
    calls = []
    parts = cells._cell_parts

    def counted(*args: object) -> object:
        calls.append(1)
        return parts(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(cells, "_cell_parts", counted)
    step = cells.SCALAR_BELOW - 1
    for lo in range(0, E.shape[0], step):
        sl = slice(lo, lo + step)
        few = evader_cells(E[sl], P[sl], b[sl])
        cnt = whole.count[sl]
        assert np.array_equal(few.count, cnt)
        for r in range(cnt.size):
            c = int(cnt[r])
            w = lo + r
            assert few.X[r, :c].tobytes() == whole.X[w, :c].tobytes()
            assert few.Y[r, :c].tobytes() == whole.Y[w, :c].tobytes()
            assert np.array_equal(few.owners[r, :c], whole.owners[w, :c])
        assert few.shared.tobytes() == whole.shared[sl].tobytes()
        assert np.array_equal(few.start, whole.start[sl])
        assert np.array_equal(few.clipped, whole.clipped[sl])
        assert few.centroids().tobytes() == whole.centroids()[sl].tobytes()
        assert few.farthest_vertices().tobytes() == whole.farthest_vertices()[sl].tobytes()
    assert len(calls) == E.shape[0]


def test_margins_of_wedges_and_lattices_equal_geometry() -> None:
    E, P, _ = _thin_wedges(300)
    rng = np.random.default_rng(4)
    E2 = rng.integers(-2, 3, (300, 2)).astype(float)
    P2 = rng.integers(-2, 3, (300, 5, 2)).astype(float)
    P, E = np.concatenate([P, P2]), np.concatenate([E, E2])
    want = np.array([hull_margin(P[s], E[s]) for s in range(P.shape[0])])
    assert hull_margins(P, E, per_state=True).tobytes() == want.tobytes()
    assert hull_margins(P, E).tobytes() == geometry_hull_margins(P, E).tobytes()


@pytest.mark.parametrize("flags", [(True, True, True), (True, False, True), (False, True, False)])
def test_episode_generators_are_simulates_streams(flags: tuple[bool, bool, bool]) -> None:
    for seed in (0, 1, 7, 2**40 + 3):
        want = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3)]
        got = _episode_generators(seed, *flags)
        for g, w, used in zip(got, want, flags, strict=True):
            if used:
                assert g.random(8).tobytes() == w.random(8).tobytes()
            else:
                assert g is _UNUSED_RNG


def test_policies_that_draw_nothing_say_so() -> None:
    c = EpisodeConstants.of([encircle.Scenario.paper()])
    assert not make_batch_strategy("voronoi", c).uses_rng
    assert not make_batch_strategy("direct-charge", c).uses_rng
    assert make_batch_strategy("egp-tmpc", c).uses_rng
    for name in ("straight", "widest-gap", "flee-nearest", "voronoi-vertex"):
        assert not make_batch_evader(name, c).uses_rng
    assert make_batch_evader("random", c).uses_rng


def test_straight_inputs_shared_by_input_set_equal_simulate() -> None:
    paper = encircle.Scenario.paper()
    scenarios = [paper, paper.with_(norm="2"), paper.with_(evader_speed=0.5), paper]
    seeds = [0, 1, 2, 3]
    for strategy in ("voronoi", "direct-charge"):
        got = simulate_batch(scenarios, strategy, "straight", seeds, max_steps=12)
        for ep, sc, seed in zip(got, scenarios, seeds, strict=True):
            ref = encircle.simulate(sc, strategy, "straight", seed=seed, max_steps=12)
            assert ep.pursuers.tobytes() == ref.pursuers.tobytes()
            assert ep.evader_inputs.tobytes() == ref.evader_inputs.tobytes()
            assert ep.info == ref.info


@pytest.mark.parametrize("evader", ["straight", "max-min", "widest-gap", "random"])
@pytest.mark.parametrize("strategy", ["voronoi", "direct-charge"])
def test_plain_resets_equal_simulate(strategy: str, evader: str) -> None:
    """The engine's plain resets (one call for all episodes, grouped by evader set) and
    the per-episode path for noisy episodes and evaders that draw: each equals simulate()."""
    paper = encircle.Scenario.paper()
    scenarios = [
        paper,
        paper.with_(evader_speed=0.5),
        paper.with_(norm="2"),
        paper.with_(evader_speed=0.5),
        paper.with_(position_noise=0.02, input_noise=0.02),
        paper.with_(norm="2", evader_speed=0.5),
    ]
    seeds = [0, 1, 2, 3, 4, 5]
    c = EpisodeConstants.of(scenarios)
    assert make_batch_strategy(strategy, c).plain_reset
    got = simulate_batch(scenarios, strategy, evader, seeds, max_steps=12)
    for ep, sc, seed in zip(got, scenarios, seeds, strict=True):
        ref = encircle.simulate(sc, strategy, evader, seed=seed, max_steps=12)
        for name in ("pursuers", "evader", "pursuer_inputs", "evader_inputs", "hull_margin"):
            assert getattr(ep, name).tobytes() == getattr(ref, name).tobytes(), name
        assert ep.capture_step == ref.capture_step
        assert ep.info == ref.info


def test_table_outcomes_equal_the_episodes() -> None:
    from encircle.batch import engine
    from encircle.experiments.families import FAMILIES, sample_scenario

    rng = np.random.default_rng(21)
    starts = [sample_scenario(FAMILIES[k % 4], rng, n_pursuers=5) for k in range(12)]
    seeds = list(range(12))
    for strategy, evader in (("voronoi", "straight"), ("direct-charge", "widest-gap")):
        table = engine.simulate_batch_table(starts, strategy, evader, seeds, max_steps=40)
        refs = [
            encircle.simulate(sc, strategy, evader, seed=s, max_steps=40)
            for sc, s in zip(starts, seeds, strict=True)
        ]
        assert (
            table.min_hull_margin.tobytes()
            == np.array([ep.min_hull_margin for ep in refs]).tobytes()
        )
        assert table.first_violation.tolist() == [
            -1 if ep.first_violation is None else ep.first_violation for ep in refs
        ]
        assert table.encirclement_kept.tolist() == [ep.encirclement_kept for ep in refs]
        assert table.capture_step.tolist() == [
            -1 if ep.capture_step is None else ep.capture_step for ep in refs
        ]
    assert not table.encirclement_kept.all()  # violations were folded too
