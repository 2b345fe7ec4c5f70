"""The compiled capture-time bound (``encircle._kernels.capture``) gives the reference's bits.

Each kernel is compared with the reference function it ports on random inputs, then the
whole :func:`~encircle.capture_bound.capture_time_bound_at` under the ``python`` and
``numba`` backends on thousands of random states (every field of the result, arrays bit
for bit), then whole dominance-evader episodes. No tolerances.
"""

from __future__ import annotations

import numpy as np
import pytest

import encircle
from encircle import capture_bound as cb
from encircle import kernels
from encircle.scenario import Limits
from encircle.sets import InputSet

pytestmark = pytest.mark.skipif(not kernels.available(), reason="Numba is not installed")

NORMS = ("inf", "2")


@pytest.fixture(scope="module")
def kc():
    return kernels.load("capture")


def _bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a, dtype=np.float64).tobytes()


def _same_float(a: float, b: float) -> bool:
    return np.float64(a).tobytes() == np.float64(b).tobytes()


def _assert_same(a: cb.CaptureTimeBound, b: cb.CaptureTimeBound) -> None:
    assert a.steps == b.steps and type(a.steps) is type(b.steps) is int
    assert np.array_equal(a.direction, b.direction) and _bits(a.direction) == _bits(b.direction)
    assert np.array_equal(a.target, b.target) and _bits(a.target) == _bits(b.target)
    assert a.binding == b.binding
    assert _same_float(a.clearance, b.clearance) and a.clearance == b.clearance
    assert _same_float(a.reach_time, b.reach_time)
    assert a.horizon_reached == b.horizon_reached
    assert _same_float(a.speed, b.speed)
    assert a.reduced == b.reduced
    assert a.norm == b.norm
    assert _same_float(a.tolerance, b.tolerance)
    assert a.tests == b.tests
    assert a.method == b.method
    for name in ("clearance", "reach_time", "tolerance", "speed"):
        assert type(getattr(a, name)) is type(getattr(b, name)) is float


def _state(rng: np.random.Generator, scale: float):
    """A random state: pursuers, evader, speeds, radius, with the special cases mixed in."""
    n = int(rng.integers(2, 9))
    kind = int(rng.integers(0, 5))
    e = rng.uniform(-50.0, 50.0, 2) * scale
    rc = float(rng.uniform(0.5, 6.0)) * scale
    up = float(rng.uniform(0.5, 3.0)) * scale
    ue = up * float(rng.choice([0.3, 0.6, 0.9, 0.99, 1.0, 1.3]))
    if kind == 0:  # near capture
        ang = rng.uniform(0, 2 * np.pi, n)
        r = rc * rng.uniform(0.9, 3.0, n)
        p = e + np.column_stack([r * np.cos(ang), r * np.sin(ang)])
    elif kind == 1:  # far: the horizon is reached
        p = e + rng.uniform(-1.0, 1.0, (n, 2)) * 200.0 * scale
    else:
        p = e + rng.uniform(-1.0, 1.0, (n, 2)) * rng.uniform(10.0, 80.0) * scale
    if kind == 2 and n >= 3:  # duplicate pursuers
        p[1] = p[0]
        p[-1] = p[0]
    if rng.random() < 0.1:  # offsets on the axes (zero signs)
        p[0, 0] = e[0]
    return p, e, up, ue, rc


def _bound(p, e, limits, horizon, hint):
    return cb.capture_time_bound_at(p, e, limits, horizon=horizon, hint=hint)


@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize("scale", [1.0, 1e3])
def test_random_states_identical(norm, scale):
    rng = np.random.default_rng(1234 if norm == "inf" else 4321)
    compiled = 0
    for _ in range(300):
        p, e, up, ue, rc = _state(rng, scale)
        limits = Limits(InputSet(up, norm), InputSet(ue, norm), rc)
        horizon = int(rng.choice([5, 40, 400]))
        hint = None if rng.random() < 0.4 else rng.uniform(-1.2, 1.2, 2) * ue
        with kernels.use("python"):
            ref = _bound(p, e, limits, horizon, hint)
        with kernels.use("numba"):
            got = _bound(p, e, limits, horizon, hint)
            d = np.asarray(p - e, dtype=float)
            fast = cb._solve_compiled(e, d, up, ue, rc, norm, horizon, hint, 200)
        _assert_same(ref, got)
        if fast is not None:
            compiled += 1
            _assert_same(ref, fast)
    assert compiled > 150  # the kernel itself ran on most states, not the fallback


