"""The engine's one-pass kernels (:mod:`encircle._kernels.step`, ``fold_margins``,
``voronoi_inputs``) against the rules they stand for, bit for bit.

* ``pursuer_inputs_ok`` and ``advance`` against the definitions: every value finite and
  inside its set (``max(|u_0|, |u_1|)`` or ``numpy.hypot``, no allowance), ``p + u`` and
  ``e + w``, and capture as ``numpy.hypot(...).min() <= r`` (``simulate``'s test, not the
  squared-distance shortcut), on states built to reach the shortcut's undecided cases
  (distances at the radius to the last bit, radii whose square underflows, coordinates
  whose squares overflow) and inputs on and just past their bounds;
* ``fold_margins`` against :func:`encircle.geometry.hull_margins` (the scalar code) folded
  by ``numpy.minimum``, on states inside, outside and on degenerate hulls; the states it
  leaves to the caller have the same margins alone as among the others;
* ``voronoi_inputs`` against the reference path of the Voronoi strategy (the cells of the
  numpy pass, the midpoints and :func:`encircle.batch._sets.toward`), in both norms;
* whole batches under both backends, with inputs outside their set by rounding (projected
  by the reference code), with noise, and with an input the engine must refuse.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import encircle
from encircle import kernels
from encircle.batch import _sets, cells, simulate_batch, simulate_batch_table
from encircle.batch.engine import _CAPTURE_BAND
from encircle.batch.metrics import ORIENT_RTOL, hull_margins
from encircle.errors import ValidationError
from encircle.experiments.families import FAMILIES, sample_scenario
from encircle.geometry import hull_margins as geometry_hull_margins
from encircle.strategies import STRATEGIES, VoronoiPartition

pytestmark = pytest.mark.skipif(not kernels.available(), reason="Numba is not installed")


def _step() -> object:
    return kernels.load("step")


def _norms(U: np.ndarray, box: np.ndarray) -> np.ndarray:
    """The definition of each input's norm (a maximum, or numpy's hypot)."""
    m = np.maximum(np.abs(U[..., 0]), np.abs(U[..., 1]))
    h = np.hypot(U[..., 0], U[..., 1])
    b = box.reshape(box.shape + (1,) * (U.ndim - 2))
    out: np.ndarray = np.where(b, m, h)
    return out


def _inputs(rng: np.random.Generator, S: int, N: int) -> tuple[np.ndarray, ...]:
    """Inputs inside, on and just past their bounds, in both norms."""
    box = rng.random(S) < 0.5
    ur = rng.uniform(0.5, 2.0, S)
    ang = rng.uniform(0, 2 * np.pi, (S, N))
    U = np.stack([np.cos(ang), np.sin(ang)], axis=-1) * rng.uniform(0, 1.0, (S, N, 1))
    U *= ur[:, None, None]
    # some exactly on the bound (both norms; one ulp past it: in the test)
    on = rng.random((S, N)) < 0.2
    unit = U / np.where(_norms(U, box) > 0, _norms(U, box), 1.0)[..., None]
    U = np.where(on[..., None], unit * ur[:, None, None], U)
    return U, ur, box


def test_pursuer_inputs_ok_is_the_definition() -> None:
    rng = np.random.default_rng(0)
    step = _step()
    S, N = 400, 5
    U, ur, box = _inputs(rng, S, N)
    for s in range(S):
        Us = U[s : s + 1].copy()
        want = bool(np.all(np.isfinite(Us)) and np.all(_norms(Us, box[s : s + 1]) <= ur[s]))
        assert step.pursuer_inputs_ok(Us, ur[s : s + 1], box[s : s + 1]) is want  # type: ignore[attr-defined]
    # every row at once, then one value past the bound, then a non-finite one
    norms = _norms(U, box)
    assert step.pursuer_inputs_ok(U, ur, box) is bool(np.all(norms <= ur[:, None]))  # type: ignore[attr-defined]
    inside = U * 0.5
    assert step.pursuer_inputs_ok(inside, ur, box)  # type: ignore[attr-defined]
    for bad in (math.nextafter(float(ur[7]), math.inf), math.nan, math.inf, -math.inf):
        V = inside.copy()
        V[7, 3] = (bad, 0.0)
        assert not step.pursuer_inputs_ok(V, ur, box)  # type: ignore[attr-defined]
    V = inside.copy()
    V[7, 3] = (ur[7], 0.0)  # on the bound in both norms
    assert step.pursuer_inputs_ok(V, ur, box)  # type: ignore[attr-defined]


def _states(rng: np.random.Generator, S: int, N: int) -> tuple[np.ndarray, ...]:
    """States whose nearest pursuer is at the capture radius to the last bits, and others."""
    E = rng.uniform(-50, 50, (S, 2))
    P = E[:, None, :] + rng.uniform(-20, 20, (S, N, 2))
    radius = rng.uniform(0.5, 5.0, S)
    k = S // 6
    # (3, 4, 5) triangles: hypot exactly r; and its neighbours an ulp away
    sl = slice(0, k)
    E[sl] = 0.0
    scale = radius[sl] / 5.0
    P[sl, 0] = np.stack([3.0 * scale, 4.0 * scale], axis=-1)
    sl = slice(k, 2 * k)
    d = rng.uniform(-1, 1, (k, 2))
    d /= np.hypot(d[:, 0], d[:, 1])[:, None]
    P[sl, 1] = E[sl] + d * radius[sl, None]
    P[sl, 1, 0] = np.nextafter(P[sl, 1, 0], P[sl, 1, 0] + rng.choice([-1.0, 1.0], k))
    # radii whose square underflows, coordinates whose squares overflow
    sl = slice(2 * k, 3 * k)
    radius[sl] = rng.uniform(1e-150, 1e-145, k)
    P[sl, 2] = E[sl] + rng.uniform(-1e-145, 1e-145, (k, 2))
    sl = slice(3 * k, 4 * k)
    E[sl] *= 1e160
    P[sl] = E[sl, None, :] + rng.uniform(-1e160, 1e160, (k, N, 2))
    radius[sl] = 1e150
    return E, P, radius


def test_advance_moves_and_captures_by_the_definition() -> None:
    rng = np.random.default_rng(1)
    step = _step()
    S, N = 1200, 5
    E, P, radius = _states(rng, S, N)
    box = rng.random(S) < 0.5
    U = np.zeros((S, N, 2))  # (the states above are where the pursuers end up)
    W = np.zeros((S, 2))
    wr = np.ones(S)
    ok, Pn, En, caught = step.advance(P, E, U, W, wr, box, radius, _CAPTURE_BAND)  # type: ignore[attr-defined]
    assert ok
    d = P - E[:, None, :]
    with np.errstate(over="ignore"):
        want = np.hypot(d[..., 0], d[..., 1]).min(axis=1) <= radius
    assert np.array_equal(caught, want)
    # at the radius to the last bits: both outcomes, and the squares leave some undecided
    assert 0 < want[: S // 3].sum() < S // 3
    q = (d[: S // 3] ** 2).sum(axis=-1).min(axis=1)
    r2 = radius[: S // 3] ** 2
    assert np.any((q > r2 * (1 - _CAPTURE_BAND)) & (q < r2 * (1 + _CAPTURE_BAND)))
    # moving: p + u and e + w, the same floats
    U, _, _ = _inputs(rng, S, N)
    W = rng.uniform(-1, 1, (S, 2)) * 0.5
    ok, Pn, En, _ = step.advance(P, E, U, W, wr, box, radius, _CAPTURE_BAND)  # type: ignore[attr-defined]
    assert ok
    assert Pn.tobytes() == (P + U).tobytes() and En.tobytes() == (E + W).tobytes()


@pytest.mark.parametrize("bad", ["past", "nan", "inf"])
def test_advance_refuses_what_the_reference_must_decide(bad: str) -> None:
    rng = np.random.default_rng(2)
    step = _step()
    S, N = 50, 4
    E, P, radius = _states(rng, S, N)
    box = rng.random(S) < 0.5
    wr = rng.uniform(0.5, 1.0, S)
    W = np.zeros((S, 2))
    value = {"past": math.nextafter(float(wr[9]), 2.0), "nan": math.nan, "inf": math.inf}[bad]
    W[9] = (0.0, value)
    ok, *_ = step.advance(P, E, np.zeros((S, N, 2)), W, wr, box, radius, _CAPTURE_BAND)  # type: ignore[attr-defined]
    assert not ok
    W[9] = (0.0, wr[9])  # on the bound: accepted
    ok, *_ = step.advance(P, E, np.zeros((S, N, 2)), W, wr, box, radius, _CAPTURE_BAND)  # type: ignore[attr-defined]
    assert ok


def _hull_states(rng: np.random.Generator, S: int, N: int) -> tuple[np.ndarray, np.ndarray]:
    """Evaders inside, outside and on hulls, hulls with collinear and coincident pursuers."""
    ang = np.sort(rng.uniform(0, 2 * np.pi, (S, N)), axis=1)
    rad = rng.uniform(5, 50, (S, N))
    P = np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=-1)
    E = rng.uniform(-12, 12, (S, 2))
    k = S // 8
    P[:k, 1] = P[:k, 0]  # coincident
    sl = slice(k, 2 * k)
    P[sl, 2] = 0.5 * (P[sl, 0] + P[sl, 1])  # collinear (to rounding)
    sl = slice(2 * k, 3 * k)
    E[sl] = 0.5 * (P[sl, 0] + P[sl, 1])  # on an edge (or a chord)
    sl = slice(3 * k, 4 * k)
    E[sl] = P[sl, N - 1]  # on a pursuer
    return P, E


@pytest.mark.parametrize("N", [3, 5, 8, 12])
def test_fold_margins_is_the_scalar_margins_folded(N: int) -> None:
    rng = np.random.default_rng(N)
    S = 800
    P, E = _hull_states(rng, S, N)
    want_m = geometry_hull_margins(P, E)  # the scalar reference, state by state
    B = S + 7
    idx = rng.permutation(B)[:S].astype(np.intp)
    start = rng.uniform(-5, 60, B)
    start[idx[::13]] = np.nan  # a NaN already there stays
    start[idx[5::17]] = np.inf
    mm = start.copy()
    rest = kernels.load("metrics").fold_margins(P, E, idx, mm, ORIENT_RTOL)
    rest_set = set(rest.tolist())
    assert list(rest) == sorted(rest_set)  # in order, once each
    done = np.array([s not in rest_set for s in range(S)])
    assert np.all(want_m[done] > 0.0)  # only evaders strictly inside are folded
    assert done.sum() > S // 10 and len(rest) > S // 10  # both kinds present
    # the caller's part: the states left, alone
    with kernels.use("python"):
        alone = hull_margins(P[rest], E[rest])
    assert alone.tobytes() == want_m[rest].tobytes()
    mm[idx[rest]] = np.minimum(mm[idx[rest]], alone)
    want = start.copy()
    want[idx] = np.minimum(start[idx], want_m)
    assert mm.tobytes() == want.tobytes()


def _voronoi_reference(
    E: np.ndarray, P: np.ndarray, b: np.ndarray, ur: np.ndarray, box: np.ndarray
) -> tuple[np.ndarray, np.ndarray, cells.BatchCells]:
    with kernels.use("python"):
        c = cells._evader_cells(E, P, b)
    targets = np.where(c.neighbours[..., None], c.midpoints, E[:, None, :])
    U = _sets.toward(targets - P, ur[:, None], box[:, None])
    return U, c.clipped, c


@pytest.mark.parametrize("norm", ["inf", "2", "mixed"])
def test_voronoi_inputs_are_the_reference_path(norm: str) -> None:
    rng = np.random.default_rng({"inf": 0, "2": 1, "mixed": 2}[norm])
    S, N = 2000, 5
    E = rng.uniform(-60, 60, (S, 2))
    P = E[:, None, :] + rng.uniform(-40, 40, (S, N, 2)) * rng.choice([1.0, 0.05], (S, 1, 1))
    P[: S // 10, 1] = P[: S // 10, 0]  # coincident pursuers
    P[S // 10 : S // 5, 2] = E[S // 10 : S // 5]  # a pursuer on the evader
    b = rng.choice([20.0, 150.0, 1e4], S)
    ur = rng.uniform(0.5, 3.0, S)
    box = {"inf": np.ones(S, bool), "2": np.zeros(S, bool), "mixed": rng.random(S) < 0.5}[norm]
    U_want, clipped_want, c = _voronoi_reference(E, P, b, ur, box)
    with kernels.use("numba"):
        got, U, clipped = cells.voronoi_step(E, P, b, ur, box)
    assert U.tobytes() == U_want.tobytes()
    assert np.array_equal(clipped, clipped_want) and clipped.any() and not clipped.all()
    assert got.count.tobytes() == c.count.tobytes()
    assert got.shared.tobytes() == c.shared.tobytes()
    # a Voronoi evader of the same step is served these cells
    with kernels.use("numba"):
        assert cells.evader_cells(E, P, b) is got


def _family(n: int, seed: int, **changes: object) -> list[encircle.Scenario]:
    rng = np.random.default_rng(seed)
    out = [sample_scenario(FAMILIES[k % len(FAMILIES)], rng, n_pursuers=5) for k in range(n)]
    return [sc.with_(**changes) if changes else sc for sc in out]


def _rows(table: object) -> list[dict[str, object]]:
    return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in table.rows()]  # type: ignore[attr-defined]


@pytest.mark.parametrize("evader", ["straight", "widest-gap", "voronoi-centroid", "random"])
def test_batches_are_the_same_under_both_backends(evader: str) -> None:
    starts = _family(12, 5) + _family(12, 6, norm="2")
    starts[3] = starts[3].with_(position_noise=0.05, input_noise=0.05)
    seeds = list(range(len(starts)))
    for strategy in ("voronoi", "direct-charge"):
        with kernels.use("python"):
            want = simulate_batch(starts, strategy, evader, seeds)
            want_rows = _rows(simulate_batch_table(starts, strategy, evader, seeds))
        with kernels.use("numba"):
            got = simulate_batch(starts, strategy, evader, seeds)
            got_rows = _rows(simulate_batch_table(starts, strategy, evader, seeds))
        assert got_rows == want_rows
        for a, b in zip(got, want, strict=True):
            assert a.pursuers.tobytes() == b.pursuers.tobytes()
            assert a.evader.tobytes() == b.evader.tobytes()
            assert a.pursuer_inputs.tobytes() == b.pursuer_inputs.tobytes()
            assert a.capture_step == b.capture_step
            assert a.hull_margin.tobytes() == b.hull_margin.tobytes()
    for k in range(4):
        one = encircle.simulate(starts[k], "direct-charge", evader, seed=k)
        ep = got[k]
        assert one.pursuers.tobytes() == ep.pursuers.tobytes()


class _Scaled(VoronoiPartition):
    """Voronoi with every input scaled by ``factor`` (past ``U`` by rounding, or far past)."""

    factor = 1.0

    def act(self, observation: object) -> np.ndarray:  # type: ignore[override]
        u: np.ndarray = super().act(observation) * self.factor  # type: ignore[arg-type]
        return u


@pytest.mark.parametrize("factor", [1.0 + 1e-12, 1.5])
def test_inputs_past_u_take_the_reference_path(
    factor: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    name = f"test-scaled-voronoi-{factor}"
    monkeypatch.setattr(_Scaled, "factor", factor)
    STRATEGIES.register(name, _Scaled, summary="a test's strategy", replace=True)
    try:
        starts = _family(6, 8)
        seeds = list(range(len(starts)))
        outcomes = []
        for backend in ("python", "numba"):
            with kernels.use(backend):  # type: ignore[arg-type]
                try:
                    outcomes.append(_rows(simulate_batch_table(starts, name, "straight", seeds)))
                except ValidationError as exc:
                    outcomes.append(str(exc))
        assert outcomes[0] == outcomes[1]
        if factor > 1.01:
            assert isinstance(outcomes[0], str) and "outside U" in outcomes[0]
        else:
            assert isinstance(outcomes[0], list) and len(outcomes[0]) == 6
    finally:
        STRATEGIES._entries.pop(name, None)
        STRATEGIES._docs.pop(name, None)


def test_toward_of_non_finite_offsets_is_numpys() -> None:
    """(Not reachable in a game: scenario coordinates are bounded.) NaN, not an error."""
    toward = kernels.load("voronoi")._toward
    for d in ((math.inf, 1.0), (1.0, -math.inf), (math.nan, 0.0), (math.inf, math.inf)):
        for is_box in (True, False):
            with np.errstate(all="ignore"):  # (numpy warns of its NaN)
                want = _sets.toward(np.array([d]), np.array([1.5]), np.array([is_box]))[0]
            got = np.array(toward(d[0], d[1], 1.5, is_box))
            assert np.array_equal(got, want, equal_nan=True), (d, is_box, got, want)
