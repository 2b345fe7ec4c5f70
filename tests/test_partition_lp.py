"""The direct HiGHS call of the re-partition LPs (issue 14) and the cached boundaries.

``_highs_lp`` must give *bit for bit* what ``scipy.optimize.linprog(method="highs")`` gives
on the same LP (the episodes' trajectories depend on it); it is checked against linprog
itself, an independent code path (scipy's input parsing, matrix conversion and answer
check), on the LPs of :func:`centred_partition`, :func:`heading_partition` and
:func:`target_partition`, on feasible, infeasible and unbounded problems.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import linprog

from encircle.errors import NoEGPError
from encircle.geometry import TWO_PI
from encircle.partition import (
    AnglePartition,
    _boundary_rows,
    _highs_lp,
    centred_partition,
    heading_partition,
    target_partition,
)


def _reference(
    cost: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    tol: float | None,
) -> tuple[int, np.ndarray | None, float | None]:
    bounds = [
        (None if math.isinf(lo) else lo, None if math.isinf(hi) else hi)
        for lo, hi in zip(lower.tolist(), upper.tolist(), strict=True)
    ]
    options = {} if tol is None else {"primal_feasibility_tolerance": tol}
    res = linprog(cost, A_ub=A, b_ub=b, bounds=bounds, method="highs", options=options)
    return int(res.status), res.x, None if res.fun is None else float(res.fun)


def _assert_same(got: tuple, want: tuple) -> None:
    status, x, fun = got
    want_status, want_x, want_fun = want
    assert (status == 0) == (want_status == 0)
    if status == 0:
        assert x is not None and want_x is not None
        assert x.tobytes() == np.asarray(want_x, dtype=float).tobytes()
        assert fun == want_fun


@pytest.mark.parametrize("tol", [None, 1e-10])
def test_highs_lp_is_linprog_bit_for_bit_on_the_boundary_lps(tol: float | None) -> None:
    rng = np.random.default_rng(14)
    for _ in range(150):
        cost, A, b, lower, upper = _boundary_lp(rng)
        _assert_same(
            _highs_lp(cost, A, b, lower, upper, tol), _reference(cost, A, b, lower, upper, tol)
        )


def test_highs_lp_reports_infeasible_and_unbounded_as_linprog() -> None:
    A = np.array([[1.0, 0.0], [-1.0, 0.0]])
    inf = np.full(2, math.inf)
    # x0 <= -1 and x0 >= 1: infeasible
    got = _highs_lp(np.array([1.0, 0.0]), A, np.array([-1.0, -1.0]), -inf, inf)
    assert got[0] != 0 and got[1] is None
    assert _reference(np.array([1.0, 0.0]), A, np.array([-1.0, -1.0]), -inf, inf, None)[0] != 0
    # min -x1 with x1 free: unbounded
    got = _highs_lp(np.array([0.0, -1.0]), A, np.array([1.0, 1.0]), -inf, inf)
    assert got[0] != 0 and got[1] is None
    # a known optimum: max x0 + x1 over the unit box corner
    st, x, fun = _highs_lp(
        np.array([-1.0, -1.0]), np.eye(2), np.array([1.0, 2.0]), np.zeros(2), inf
    )
    assert st == 0 and x is not None and x.tolist() == [1.0, 2.0] and fun == -3.0


def test_partitions_from_the_direct_call_have_the_lp_optimum() -> None:
    """The partitions built on the direct call are the LPs' optima: the centred one's
    smallest clearance equals linprog's optimum; heading and target partitions keep
    Theorem 1 and their guardians, and the target one's shortfall is the independent
    recomputation from its boundaries."""
    rng = np.random.default_rng(5)
    headings = 0
    for _ in range(30):
        M = int(rng.integers(4, 7))
        a = np.sort(rng.uniform(0.0, TWO_PI, M))
        gaps = np.diff(np.concatenate([a, [a[0] + TWO_PI]]))
        if gaps.max() >= math.pi - 1e-3:
            continue
        part = centred_partition(a)
        n = M + 1
        rows, rhs = _boundary_rows(a, n)
        cost = np.zeros(n)
        cost[M] = -1.0
        res = linprog(
            cost,
            A_ub=np.array(rows),
            b_ub=np.array(rhs),
            bounds=[(None, None)] * M + [(0.0, math.pi)],
            method="highs",
        )
        phi = np.asarray(res.x[:M])
        assert part.start == float(phi[0])
        w = np.diff(np.concatenate([phi, [phi[0] + TWO_PI]]))
        assert part.widths.tolist() == (w * (TWO_PI / w.sum())).tolist()
        try:
            hp, _ = heading_partition(a, float(rng.uniform(0, TWO_PI)), 0)
        except NoEGPError:
            pass
        else:
            assert hp.is_encirclement_guaranteed()
            headings += 1
        tau = a + rng.uniform(-0.3, 0.3, M)
        beta = rng.uniform(0.0, 0.2, M)
        tp, short = target_partition(a, tau, beta)
        assert tp.is_encirclement_guaranteed()
        unit = np.column_stack([np.cos(a), np.sin(a)])
        assert tp.sector_of(unit).tolist() == list(range(M))
        phi_u = a - np.mod(a - tp.boundaries, TWO_PI)
        ends = np.append(phi_u[1:], phi_u[0] + TWO_PI)
        t = a + np.array([math.remainder(float(tau[m] - a[m]), TWO_PI) for m in range(M)])
        want = np.sum(np.maximum(0, phi_u + beta - t) + np.maximum(0, t + beta - ends))
        assert short == pytest.approx(float(want), abs=1e-12)
    assert headings >= 3


def test_boundaries_are_computed_once_and_handed_out_as_copies() -> None:
    widths = np.array([1.0, 2.0, 1.5, TWO_PI - 4.5])
    part = AnglePartition(0.25, widths)
    want = [0.25, 0.25 + 1.0, 0.25 + (1.0 + 2.0), 0.25 + (1.0 + 2.0 + 1.5)]
    phi = part.boundaries
    assert phi.tolist() == want
    phi += 1.0  # a caller's array: the partition does not change
    assert part.boundaries.tolist() == want
    assert part.halfplanes(1)[0].tolist() == [math.sin(1.25), -math.cos(1.25)]


def test_importing_encircle_does_not_import_scipy_optimize() -> None:
    """scipy.optimize costs more than the rest of a worker's start-up: imported lazily."""
    code = "import sys, encircle; sys.exit('scipy.optimize' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_the_public_wrapper_takes_over_when_the_private_bindings_fail(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Another scipy whose private HiGHS bindings differ: ``_highs_lp`` falls back to
    ``linprog`` for good and the re-partitions give linprog's own answer."""
    import encircle.partition as P

    def broken(*args: object) -> None:
        raise AttributeError("no such binding")

    deg = math.pi / 180
    alpha = np.array([5.86, 16.15, 95.15, 186.52]) * deg
    tau = np.array([5.0, 15.73, 95.19, 190.98]) * deg
    beta = np.array([1.08, 0.55, 0.56, 5.57]) * deg
    w = np.array([65.88, 128.47, 126.76, 12.78])
    direct, short = target_partition(alpha, tau, beta, w)
    monkeypatch.setattr(P, "_highs_direct", broken)
    monkeypatch.setattr(P, "_HIGHS_DIRECT", True)
    fallback, short2 = target_partition(alpha, tau, beta, w)
    assert P._HIGHS_DIRECT is False
    np.testing.assert_array_equal(fallback.boundaries, direct.boundaries)
    assert short2 == short


