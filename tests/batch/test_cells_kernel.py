"""The compiled batched cells (:mod:`encircle._kernels.voronoi`) equal the reference, bit for bit.

Every :class:`~encircle.batch.cells.BatchCells` array computed with the ``numba`` backend
is compared with the ``python`` backend's (the vectorised numpy pass for 32 states or
more, the scalar cell below): shapes, dtypes, counts, the vertices and owners of every
cell and every shared edge, exactly (no tolerance), on tens of thousands of states built
to reach the degenerate branches (merged vertices, coincident and collinear pursuers,
pursuers on the evader, bisectors through box corners and along box sides, evaders far
from the origin). Then whole episodes of the Voronoi strategy, played under both
backends, are compared bit for bit. The hull margins' compiled pass
(:mod:`encircle._kernels.metrics`) is compared with the numpy pass the same way. Last,
the scalar cell (``voronoi_cells._cell_parts_flat``, which ``simulate()``'s Voronoi
strategy and evaders call) computed by the kernel is compared with the Python code, the
pickles of everything it returns, on the same states and at the ends of the floats, and
whole ``simulate()`` episodes under both backends.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

import encircle
from encircle import kernels, voronoi_cells
from encircle.batch import cells, simulate_batch
from encircle.batch.metrics import ORIENT_RTOL, hull_margins
from encircle.experiments.families import FAMILIES, sample_scenario
from encircle.geometry import GEOM_RTOL
from encircle.voronoi_cells import SUBTRACTION_ULPS

pytestmark = pytest.mark.skipif(not kernels.available(), reason="Numba is not installed")

_EPS = float(np.finfo(float).eps)


def _tol(E: np.ndarray, P: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The scalar cell's tolerance of each state."""
    rel = P - E[:, None, :]
    absolute = np.maximum(np.abs(E).max(axis=1), np.abs(P).max(axis=(1, 2)))
    local = np.maximum(np.maximum(1.0, b), np.abs(rel).max(axis=(1, 2)))
    out: np.ndarray = GEOM_RTOL * local + SUBTRACTION_ULPS * _EPS * absolute
    return out


