"""Explicit laws and the batched path: exact against DAQP on every call, misses fall back."""

from __future__ import annotations

import math

import daqp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from encircle import InputSet, Limits, TubeSettings, ValidationError
from encircle.partition import AnglePartition
from encircle.tube import LawCache, SectorTube, TubeBatch
from encircle.tube.explicit import touching_rows

EXACT = 1e-9


def sector(start: float, width: float) -> np.ndarray:
    rest = (2 * math.pi - width) / 3
    return AnglePartition(start, np.array([width, rest, rest, rest])).halfplanes(0)


def limits(up: float, norm: str) -> Limits:
    return Limits(InputSet(up, norm), InputSet(1.0, norm), capture_radius=5.0)  # type: ignore[arg-type]


def make_tube(norm: str, up: float, K: int = 10, start: float = 0.4, width: float = 1.3):
    A = sector(start, width)
    tube = SectorTube(A, limits(up, norm), TubeSettings(horizon=K))
    mid = -(A[0] + A[1])
    tube.reset(mid / np.hypot(*mid) * 60)
    return tube


def daqp_fresh(tube: SectorTube, x: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
    """An independent cold DAQP solve of the same QP: ``(y, u)``, or Nones if infeasible."""
    qp = tube.parametric_qp
    bu, bl = qp.bounds(x)
    y, _, flag, _ = daqp.solve(
        qp.H.copy(),
        qp.f.copy(),
        qp.G[qp.n_simple :].copy(),
        bu,
        bl,
        np.zeros(bu.size, dtype=np.int32),
        primal_tol=1e-10,
    )
    if flag == -1:
        return None, None
    assert flag >= 1, flag
    u = y[0:2] - x + (y[2:4] if tube.mode == "slack" else 0.0)
    return y, tube.U.project(u)


def adversarial_states(tube: SectorTube, rng: np.random.Generator, n: int) -> np.ndarray:
    """Uniform states, states on and just off the tightened boundary rays and at the apex,
    tiny and huge distances (outside the pruning domain), and the closed-loop worst case."""
    A, b = tube.tightened_state_set()
    apex = np.linalg.solve(A, b)
    rays = []
    for i in range(2):
        # direction along boundary i, pointing into the sector
        d = np.array([-A[i, 1], A[i, 0]])
        if A[1 - i] @ d > 0:
            d = -d
        d /= np.hypot(*d)
        rays.append(d)
    out = []
    for _ in range(n):
        kind = rng.integers(7)
        if kind == 0:
            x = rng.uniform(-150, 150, 2)
        elif kind in (1, 2):
            d = rays[kind - 1]
            x = apex + d * rng.uniform(0, 150) + rng.normal(size=2) * rng.choice([0, 1e-9, 1e-3, 1])
        elif kind == 3:
            x = apex + rng.normal(size=2) * rng.choice([1e-9, 1e-3, 0.5, 2.0])
        elif kind == 4:
            x = (rays[0] + rays[1]) * rng.uniform(1e4, 1e5)  # outside the pruning domain
        elif kind == 5:
            x = apex + (rays[0] + rays[1]) * rng.uniform(0, 3) * (1 + 1e-12)
        else:
            x = -(A[0] + A[1]) * rng.uniform(2, 200) + rng.normal(size=2)
        out.append(x)
    return np.array(out)


@pytest.mark.slow
@pytest.mark.parametrize("norm", ["inf", "2"])
@pytest.mark.parametrize("up", [1.1, 1.0, 2.0])
@pytest.mark.parametrize("K", [1, 10])
def test_batch_is_exact_on_every_call(norm: str, up: float, K: int) -> None:
    """Cold, warm and hinted calls: every answer within 1e-9 of DAQP, infeasible ones flagged."""
    rng = np.random.default_rng([K, int(up * 100), len(norm)])
    tube = make_tube(norm, up, K)
    batch = TubeBatch(tube)
    X = adversarial_states(tube, rng, 300)
    refs = [daqp_fresh(tube, x) for x in X]
    hint = None
    for call in range(3):
        sol = batch.solve(X, hint=hint)
        for j, (y_ref, u_ref) in enumerate(refs):
            if y_ref is None:
                assert not sol.feasible[j] and sol.solver[j]
                assert np.all(np.isnan(sol.u[j]))
                continue
            assert sol.feasible[j]
            np.testing.assert_allclose(sol.y[j], y_ref, atol=EXACT * (1 + np.abs(y_ref).max()))
            np.testing.assert_allclose(sol.u[j], u_ref, atol=EXACT, rtol=0)
            assert tube.U.contains(sol.u[j])
        if call == 0:
            assert sol.solver.any()  # a cold cache misses, and the solver answers
        hint = sol.region
    # warm and hinted: misses are the infeasible states, those outside the law domain and
    # at most a few degenerate ones (an active set whose law fails its own check)
    feasible = np.array([r[0] is not None for r in refs])
    in_domain = np.all(np.abs(X) <= tube.law_domain, axis=1)
    assert sol.solver[~feasible | ~in_domain].all()
    assert sol.solver[feasible & in_domain].mean() <= 0.05


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    norm=st.sampled_from(["inf", "2"]),
    up=st.sampled_from([1.0, 1.05, 1.1, 3.0]),
    K=st.integers(1, 12),
    width=st.floats(0.3, math.pi),
    start=st.floats(0, 2 * math.pi),
)
def test_batch_matches_daqp_property(
    seed: int, norm: str, up: float, K: int, width: float, start: float
) -> None:
    rng = np.random.default_rng(seed)
    tube = make_tube(norm, up, K, start, width)
    batch = TubeBatch(tube)
    X = adversarial_states(tube, rng, 40)
    for _ in range(2):
        sol = batch.solve(X)
        for j, x in enumerate(X):
            y_ref, u_ref = daqp_fresh(tube, x)
            if y_ref is None:
                assert not sol.feasible[j]
                continue
            np.testing.assert_allclose(sol.u[j], u_ref, atol=EXACT, rtol=0)