def _boundary_lp(rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """A random heading-partition LP (feasible or not): the boundary rows, a heading row
    (the LP of heading_partition) and a random objective."""
    M = int(rng.integers(4, 9))
    a = np.sort(rng.uniform(0.0, TWO_PI, M))
    n = M + 2
    rows, rhs = _boundary_rows(a, n)
    r = np.zeros(n)
    r[0], r[M + 1] = 1.0, 1.0
    rows.append(r)
    rhs.append(float(a[0]) + float(rng.uniform(-0.5, 0.5)))
    cost = np.zeros(n)
    cost[M], cost[M + 1] = -1.0, -float(rng.uniform(0.0, 3.0))
    lower = np.full(n, -math.inf)
    upper = np.full(n, math.inf)
    lower[M], upper[M] = 0.0, math.pi
    lower[M + 1], upper[M + 1] = 0.0, float(rng.uniform(0.1, 1.5))
    return cost, np.array(rows), np.array(rhs), lower, upper


def _solve_all(lps: list[tuple[np.ndarray, ...]], order: list[int]) -> dict[int, tuple]:
    return {i: _highs_lp(*lps[i]) for i in order}


def test_the_kept_highs_instance_answers_as_a_fresh_one_in_any_order() -> None:
    """Each thread keeps one HiGHS instance and clears its model between LPs: the answers
    are linprog's (a fresh solver each time), bit for bit, whatever came before (other
    LPs, an infeasible or unbounded one), in another thread and in a forked child."""
    import concurrent.futures
    import multiprocessing

    rng = np.random.default_rng(41)
    lps = [_boundary_lp(rng) for _ in range(60)]
    inf2 = np.full(2, math.inf)
    A2 = np.array([[1.0, 0.0], [-1.0, 0.0]])
    lps.append((np.array([1.0, 0.0]), A2, np.array([-1.0, -1.0]), -inf2, inf2))  # infeasible
    lps.append((np.array([0.0, -1.0]), A2, np.array([1.0, 1.0]), -inf2, inf2))  # unbounded
    want = [_reference(*lp, None) for lp in lps]
    assert sum(w[0] == 0 for w in want) > 20 and sum(w[0] != 0 for w in want) > 2
    order = list(range(len(lps)))
    for perm in (order, order[::-1], rng.permutation(len(lps)).tolist()):
        for i, got in _solve_all(lps, perm).items():
            _assert_same(got, want[i])
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        runs = [pool.submit(_solve_all, lps, p) for p in (order, order[::-1])]
        for run in runs:
            for i, got in run.result().items():
                _assert_same(got, want[i])
    if "fork" in multiprocessing.get_all_start_methods():
        with multiprocessing.get_context("fork").Pool(1) as pool:
            for i, got in pool.apply(_solve_all, (lps, order[::-1])).items():
                _assert_same(got, want[i])