def _random_states(
    rng: np.random.Generator, S: int, N: int, scale: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random states of ``N`` pursuers, a tenth of them in each of nine degenerate families."""
    E = rng.uniform(-1.2, 1.2, (S, 2)) * scale
    P = E[:, None, :] + rng.uniform(-1.0, 1.0, (S, N, 2)) * scale
    b = rng.uniform(0.3, 1.5, S) * scale
    k = S // 10
    P[:k, 1] = P[:k, 0]  # coincident pursuers
    sl = slice(k, 2 * k)
    w = rng.uniform(-0.5, 1.5, (k, 1))
    P[sl, 2] = P[sl, 0] + w * (P[sl, 1] - P[sl, 0])  # collinear (up to rounding)
    P[sl, 3 % N] += rng.uniform(-1e-13, 1e-13, (k, 2)) * scale  # nearly so
    sl = slice(2 * k, 3 * k)
    P[sl] = np.round(P[sl] / (0.25 * scale)) * (0.25 * scale)  # lattice: ties everywhere
    E[sl] = np.round(E[sl] / (0.25 * scale)) * (0.25 * scale)
    b[sl] = 0.5 * scale
    sl = slice(3 * k, 4 * k)
    P[sl, 0] = E[sl]  # a pursuer on the evader
    P[sl, 1] = E[sl] + rng.uniform(-1.0, 1.0, (k, 2)) * 1e-12 * scale  # very close to it
    sl = slice(4 * k, 5 * k)
    P[sl] = E[sl, None] + rng.uniform(-1e-6, 1e-6, (k, N, 2)) * scale  # a tiny cell
    sl = slice(5 * k, 6 * k)
    # pursuers at the evader's mirror images across the box sides and corners: bisectors
    # along box sides and through its corners
    side = rng.integers(0, 8, (k, N))
    ang = side * (math.pi / 4)
    rad = np.where(side % 2 == 0, 2.0, 2.0 * math.sqrt(2.0)) * b[sl, None]
    P[sl, :, 0] = E[sl, 0, None] + rad * np.cos(ang)
    P[sl, :, 1] = E[sl, 1, None] + rad * np.sin(ang)
    sl = slice(6 * k, 7 * k)
    # bisectors within a few tolerances of box corners (the clip's on-the-line cases)
    t = _tol(E[sl], P[sl], b[sl])
    P[sl, 0, 0] = E[sl, 0] + 2.0 * b[sl] + rng.uniform(-3, 3, k) * t
    P[sl, 0, 1] = E[sl, 1] + 2.0 * b[sl] + rng.uniform(-3, 3, k) * t
    sl = slice(8 * k, 9 * k)
    # a box about a tolerance across (its corners within tol of each other: the clip
    # merges vertices everywhere), pursuers a few tolerances away
    b[sl] = rng.uniform(0.2, 3.0, k) * GEOM_RTOL * scale
    P[sl] = E[sl, None] + rng.uniform(-1.0, 1.0, (k, N, 2)) * (20 * GEOM_RTOL * scale)
    sl = slice(7 * k, 8 * k)
    E[sl] += 1e3 * scale  # far from the origin: the subtraction's ulps in the tolerance
    P[sl] += 1e3 * scale
    return E, P, b


def _thin_wedges(
    rng: np.random.Generator, S: int, N: int, scale: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cells with an acute vertex cut 0.5 to 3 tolerances deep: ``_dedupe`` merges there.

    Two bisectors meet at the acute vertex, a third cuts its tip, so the cut's entry and
    exit points are about a tolerance apart (as ``tests/batch/test_fast_paths.py``).
    """
    Es, Ps, bs = [], [], []
    for _ in range(S):
        b = 10.0 * scale
        beta = math.radians(rng.uniform(70.0, 89.0))
        Vx = scale / math.cos(beta)
        E = rng.uniform(-5, 5, 2) * scale
        absolute = float(np.abs(E).max()) + 2 * Vx
        tol = GEOM_RTOL * max(1.0, b, 2 * Vx) + SUBTRACTION_ULPS * _EPS * absolute
        h = tol * rng.uniform(0.5, 3.0)
        lines = [(beta, scale), (-beta, scale), (0.0, Vx - h)]
        while len(lines) < N:
            lines.append((rng.uniform(0, 2 * math.pi), rng.uniform(4.0, 9.0) * scale))
        order = rng.permutation(N)
        rot = rng.uniform(0, 2 * math.pi) if rng.random() < 0.5 else 0.0
        P = np.array([[2 * c * math.cos(a + rot), 2 * c * math.sin(a + rot)] for a, c in lines])
        Es.append(E)
        Ps.append(P[order] + E)
        bs.append(b)
    return np.array(Es), np.array(Ps), np.array(bs)


def _both(E: np.ndarray, P: np.ndarray, b: np.ndarray) -> tuple[cells.BatchCells, ...]:
    with kernels.use("python"):
        ref = cells._evader_cells(E, P, b)
    with kernels.use("numba"):
        got = cells._evader_cells(E, P, b)
    return ref, got


def assert_same_cells(ref: cells.BatchCells, got: cells.BatchCells) -> None:
    """Every array of the two, bit for bit (the vertices and owners up to the counts)."""
    for name in ("X", "Y", "owners", "count", "shared"):
        a, g = getattr(ref, name), getattr(got, name)
        assert a.shape == g.shape, name
        assert a.dtype == g.dtype, name
    assert np.array_equal(ref.count, got.count)
    # the shared edges: NaN exactly where the reference has NaN, every bit elsewhere
    assert ref.shared.tobytes() == got.shared.tobytes()
    valid = np.arange(ref.X.shape[1])[None, :] < ref.count[:, None]
    for name in ("X", "Y", "owners"):
        a, g = getattr(ref, name), getattr(got, name)
        assert a[valid].tobytes() == g[valid].tobytes(), name  # also the sign of zero
    if ref.count.size:  # (the canonical start of no cells is an argmin of nothing)
        assert np.array_equal(ref.start, got.start)
    assert np.array_equal(ref.clipped, got.clipped)
    assert np.array_equal(ref.neighbours, got.neighbours)


@pytest.mark.parametrize("N", [3, 4, 5, 6, 8])
@pytest.mark.parametrize("scale", [1.0, 1e3])
def test_kernel_cells_equal_the_reference(N: int, scale: float) -> None:
    rng = np.random.default_rng(7 * N + int(scale))
    E, P, b = _random_states(rng, 3000, N, scale)
    ref, got = _both(E, P, b)
    assert_same_cells(ref, got)
    # and the scalar path's (fewer than SCALAR_BELOW states), state by state in slices
    for lo in range(0, 3000, 600):
        sl = slice(lo, lo + cells.SCALAR_BELOW - 1)
        assert_same_cells(*_both(E[sl], P[sl], b[sl]))


@pytest.mark.parametrize("N", [3, 5, 8])
@pytest.mark.parametrize("scale", [1.0, 1e3])
def test_kernel_cells_with_merged_vertices_equal_the_reference(N: int, scale: float) -> None:
    rng = np.random.default_rng(100 + N)
    E, P, b = _thin_wedges(rng, 400, N, scale)
    ref, got = _both(E, P, b)
    assert_same_cells(ref, got)
    # and the scalar path's, on a few of them
    assert_same_cells(*_both(E[:20], P[:20], b[:20]))


def test_kernel_cells_of_evaders_at_the_box_edge_equal_the_reference() -> None:
    # pursuers so far that the box cuts every cell, or just about: bisectors within a
    # few tolerances of the box's sides
    rng = np.random.default_rng(5)
    S, N = 2000, 5
    E = rng.uniform(-10, 10, (S, 2))
    b = np.full(S, 150.0)
    ang = rng.uniform(0, 2 * math.pi, (S, N))
    t = _tol(E, E[:, None, :] + 300.0, b)
    rad = 300.0 + rng.integers(-3, 4, (S, N)) * t[:, None]
    axis = rng.random((S, N)) < 0.5
    ang = np.where(axis, np.round(ang / (math.pi / 2)) * (math.pi / 2), ang)
    P = E[:, None, :] + np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=-1)
    assert_same_cells(*_both(E, P, b))