def test_a_miss_falls_back_to_the_solver() -> None:
    """An empty or full cache never guesses: the solver answers and the answer is exact."""
    tube = make_tube("inf", 1.1)
    rng = np.random.default_rng(3)
    X = adversarial_states(tube, rng, 60)
    none = TubeBatch(tube, max_regions=0)
    sol = none.solve(X)
    assert sol.solver.all() and np.all(sol.region == -1) and sol.hit_rate == 0.0
    for j, x in enumerate(X):
        y_ref, u_ref = daqp_fresh(tube, x)
        if y_ref is not None:
            np.testing.assert_allclose(sol.u[j], u_ref, atol=EXACT, rtol=0)
    # a hint that names the wrong region is rejected by its certificate, not trusted
    batch = TubeBatch(tube)
    first = batch.solve(X)
    assert batch.cache.n_regions >= 2
    wrong = np.where(first.region >= 0, (first.region + 1) % batch.cache.n_regions, -1)
    again = batch.solve(X, hint=wrong)
    np.testing.assert_allclose(again.u, first.u, atol=EXACT, rtol=0)
    np.testing.assert_array_equal(np.isnan(again.u), np.isnan(first.u))


def test_batch_and_single_tube_give_the_same_bits() -> None:
    """A law evaluated by the batch and by SectorTube.control: the same arithmetic."""
    rng = np.random.default_rng(5)
    for norm in ("inf", "2"):
        tube = make_tube(norm, 1.1)
        batch = TubeBatch(tube)
        X = adversarial_states(tube, rng, 200)
        keep = [
            daqp_fresh(tube, x)[0] is not None and np.abs(x).max() <= tube.law_domain for x in X
        ]
        X = X[keep]
        batch.solve(X)
        sol = batch.solve(X)  # warm: every answer from a law
        assert not sol.solver.any()
        single = make_tube(norm, 1.1)
        for x, u in zip(X, sol.u, strict=True):
            single.control(x)  # learn the region (a miss), then answer from the law
            step = single.control(x)
            np.testing.assert_array_equal(step.u, u)