def _random_pts(rng, n, scale=1.0):
    return rng.uniform(-60.0, 60.0, (n, 2)) * scale


def _random_case(rng, n):
    """Speeds, radius and ``n`` pursuer offsets outside the capture disk (maybe none)."""
    up, rc = float(rng.uniform(0.5, 3.0)), float(rng.uniform(0.5, 6.0))
    ue = up * float(rng.uniform(0.2, 0.99))
    pts = _random_pts(rng, n)
    return up, rc, ue, pts[np.hypot(pts[:, 0], pts[:, 1]) > rc + 1e-6]


@pytest.mark.parametrize("norm", NORMS)
def test_phi_kernels(kc, norm):
    rng = np.random.default_rng(7)
    for _ in range(200):
        n = int(rng.integers(1, 9))
        up, rc, ue, pts = _random_case(rng, n)
        if not len(pts):
            continue
        w = cb._project(rng.uniform(-1.0, 1.0, (37, 2)) * ue * 1.3, ue, norm)
        out = np.empty(len(w))
        if norm == "inf":
            pre = cb._BoxOffsets(None, [(x, y) for x, y in pts.tolist()], rc)
            pre.positive = True
            ref = cb._phi_box(pre, w, up, rc, True)
            assert kc.phi_box(kc.box_constants(pts, rc), w, up, rc, out)
        else:
            ref = cb.reach_times(pts, w, up, rc, "2").min(axis=0)
            kc.phi_disk(pts, w, up, rc, out)
        assert _bits(out) == _bits(ref)


@pytest.mark.parametrize("norm", NORMS)
def test_refine_kernel(kc, norm):
    rng = np.random.default_rng(8)
    for _ in range(60):
        n = int(rng.integers(2, 9))
        up, rc, ue, pts = _random_case(rng, n)
        if not len(pts):
            continue
        pre: object
        if norm == "inf":
            pre = cb._BoxOffsets(None, [(x, y) for x, y in pts.tolist()], rc)
            pre.positive = True
        else:
            pre = pts
        w0 = cb._project(rng.uniform(-1.0, 1.0, (1, 2)) * ue, ue, norm)[0]
        f0 = float(cb._phi(pre, w0[None, :], up, rc, norm)[0])
        it = int(rng.integers(0, 200))
        w, f = cb._refine(pre, w0, f0, up, ue, norm, rc, it)
        ok, wx, wy, fk = kc.refine(
            pts,
            kc.box_constants(pts, rc),
            float(w0[0]),
            float(w0[1]),
            f0,
            up,
            ue,
            norm == "2",
            rc,
            it,
            cb._REFINE_ROWS,
            cb._REFINE_SCALES,
        )
        assert ok
        assert _bits(np.array([wx, wy, fk])) == _bits(np.array([w[0], w[1], f]))


@pytest.mark.parametrize("norm", NORMS)
def test_clearance_kernel(kc, norm):
    rng = np.random.default_rng(9)
    for _ in range(300):
        n = int(rng.integers(1, 9))
        pts = _random_pts(rng, n)
        up, rc = float(rng.uniform(0.5, 3.0)), float(rng.uniform(0.5, 6.0))
        w = rng.uniform(-up, up, 2)
        s = int(rng.integers(0, 60))
        dl = [(x, y) for x, y in pts.tolist()]
        ref = cb._clearance_list(dl, w, s, up, rc, norm)
        got = kc.clearance(pts, float(w[0]), float(w[1]), s, up, rc, norm == "2")
        assert _bits(got) == _bits(np.array(ref))
        assert _same_float(kc.clearance_min(pts, *w.tolist(), s, up, rc, norm == "2"), min(ref))


def test_crosses_cover_kernel(kc):
    rng = np.random.default_rng(10)
    answers = set()
    for _ in range(1500):
        n = int(rng.integers(1, 9))
        pts = rng.uniform(-30.0, 30.0, (n, 2))
        if rng.random() < 0.3:  # shared coordinates: ties among the edges
            pts = np.round(pts / 5.0) * 5.0
        t = int(rng.integers(1, 30))
        up, rc = float(rng.uniform(0.5, 2.0)), float(rng.uniform(0.5, 6.0))
        R, h = t * up * float(rng.uniform(0.3, 1.0)), t * up
        for rounded in (False, True):
            ref = cb._crosses_cover(pts, R, h, rc, rounded)
            assert kc.crosses_cover(pts, R, h, rc, rounded) == ref
            answers.add(ref)
    assert answers == {True, False}