@pytest.mark.parametrize("N", [3, 5, 12])
def test_kernel_cells_do_not_depend_on_the_buffers(N: int) -> None:
    """Started with buffers too small for any cell, the pass restarts with larger ones.

    ``_cells_in`` reports an overflow instead of growing its buffers; the cells of the
    pass that fits are the same bits whatever sizes it started from, and the same as the
    reference's.
    """
    vor = kernels.load("voronoi")
    rng = np.random.default_rng(40 + N)
    E, P, b = _random_states(rng, 600, N, 1.0)
    args = (GEOM_RTOL, SUBTRACTION_ULPS * _EPS, voronoi_cells.ON_EVADER_TOLS, False)
    ok, need, K, *_ = vor._cells_in(E, P, b, *args, 4, 3)
    assert not ok and need > 4  # the first clip of a box (4 vertices) needs 8 slots
    want = vor.evader_cells(E, P, b, *args)
    for cap, W in ((8, 4), (2 * (4 + N) + 2, 4 + N + 1), (4096, 64)):
        while True:
            ok, need, K, AX, AY, AO, count, shared, AC = vor._cells_in(E, P, b, *args, cap, W)
            if ok:
                break
            cap, W = max(need, 2 * cap), max(K, 2 * W)
        got = (AX[:, :K], AY[:, :K], AO[:, :K], count, shared, AC[:, :K])
        for a, g in zip(want, got, strict=True):
            assert a.tobytes() == np.ascontiguousarray(g).tobytes()
    ref, cells_got = _both(E, P, b)
    assert_same_cells(ref, cells_got)


def test_kernel_cells_of_no_states_and_of_one() -> None:
    rng = np.random.default_rng(3)
    E, P, b = _random_states(rng, 10, 4, 1.0)
    for sl in (slice(0, 0), slice(0, 1)):
        assert_same_cells(*_both(E[sl], P[sl], b[sl]))


