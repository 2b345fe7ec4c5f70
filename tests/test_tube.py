"""Tube MPC of one sector (Section IV-B): invariance, validity, reference solver, modes."""

from __future__ import annotations

import math

import numpy as np
import pytest
import quadprog
from hypothesis import given, settings
from hypothesis import strategies as st

from encircle import InfeasibleError, InputSet, Limits, TubeSettings, UsageError, ValidationError
from encircle.partition import AnglePartition
from encircle.tube import SectorTube, tightened_halfplanes


def sector(start: float, width: float) -> np.ndarray:
    rest = (2 * math.pi - width) / 3
    return AnglePartition(start, np.array([width, rest, rest, rest])).halfplanes(0)


def limits(up: float, ue: float, norm: str) -> Limits:
    return Limits(InputSet(up, norm), InputSet(ue, norm), capture_radius=5.0)  # type: ignore[arg-type]


def adversary(rng: np.random.Generator, A: np.ndarray, x: np.ndarray, W: InputSet, kind: str):
    """Disturbances: random extreme points, or the worst case against the sector."""
    ext = W.extreme_points(32)
    if kind == "extreme":
        return ext[rng.integers(len(ext))]
    if kind == "uniform":
        return W.project(rng.uniform(-W.radius, W.radius, 2))
    # push toward the nearer boundary ray (max a_i . w for the tightest face), or at the apex
    i = int(np.argmax(A @ x))
    return ext[int(np.argmax(ext @ A[i]))] if rng.random() < 0.9 else -W.full_speed(x)


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    norm=st.sampled_from(["inf", "2"]),
    up=st.sampled_from([1.0, 1.05, 1.1, 2.0]),
    kind=st.sampled_from(["extreme", "uniform", "worst"]),
    width=st.floats(0.3, math.pi),
)
def test_tube_invariance(seed: int, norm: str, up: float, kind: str, width: float) -> None:
    """From any feasible start the guardian stays in its closed sector, inputs stay in U."""
    rng = np.random.default_rng(seed)
    lim = limits(up, 1.0, norm)
    A = sector(rng.uniform(0, 2 * math.pi), width)
    tube = SectorTube(A, lim, TubeSettings(horizon=int(rng.integers(1, 12))))
    # a start deep enough in the sector, at a random distance
    mid = -(A[0] + A[1])
    mid /= np.hypot(*mid)
    x = mid * rng.uniform(20, 120) + rng.normal(size=2)
    if np.any(A @ x > 0):
        x = mid * 50
    tube.reset(x)
    for _ in range(150):
        step = tube.control(x)
        assert lim.pursuer.contains(step.u)
        x = x + step.u + adversary(rng, A, x, lim.evader, kind)
        assert np.all(A @ x <= 0.0), (A @ x, tube.mode)
    assert tube.failures == 0


@pytest.mark.parametrize("norm", ["inf", "2"])
@pytest.mark.parametrize("up", [1.0, 1.1])
def test_extreme_point_every_step_never_fails(norm: str, up: float) -> None:
    """Requirement (a): W's worst extreme point every step, for 2000 steps."""
    rng = np.random.default_rng(1)
    lim = limits(up, 1.0, norm)
    A = sector(0.3, math.pi / 2)
    tube = SectorTube(A, lim, TubeSettings())
    x = np.array([60.0, 50.0])
    tube.reset(x)
    sources: dict[str, int] = {}
    for _ in range(2000):
        step = tube.control(x)
        sources[step.source] = sources.get(step.source, 0) + 1
        assert not step.failed
        assert lim.pursuer.contains(step.u)
        x = x + step.u + adversary(rng, A, x, lim.evader, "worst")
        assert np.all(A @ x <= 0.0)
    assert tube.failures == 0
    assert sources.get("qp", 0) > 0


def test_equal_speeds_use_hold_mode_with_zero_nominal_input() -> None:
    """Remark of Sec. IV-B: u_p = u_e gives v == 0, only the ancillary z - x acts."""
    lim = limits(1.0, 1.0, "inf")
    tube = SectorTube(sector(0.0, math.pi / 2), lim, TubeSettings())
    assert tube.mode == "hold"
    x = np.array([30.0, 40.0])
    step = tube.reset(x)
    np.testing.assert_array_equal(step.v0, 0.0)
    plan = tube.plan
    assert plan is not None
    np.testing.assert_array_equal(plan[1], 0.0)


def test_slower_pursuer_is_rejected() -> None:
    with pytest.raises(ValidationError, match=r"pursuer_speed=0\.9"):
        SectorTube(sector(0.0, 1.0), limits(0.9, 1.0, "inf"), TubeSettings())