def test_insertion_sort_and_bisect_kernels(kc):
    """The stable sort and bisection of crosses_cover: ``sorted`` and ``bisect`` exactly.

    Ties and zeros of both signs included: the stable sort keeps equal keys (0.0 and -0.0)
    in their order, as Python's ``sorted``; ``np.sort`` does not promise that.
    """
    import bisect

    rng = np.random.default_rng(12)
    for _ in range(2000):
        n = int(rng.integers(1, 40))
        a = rng.choice([-2.0, -1.0, -0.0, 0.0, 0.5, 1.0, 3.0], n)
        if rng.random() < 0.5:
            a = a + rng.uniform(-1.0, 1.0, n) * rng.choice([0.0, 1.0], n)
        got = a.copy()
        kc._insertion_sort(got)
        assert _bits(got) == _bits(np.array(sorted(a.tolist())))
        for x in (*a[:5].tolist(), 0.0, -0.0, 10.0, -10.0):
            assert kc._bisect(got, x, True) == bisect.bisect_right(got.tolist(), x)
            assert kc._bisect(got, x, False) == bisect.bisect_left(got.tolist(), x)


@pytest.mark.parametrize("norm", NORMS)
def test_level_survivor_kernel(kc, norm):
    rng = np.random.default_rng(11)
    answers = set()
    for _ in range(500):
        n = int(rng.integers(2, 9))
        up, rc = float(rng.uniform(0.5, 3.0)), float(rng.uniform(0.5, 6.0))
        ue = up * float(rng.choice([0.3, 0.7, 0.95, 1.0]))
        pts = rng.uniform(-1.0, 1.0, (n, 2)) * rng.uniform(5.0, 60.0)
        pts = pts[np.hypot(pts[:, 0], pts[:, 1]) > rc]
        if not len(pts):
            continue
        t = int(rng.integers(1, 40))
        dmax = float(np.max(np.hypot(pts[:, 0], pts[:, 1])))
        tol = cb._tolerance(dmax, rc, t, up)
        dl = [(x, y) for x, y in pts.tolist()]
        ref = cb._level_survivor(dl, t, up, ue, rc, norm, tol)
        found, wx, wy = kc.level_survivor(pts, t, up, ue, rc, norm == "2", tol)
        assert found == (ref is not None)
        if ref is not None:
            assert _bits(np.array([wx, wy])) == _bits(ref)
        answers.add(found)
    assert answers == {True, False}


def test_hypot_is_the_c_library_one(kc):
    """``_project`` uses ``np.hypot``: the kernel's disk projection must give its bits."""
    rng = np.random.default_rng(12)
    u = rng.standard_normal((5000, 2)) * np.exp(rng.uniform(-5, 5, (5000, 1)))
    radius = 0.5
    ref = cb._project(u, radius, "2")
    got = u.copy()
    kc._project_rows(got, radius, True)
    assert _bits(got) == _bits(ref)


EPISODES = [
    (norm, strategy) for norm in NORMS for strategy in ("direct-charge", "voronoi", "egp-tmpc")
]


@pytest.mark.parametrize(("norm", "strategy"), EPISODES)
def test_dominance_episodes_identical(norm, strategy):
    sc = encircle.Scenario.paper(norm)
    with kernels.use("python"):
        ref = encircle.simulate(sc, strategy, "dominance", seed=0)
    with kernels.use("numba"):
        got = encircle.simulate(sc, strategy, "dominance", seed=0)
    assert ref.steps == got.steps
    assert ref.capture_step == got.capture_step
    for name in ("pursuers", "evader", "pursuer_inputs", "evader_inputs"):
        a, b = getattr(ref, name), getattr(got, name)
        assert np.array_equal(a, b) and _bits(a) == _bits(b), name