def test_evader_cells_dispatches_to_the_kernel() -> None:
    rng = np.random.default_rng(4)
    E, P, b = _random_states(rng, 50, 5, 1.0)
    with kernels.use("numba"):
        got = cells.evader_cells(E, P, b)
        assert got.X.flags.c_contiguous and not got.X.flags.writeable
        again = cells.evader_cells(E, P, b)  # the cached cells of the same state
        assert again is got
    with kernels.use("python"):
        ref = cells.evader_cells(E.copy(), P.copy(), b.copy())
    assert_same_cells(ref, got)


def _family_starts(count: int, seed: int = 2021) -> list[encircle.Scenario]:
    """``benchmarks/bench_batch.py:family_starts``: the families in turn, one generator."""
    rng = np.random.default_rng(seed)
    return [sample_scenario(FAMILIES[k % len(FAMILIES)], rng, n_pursuers=5) for k in range(count)]


@pytest.mark.parametrize("evader", ["straight", "voronoi-centroid", "voronoi-vertex", "random"])
def test_voronoi_episodes_do_not_depend_on_the_backend(evader: str) -> None:
    starts = [sc.with_(max_steps=60) for sc in _family_starts(20)]
    seeds = list(range(len(starts)))
    with kernels.use("python"):
        ref = simulate_batch(starts, "voronoi", evader, seeds)
    with kernels.use("numba"):
        got = simulate_batch(starts, "voronoi", evader, seeds)
    for a, g in zip(ref, got, strict=True):
        assert a.capture_step == g.capture_step
        for name in ("pursuers", "evader", "pursuer_inputs", "evader_inputs", "hull_margin"):
            x, y = getattr(a, name), getattr(g, name)
            assert x.shape == y.shape, name
            assert x.tobytes() == y.tobytes(), name


def _margin_states(
    rng: np.random.Generator, S: int, n: int, scale: float
) -> tuple[np.ndarray, np.ndarray]:
    """Random hulls and evaders inside, outside, on an edge, at a vertex; regular polygons."""
    P = rng.uniform(-1.0, 1.0, (S, n, 2)) * scale
    E = rng.uniform(-1.5, 1.5, (S, 2)) * scale
    k = S // 8
    ang = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)[None, :] + rng.uniform(0, 1, (k, 1))
    P[:k] = scale * np.stack([np.cos(ang), np.sin(ang)], axis=2)  # ties of distances
    P[k : 2 * k] += rng.normal(size=(k, n, 2)) * 1e-13 * scale  # nearly a regular polygon
    P[k : 2 * k] = P[:k] + rng.normal(size=(k, n, 2)) * 1e-11 * scale
    E[2 * k : 3 * k] = 0.5 * (P[2 * k : 3 * k, 0] + P[2 * k : 3 * k, 1])  # on an edge
    E[3 * k : 4 * k] = P[3 * k : 4 * k, 0]  # at a vertex
    P[4 * k : 5 * k, 2] = 0.5 * (P[4 * k : 5 * k, 0] + P[4 * k : 5 * k, 1])  # collinear
    P[5 * k : 6 * k, 1] = P[5 * k : 6 * k, 0]  # coincident
    E[6 * k : 7 * k] *= 1e-14  # near the centre
    return P, E


@pytest.mark.parametrize("n", [3, 4, 5, 8, 12])
@pytest.mark.parametrize("scale", [1.0, 1e3, 1e140])
def test_kernel_hull_margins_equal_the_reference(n: int, scale: float) -> None:
    rng = np.random.default_rng(31 * n + int(math.log10(scale) + 20))
    P, E = _margin_states(rng, 480, n, scale)
    # the many-states pass (more than EXACT_ALL_STATES) and the few-states one; the
    # per-state values on the few
    for sl, per_states in ((slice(None), (False,)), (slice(0, 120), (False, True))):
        with np.errstate(over="ignore", invalid="ignore"):
            for per_state in per_states:
                with kernels.use("python"):
                    want = hull_margins(P[sl], E[sl], per_state=per_state)
                with kernels.use("numba"):
                    got = hull_margins(P[sl], E[sl], per_state=per_state)
                assert got.tobytes() == want.tobytes()