def test_start_at_the_apex_is_infeasible() -> None:
    # sector {y >= |x|}: X_bar = {y >= |x| + 2} (box W, support sqrt(2) per face)
    tube = SectorTube(sector(math.pi / 4, math.pi / 2), limits(1.1, 1.0, "inf"), TubeSettings())
    with pytest.raises(InfeasibleError, match="apex"):
        tube.reset(np.array([0.0, 0.5]))
    tube.reset(np.array([0.0, 1.0 + 1e-6]))  # box(x0, 1) just reaches the apex (0, 2)


def reference_solution(tube: SectorTube, x: np.ndarray) -> np.ndarray:
    """The same condensed QP through quadprog (Goldfarb-Idnani), independently."""
    H, f, A, bup, blo, _ = tube.qp_matrices(x)
    n = H.shape[0]
    G = np.vstack([np.eye(n), A])
    rows, rhs = [], []
    for i in range(G.shape[0]):
        if np.isfinite(bup[i]):
            rows.append(-G[i])
            rhs.append(-bup[i])
        if np.isfinite(blo[i]):
            rows.append(G[i])
            rhs.append(blo[i])
    C = np.array(rows).T
    y = quadprog.solve_qp(H, -f, C, np.array(rhs), 0)[0]
    return y


@pytest.mark.slow
@pytest.mark.parametrize("norm", ["inf", "2"])
@pytest.mark.parametrize("horizon", [1, 5, 10, 20])
def test_agrees_with_reference_solver(norm: str, horizon: int) -> None:
    rng = np.random.default_rng(horizon)
    lim = limits(1.1, 1.0, norm)
    A = sector(0.7, 1.4)
    tube = SectorTube(A, lim, TubeSettings(horizon=horizon))
    x = np.array([10.0, 40.0])
    tube.reset(x)
    for _ in range(200):
        step = tube.control(x)
        y = reference_solution(tube, x)
        u_ref = lim.pursuer.project(y[2:4] + y[0:2] - x)
        np.testing.assert_allclose(step.u, u_ref, atol=1e-8, rtol=0)
        x = x + step.u + adversary(rng, A, x, lim.evader, "extreme")


def test_tightened_set_is_pontryagin_difference() -> None:
    """X_bar (+) W is inside X, and points just outside X_bar are not (both norms)."""
    rng = np.random.default_rng(4)
    A = sector(1.0, 1.2)
    for norm in ("inf", "2"):
        W = InputSet(1.0, norm)  # type: ignore[arg-type]
        b = tightened_halfplanes(A, W)
        ext = W.extreme_points(256)
        for _ in range(300):
            z = rng.normal(size=2) * 10
            if np.all(A @ z <= b):
                assert np.all((z + ext) @ A.T <= 1e-12)
        # the support function in closed form: h_W(a) = u_e ||a||_1 (box), u_e ||a||_2 (disk)
        dual = np.abs(A).sum(axis=1) if norm == "inf" else np.hypot(A[:, 0], A[:, 1])
        np.testing.assert_allclose(b, -1.0 * dual, rtol=1e-15, atol=0)
        # on the boundary of X_bar the maximiser of a_0 . w in W (u_e sign(a_0) for the box,
        # u_e a_0 / |a_0| for the disk) reaches the boundary of X, to rounding
        apex = np.linalg.solve(A, b)
        a0 = A[0]
        w_star = np.sign(a0) if norm == "inf" else a0 / np.hypot(a0[0], a0[1])
        assert W.contains(w_star)
        assert abs((apex + w_star) @ a0) <= 1e-13 * (1.0 + np.abs(apex).max())


def test_injected_failures_fall_back_to_shifted_plan() -> None:
    rng = np.random.default_rng(9)
    lim = limits(1.1, 1.0, "inf")
    A = sector(2.0, 1.5)
    tube = SectorTube(A, lim, TubeSettings())
    x = np.array([-30.0, 60.0])
    if np.any(A @ x > 0):
        x = -(A[0] + A[1]) * 40
    tube.reset(x)
    for t in range(300):
        if t % 7 == 3:
            tube.inject_failures(3)
        step = tube.control(x)
        assert lim.pursuer.contains(step.u)
        x = x + step.u + adversary(rng, A, x, lim.evader, "worst")
        assert np.all(A @ x <= 0.0)
    assert tube.failures > 0