@pytest.mark.parametrize("norm", NORMS)
def test_level_survivor_kernel_at_the_critical_level(kc, norm):
    """Levels next to ``T*``, where the survivors are small and found by the crossings."""
    rng = np.random.default_rng(13)
    found_any = 0
    for _ in range(150):
        p, e, up, ue, rc = _state(rng, 1.0)
        ue = min(ue, up)
        d = np.asarray(p - e, dtype=float)
        if np.min(np.hypot(d[:, 0], d[:, 1])) <= rc:
            continue
        limits = Limits(InputSet(up, norm), InputSet(ue, norm), rc)
        with kernels.use("python"):
            T = cb.capture_time_bound_at(p, e, limits, horizon=300).steps
        dl = list(dict.fromkeys((x, y) for x, y in d.tolist()))
        pts = np.array(dl)
        dmax = float(np.max(np.hypot(d[:, 0], d[:, 1])))
        for t in (T - 1, T, T + 1):
            if t < 1:
                continue
            tol = cb._tolerance(dmax, rc, t, up)
            ref = cb._level_survivor(dl, t, up, ue, rc, norm, tol)
            got, wx, wy = kc.level_survivor(pts, t, up, ue, rc, norm == "2", tol)
            assert got == (ref is not None)
            if ref is not None:
                found_any += 1
                assert _bits(np.array([wx, wy])) == _bits(ref)
    assert found_any > 20


# -- the batched solve (solve_many) and the batched dominance evader ------------------------
def _many_states(rng: np.random.Generator, n_pursuers: int, count: int):
    """``count`` states of ``n_pursuers`` pursuers: both norms, hints, u_e <, =, > u_p."""
    out = []
    while len(out) < count:
        p, e, up, ue, rc = _state(rng, float(rng.choice([1.0, 1e3])))
        if p.shape[0] < n_pursuers:
            continue
        p = p[:n_pursuers].copy()
        if rng.random() < 0.15:  # duplicate pursuers
            p[-1] = p[0]
        norm = str(rng.choice(NORMS))
        ue = float(rng.choice([ue, up, 1.3 * up])) if rng.random() < 0.3 else ue
        horizon = int(rng.choice([1, 3, 5, 40, 400]))
        hint = None if rng.random() < 0.4 else rng.uniform(-1.2, 1.2, 2) * ue
        out.append((p, e, up, ue, rc, norm, horizon, hint))
    return out


@pytest.mark.parametrize("n_pursuers", [2, 3, 5, 8])
def test_solve_many_identical(n_pursuers):
    """Every state of one batched call: the reference bound's fields, or a fallback that
    the single-state kernel hands back too."""
    rng = np.random.default_rng(77 + n_pursuers)
    states = _many_states(rng, n_pursuers, 150)
    D = np.array([p - e for p, e, *_ in states])
    col = list(zip(*states, strict=True))
    up, ue, rc = (np.array(col[k], dtype=float) for k in (2, 3, 4))
    disk = np.array([s[5] == "2" for s in states])
    horizon = np.array(col[6], dtype=np.int64)
    has_hint = np.array([h is not None for h in col[7]])
    hint = np.array([(0.0, 0.0) if h is None else h for h in col[7]], dtype=float)
    iters = np.full(len(states), 200, dtype=np.int64)
    with kernels.use("numba"):
        status, steps, w, bind, clear, reach, reached, tolv, tests = cb._solve_many_compiled(
            D, up, ue, rc, disk, horizon, has_hint, hint, iters
        )
    compiled = fallback = 0
    for r, (p, e, u_p, u_e, r_c, norm, H, h) in enumerate(states):
        limits = Limits(InputSet(u_p, norm), InputSet(u_e, norm), r_c)
        with kernels.use("python"):
            ref = _bound(p, e, limits, H, h)
        if status[r]:
            fallback += 1
            d = np.asarray(p - e, dtype=float)
            with kernels.use("numba"):
                assert cb._solve_compiled(e, d, u_p, u_e, r_c, norm, H, h, 200) is None
            continue
        compiled += 1
        ex, ey = e.tolist()
        wx, wy = w[r].tolist()
        got = cb._kernel_bound(
            ex,
            ey,
            int(steps[r]),
            wx,
            wy,
            bind[r].tolist(),
            float(clear[r]),
            float(reach[r]),
            bool(reached[r]),
            u_p,
            u_e,
            norm,
            float(tolv[r]),
            int(tests[r]),
        )
        _assert_same(ref, got)
        assert steps[r] >= 1  # the evader's input is w itself
    assert compiled > 60 and fallback > 0


def _family_starts(count: int) -> list[encircle.Scenario]:
    from encircle.experiments.families import FAMILIES, sample_scenario

    rng = np.random.default_rng(2021)  # benchmarks/bench_batch.py:family_starts
    return [sample_scenario(FAMILIES[k % len(FAMILIES)], rng, n_pursuers=5) for k in range(count)]