@pytest.mark.parametrize("n", [3, 4, 5, 8, 12])
def test_the_hull_pass_finds_the_edges_of_every_pair(n: int) -> None:
    """The pass's hull edges (one scan per pursuer) are those of testing every pair.

    Brute force in Python: the edge ``i -> j`` when every other ``k`` is left of it by the
    sign of the sorted triple's cross product (the pass's own products), flipped for an
    odd permutation; ``on[i]`` if ``i`` has one, ``succ[i]`` the sum of their ``j``
    (clipped at ``n - 1``), for every state the pass calls safe.
    """
    rng = np.random.default_rng(90 + n)
    P, E = _margin_states(rng, 400, n, 1.0)
    P, E = np.ascontiguousarray(P), np.ascontiguousarray(E)
    out = np.empty(len(E))
    safe, _, on, succ = kernels.load("metrics").hull_pass(P, E, ORIENT_RTOL, out)
    assert safe.sum() > 50
    for s in np.flatnonzero(safe).tolist():
        x, y = P[s, :, 0].tolist(), P[s, :, 1].tolist()
        for i in range(n):
            js = [
                j
                for j in range(n)
                if j != i and all(_left(x, y, i, j, k) for k in range(n) if k not in (i, j))
            ]
            assert bool(on[i, s]) == bool(js)
            if js:
                assert int(succ[i, s]) == min(sum(js), n - 1)


def _left(x: list[float], y: list[float], i: int, j: int, k: int) -> bool:
    """Whether ``k`` is left of ``i -> j``: the sorted triple's cross product, parity-flipped."""
    a, b, c = sorted((i, j, k))
    odd = sum(1 for u, v in ((i, j), (i, k), (j, k)) if u > v) % 2 == 1
    cross = (x[b] - x[a]) * (y[c] - y[a]) - (y[b] - y[a]) * (x[c] - x[a])
    return (cross > 0.0) != odd


# -- the scalar cell (simulate()'s Voronoi strategy and evaders) with the kernel ---------
def _scalar_both(e: np.ndarray, P: np.ndarray, b: float) -> tuple[bytes, bytes]:
    """Pickles of ``_cell_parts_flat`` and the cell's arrays under each backend."""
    out = []
    for name in ("python", "numba"):
        with kernels.use(name):
            parts, flat = voronoi_cells._cell_parts_flat(e, P, b)
            try:
                cell = voronoi_cells.evader_cell(e, P, b)
            except encircle.ValidationError as exc:  # NaN vertices: no canonical start
                arrays: object = str(exc)
            else:
                names = ("evader", "vertices", "owners", "shared_edges", "box_half_size")
                arrays = [np.asarray(getattr(cell, a)).tobytes() for a in names]
        out.append(pickle.dumps((parts[1:], flat, arrays)))
    return out[0], out[1]


@pytest.mark.parametrize("N", [1, 2, 3, 5, 8])
@pytest.mark.parametrize("scale", [1.0, 1e3, 1e140])
def test_the_scalar_cell_by_the_kernel_equals_the_reference(N: int, scale: float) -> None:
    rng = np.random.default_rng(N * 131 + int(math.log10(scale)))
    E, P, b = _random_states(rng, 600, max(N, 4), scale)
    P = P[:, :N]
    if N >= 3:
        E2, P2, b2 = _thin_wedges(rng, 60, N, scale)
        E, P, b = np.concatenate([E, E2]), np.concatenate([P, P2]), np.concatenate([b, b2])
    for r in range(E.shape[0]):
        ref, got = _scalar_both(E[r], P[r], float(b[r]))
        assert ref == got, r


@pytest.mark.parametrize(
    ("e", "P"),
    [
        # beyond the shortcut's finite picture: the kernel's clip, then (non-finite
        # vertices) the reference itself
        ([1e300, -1e300], [[-1e300, 1e300], [1e300, 1e300], [1.7e308, -1e300]]),
        ([1.7e308, 0.0], [[-1.7e308, 0.0], [0.0, 1.7e308], [0.0, -1.7e308]]),
        ([0.0, 0.0], [[1e-300, 0.0], [-1e-300, 5e-324], [0.0, -1e-300]]),
        ([-0.0, 0.0], [[-0.0, -0.0], [0.0, 0.0], [1.0, 0.0]]),
    ],
)
def test_the_scalar_cell_at_the_ends_of_the_floats(e: list[float], P: list[list[float]]) -> None:
    for b in (1.0, 150.0, 1e300, 1e308):
        for ea, Pa in ((np.array(e), np.array(P)), (e, P)):  # arrays, and validated lists
            ref, got = _scalar_both(ea, Pa, b)  # type: ignore[arg-type]
            assert ref == got