def test_tampered_solution_is_not_cached() -> None:
    """A law is cached only if it reproduces the solver's optimum where it was built."""
    tube = make_tube("inf", 1.1)
    x = np.array([5.0, 60.0])
    qp = tube.parametric_qp
    bu, bl = qp.bounds(x)
    y, _, flag, info = daqp.solve(
        qp.H.copy(), qp.f.copy(), qp.G[qp.n_simple :].copy(), bu, bl,
        np.zeros(bu.size, dtype=np.int32), primal_tol=1e-10,
    )  # fmt: skip
    assert flag >= 1
    cache = LawCache(qp, domain=tube.law_domain)
    assert cache.add(info["lam"], x, y + 1e-6) == -1
    assert cache.rejected == 1 and cache.n_regions == 0
    assert cache.add(info["lam"], x, y) == 0
    assert cache.locate(*x) == 0
    np.testing.assert_allclose(cache.evaluate(0, *x), y, atol=1e-12)


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_pruned_certificates_imply_the_full_ones(norm: str) -> None:
    """Inside the domain, a state passing the kept rows passes every row."""
    rng = np.random.default_rng(11)
    tube = make_tube(norm, 1.1)
    batch = TubeBatch(tube)
    batch.solve(adversarial_states(tube, rng, 400))
    cache = batch.cache
    d = cache.domain
    assert cache.n_regions >= 3
    for r in range(cache.n_regions):
        C = cache.certificate(r)
        keep = touching_rows(C, d)
        assert keep is not None and keep.size < C.shape[0]
        # points near the kept polygon: where the kept rows hold, all rows hold
        X = np.vstack([rng.uniform(-200, 200, (1500, 2)), rng.uniform(-d, d, (1500, 2))])
        kept = np.all(X @ C[keep, :2].T + C[keep, 2] <= 0, axis=1)
        full = np.all(X @ C[:, :2].T + C[:, 2] <= 0, axis=1)
        assert np.all(full[kept])
        assert np.all(kept[full])


def test_bad_input_is_rejected_with_the_field_named() -> None:
    batch = TubeBatch(make_tube("inf", 1.1))
    with pytest.raises(ValidationError, match="states must have shape"):
        batch.solve(np.zeros(4))
    with pytest.raises(ValidationError, match=r"states\[1\]"):
        batch.solve([[1.0, 2.0], [np.nan, 1.0]])
    batch.solve([[0.0, 60.0]])
    with pytest.raises(ValidationError, match="hint entries"):
        batch.solve([[0.0, 60.0]], hint=np.array([5]))
    with pytest.raises(ValidationError, match="hint must be"):
        batch.solve([[0.0, 60.0]], hint=np.array([0.5]))
    with pytest.raises(ValidationError, match="max_regions"):
        LawCache(batch.qp, max_regions=-1)
    with pytest.raises(ValueError, match="domain"):
        LawCache(batch.qp, domain=0.0)


def test_a_crashing_solver_is_reported_as_solver_error(monkeypatch) -> None:
    import encircle.tube.solvers.daqp_ as backend
    from encircle import SolverError

    class Crashing:
        def setup(self, *args, **kwargs):
            return 1, 0.0

        @property
        def settings(self):
            return {}

        @settings.setter
        def settings(self, value):
            pass

        def solve(self):
            raise RuntimeError("boom")

    class FakeDaqp:
        Model = Crashing

    batch = TubeBatch(make_tube("inf", 1.1))
    monkeypatch.setattr(backend, "daqp", FakeDaqp)
    with pytest.raises(SolverError, match="daqp failed on the tube QP"):
        batch.solve([[0.0, 60.0]])