@pytest.mark.parametrize("strategy", ["direct-charge", "voronoi", "egp-tmpc"])
def test_batched_dominance_equals_simulate(strategy):
    """simulate_batch with the batched dominance evader (numba) vs simulate() (python)."""
    from encircle.batch import simulate_batch
    from encircle.batch.engine import _Run
    from encircle.batch.evaders import _Dominance

    starts = _family_starts(8)
    scenarios = [*starts, *(sc.with_(norm="2") for sc in starts)]
    scenarios = [sc.with_(max_steps=min(sc.max_steps, 120)) for sc in scenarios]
    seeds = list(range(len(scenarios)))
    run = _Run(scenarios, strategy, "dominance", seeds, None, None, None, True, False)
    assert isinstance(run.evader, _Dominance)
    with kernels.use("numba"):
        batch = simulate_batch(scenarios, strategy, "dominance", seeds)
    for ep, sc, seed in zip(batch, scenarios, seeds, strict=True):
        try:
            with kernels.use("python"):
                ref = encircle.simulate(sc, strategy, "dominance", seed=seed)
        except encircle.EncircleError:
            continue
        assert ep.capture_step == ref.capture_step and ep.steps == ref.steps
        for name in ("pursuers", "evader", "pursuer_inputs", "evader_inputs", "hull_margin"):
            a, b = getattr(ep, name), getattr(ref, name)
            assert a.shape == b.shape and a.tobytes() == b.tobytes(), name
        assert ep.info == ref.info
        assert ep.solver_failures == ref.solver_failures


@pytest.mark.parametrize("strategy", ["direct-charge", "voronoi"])
def test_batched_dominance_with_input_noise_equals_simulate(strategy):
    """The batched evader gives the pursuers their reach u_p + input_noise, as the scalar one."""
    from encircle.batch import simulate_batch

    starts = _family_starts(4)
    scenarios = [
        sc.with_(input_noise=noise, norm=norm, max_steps=60)
        for sc in starts
        for noise, norm in ((0.05, "inf"), (0.2, "2"))
    ]
    seeds = list(range(len(scenarios)))
    with kernels.use("numba"):
        batch = simulate_batch(scenarios, strategy, "dominance", seeds)
    for ep, sc, seed in zip(batch, scenarios, seeds, strict=True):
        with kernels.use("python"):
            ref = encircle.simulate(sc, strategy, "dominance", seed=seed)
        assert ep.capture_step == ref.capture_step and ep.steps == ref.steps
        for name in ("pursuers", "evader", "evader_inputs"):
            a, b = getattr(ep, name), getattr(ref, name)
            assert a.tobytes() == b.tobytes(), name


def test_batched_dominance_state_and_fallback():
    """The batched evader's hints and last bounds equal the scalar evader's, step by step,
    fallback episodes (captured at the start, zero evader speed) included."""
    from encircle.batch._common import EpisodeConstants, observation
    from encircle.evaders import DominanceEvader

    paper = encircle.Scenario.paper()
    scenarios = [
        paper,
        encircle.Scenario.paper("2"),
        paper.with_(evader_speed=0.0),
        paper.with_(evader_speed=1.5),
        paper.with_(pursuers=paper.pursuers * 0.02),  # pursuers within r_c: captured
    ]
    from encircle.batch.evaders import make_batch_evader

    c = EpisodeConstants.of(scenarios)
    rng = np.random.default_rng(5)
    for backend in ("numba", "python"):
        bev = make_batch_evader("dominance", c, {"horizon": 60})
        refs = [DominanceEvader(horizon=60) for _ in scenarios]
        E = np.array([sc.evader for sc in scenarios], dtype=float)
        P = np.array([sc.pursuers for sc in scenarios], dtype=float)
        for b, sc in enumerate(scenarios):
            obs = observation(0, E[b], P[b])
            bev.reset(b, obs, sc.limits, np.random.default_rng(0))
            refs[b].reset(obs, sc.limits, np.random.default_rng(0))
        idx = np.arange(len(scenarios))
        for t in range(6):
            with kernels.use(backend):
                got = bev.act(np.full(idx.size, t), idx, E, P)
            with kernels.use("python"):
                want = np.array([refs[b](observation(t, E[b], P[b])) for b in idx])
            assert got.tobytes() == want.tobytes()
            for b in idx.tolist():
                lb, rb = bev.last_bound(b), refs[b].last_bound
                assert (lb is None) == (rb is None)
                if rb is not None:
                    _assert_same(lb, rb)
            E = E + got
            P = P + rng.uniform(-0.5, 0.5, P.shape)