def test_a_non_finite_vertex_leaves_the_cell_to_the_reference() -> None:
    # the box's crossing points overflow (x1 - x0 = 2e308): NaN vertices, and the third
    # pursuer's shared edge is NaN, not absent; the kernel's NaN cannot tell the two apart
    e, P = [1e300, -1e300], [[-1e300, 1e300], [1e300, 1e300], [1.7e308, -1e300]]
    with kernels.use("numba"):
        assert voronoi_cells._kernel_parts(np.array(e), *e, 1e308, np.ravel(P).tolist()) is None
        parts = voronoi_cells._cell_parts_flat(np.array(e), np.array(P), 1e308)[0]
    shared = parts[6]
    assert shared[0] is None and shared[2] is not None and all(map(math.isnan, shared[2]))


def test_the_scalar_cell_rejects_bad_input_under_both_backends() -> None:
    for name in ("python", "numba"):
        with kernels.use(name):
            with pytest.raises(encircle.ValidationError, match="pursuers"):
                voronoi_cells.evader_cell(np.zeros(2), [[1.0, math.nan], [0.0, 1.0]])
            with pytest.raises(encircle.ValidationError, match="box_half_size"):
                voronoi_cells.evader_cell(np.zeros(2), [[1.0, 0.0], [0.0, 1.0]], -1.0)


_SCALAR_EVADERS = ["straight", "widest-gap", "voronoi-centroid", "voronoi-vertex", "random"]


@pytest.mark.parametrize("evader", _SCALAR_EVADERS)
def test_simulate_with_the_kernel_cells_equals_the_reference(evader: str) -> None:
    starts = [encircle.Scenario.paper("inf"), encircle.Scenario.paper("2")]
    starts += [sc.with_(max_steps=80) for sc in _family_starts(6, seed=7)]
    for k, sc in enumerate(starts):
        for strategy in ("voronoi", "egp-tmpc") if evader.startswith("voronoi") else ("voronoi",):
            with kernels.use("python"):
                ref = encircle.simulate(sc, strategy, evader, seed=k)
            with kernels.use("numba"):
                got = encircle.simulate(sc, strategy, evader, seed=k)
            assert ref.capture_step == got.capture_step
            assert ref.info == got.info
            for name in ("pursuers", "evader", "pursuer_inputs", "evader_inputs", "hull_margin"):
                assert getattr(ref, name).tobytes() == getattr(got, name).tobytes(), name


def test_a_scalar_cell_numba_cannot_compile_falls_back_with_the_same_cell(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from numba.core.errors import TypingError

    e, P = np.array([0.5, -0.25]), np.array([[3.0, 0.0], [-2.0, 2.0], [-1.0, -3.0]])
    with kernels.use("python"):
        want = pickle.dumps(voronoi_cells._cell_parts_flat(e, P, 150.0)[0][1:])
    before = kernels.choice()

    def fail(*args: object) -> object:
        raise TypingError("a newer Numba cannot type this kernel")

    monkeypatch.setattr(kernels.load("voronoi"), "cell_parts", fail)
    monkeypatch.setattr(kernels, "_AVAILABLE", kernels._AVAILABLE)
    monkeypatch.setattr(kernels, "_UNAVAILABLE_WHY", kernels._UNAVAILABLE_WHY)
    try:
        kernels.set_backend("numba")
        with pytest.warns(UserWarning, match="newer Numba"):
            got = pickle.dumps(voronoi_cells._cell_parts_flat(e, P, 150.0)[0][1:])
        assert got == want
        assert not kernels.enabled()  # off for the rest of the process
    finally:
        monkeypatch.undo()
        kernels.set_backend(before)  # type: ignore[arg-type]
    assert kernels.available()