def test_law_cache_options_and_counters() -> None:
    lim = limits(1.1, 1.0, "inf")
    A = sector(0.3, math.pi / 2)
    with pytest.raises(ValidationError, match="max_laws"):
        SectorTube(A, lim, TubeSettings(), max_laws=-1)
    tube = SectorTube(A, lim, TubeSettings())
    with pytest.raises(UsageError, match="before reset"):
        tube.control_xy(1.0, 50.0)
    x = np.array([10.0, 60.0])
    tube.reset(x)
    for _ in range(20):
        step = tube.control(x)
        x = x + step.u + np.array([1.0, -1.0])
    stats = tube.law_stats
    assert stats["hits"] + stats["misses"] == 21 and stats["laws"] >= 1
    # a state far outside the law domain is always solved (and agrees with the solver)
    far = -(A[0] + A[1]) * tube.law_domain * 3
    before = tube.law_stats["misses"]
    step = tube.control(far)
    assert tube.law_stats["misses"] == before + 1
    y = reference_solution(tube, far)
    np.testing.assert_allclose(step.u, lim.pursuer.project(y[2:4] + y[0:2] - far), atol=1e-6)


def test_failure_at_the_reset_state_keeps_the_plan_unshifted() -> None:
    """No step has passed at the reset's own state: the plan is valid there as it is."""
    lim = limits(1.1, 1.0, "inf")
    A = sector(0.3, math.pi / 2)
    tube = SectorTube(A, lim, TubeSettings())
    x0 = np.array([5.0, 40.0])
    first = tube.reset(x0)
    tube.inject_failures(1)
    step = tube.control(x0)
    assert step.source == "held" and step.failed and tube.failures == 1
    np.testing.assert_array_equal(step.u, first.u)
    np.testing.assert_array_equal(step.z0, first.z0)
    # one step later a failure shifts the plan (the recursively feasible candidate)
    x1 = x0 + step.u + np.array([1.0, 1.0])
    tube.inject_failures(1)
    nxt = tube.control(x1)
    assert nxt.source == "shifted" and nxt.failed and tube.failures == 2
    np.testing.assert_allclose(nxt.z0, first.z0 + first.v0, atol=1e-12)
    assert np.all(A @ (x1 + nxt.u + np.array([-1.0, 1.0])) <= 0.0)


class _RaisingModel:
    def update(self, **kwargs: object) -> None:
        raise RuntimeError("solver crashed")

    def solve(self) -> None:
        raise RuntimeError("solver crashed")


def test_solver_exception_is_a_counted_failure_with_fallback(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import encircle.tube.controller

    monkeypatch.setattr(encircle.tube.controller, "FALLBACK_SOLVER", None)  # DAQP alone
    lim = limits(1.1, 1.0, "2")
    A = sector(0.3, math.pi / 2)
    tube = SectorTube(A, lim, TubeSettings(), max_laws=0)
    x = np.array([5.0, 40.0])
    tube.reset(x)
    x = x + tube.control(x).u + np.array([0.6, 0.6])
    tube._backend.inner._model = _RaisingModel()  # type: ignore[attr-defined]
    step = tube.control(x)
    assert step.source == "shifted" and step.failed and tube.failures == 1
    assert lim.pursuer.contains(step.u)
    assert tube.control(x + step.u).source == "qp"  # the workspace is rebuilt


@pytest.mark.parametrize("formulation", ["paper", "first-step"])
@pytest.mark.parametrize("norm", ["inf", "2"])
@pytest.mark.parametrize("up", [1.0, 1.1])
def test_plan_has_the_formulation_s_shape_and_starts_at_the_input(
    formulation: str, norm: str, up: float
) -> None:
    """``plan`` (it raised for first-step tubes with room): ``K + 1`` nominal states for
    the paper's formulation and ``K`` for first-step, chained by the inputs ``v``, inside
    the tightened sector, and for first-step its head is the state the input leads to
    (``u = z_1 - x``, eq. rtmpc_ctrl_law in the first-step form)."""
    lim = limits(up, 1.0, norm)
    A = sector(0.3, 1.2)
    tube = SectorTube(A, lim, TubeSettings(horizon=6), formulation=formulation)  # type: ignore[arg-type]
    assert tube.plan is None
    x = np.array([40.0 * math.cos(0.9), 40.0 * math.sin(0.9)])
    tube.reset(x)
    step = tube.control(x)
    got = tube.plan
    assert got is not None
    z, v = got
    K = 6 if formulation == "paper" else 5
    assert z.shape == (K + 1, 2) and v.shape == (K, 2)
    np.testing.assert_allclose(np.diff(z, axis=0), v, rtol=0, atol=1e-12)
    Ab, bb = tube.tightened_state_set()
    assert np.all(z[1:] @ Ab.T <= bb + 1e-9)
    if formulation == "first-step":
        np.testing.assert_allclose(z[0] - x, step.u, rtol=0, atol=1e-9)
