"""The cold-reset fast paths of EGPTubeMPC give the bits of the code they replace.

* :func:`encircle.partition._highs_direct` forms the LP's columns, bounds and answer check
  on floats: the same answer as ``scipy.optimize.linprog`` (an independent code path) and
  as the previous array formulation, bit for bit, on many LPs; LPs above
  ``_FLOAT_LP_ENTRIES`` entries keep an array formulation, with the same answers.
* :class:`~encircle.partition.AnglePartition` forms its boundaries on floats, and
  ``halfplanes`` reads them without a copy: numpy's cumulative sums, the same rows.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import linprog

from encircle import partition
from encircle.partition import (
    _HIGHS_OPTIONS,
    _LINPROG_CHECK_TOL,
    AnglePartition,
    _highs_direct,
    _highs_solver,
)

# -- the HiGHS call on floats ------------------------------------------------------------


def _linprog(cost, A, b, lower, upper, tol):  # type: ignore[no-untyped-def]
    bounds = [
        (None if math.isinf(lo) else lo, None if math.isinf(hi) else hi)
        for lo, hi in zip(lower.tolist(), upper.tolist(), strict=True)
    ]
    options = {} if tol is None else {"primal_feasibility_tolerance": tol}
    res = linprog(cost, A_ub=A, b_ub=b, bounds=bounds, method="highs", options=options)
    return int(res.status), res.x, None if res.fun is None else float(res.fun)


def _highs_arrays(cost, A_ub, b_ub, lower, upper, primal_tol):  # type: ignore[no-untyped-def]
    """The previous array formulation of ``_highs_direct`` (the reference)."""
    from scipy.optimize._highspy import _core as hc

    def hinf(v):  # type: ignore[no-untyped-def]
        out = np.array(v, dtype=float)
        big = np.isinf(out)
        out[big] = np.sign(out[big]) * hc.kHighsInf
        return out

    c = np.ascontiguousarray(cost, dtype=float)
    A = np.asarray(A_ub, dtype=float)
    m, n = A.shape
    At = A.T
    nz = At != 0.0
    cols, rows = np.nonzero(nz)
    start = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(np.count_nonzero(nz, axis=1), out=start[1:])
    inf = hc.kHighsInf
    lb, ub, rhs = hinf(lower), hinf(upper), hinf(b_ub)
    lp = hc.HighsLp()
    lp.num_col_ = n
    lp.num_row_ = m
    lp.a_matrix_.num_col_ = n
    lp.a_matrix_.num_row_ = m
    lp.a_matrix_.format_ = hc.MatrixFormat.kColwise
    lp.col_cost_ = c
    lp.col_lower_ = lb
    lp.col_upper_ = ub
    lp.row_lower_ = np.full(m, -inf)
    lp.row_upper_ = rhs
    lp.a_matrix_.start_ = start
    lp.a_matrix_.index_ = rows.astype(np.int32)
    lp.a_matrix_.value_ = At[cols, rows]
    _highs_direct(c, A, b_ub, lower, upper, primal_tol)  # makes the option set
    highs = _highs_solver(hc)
    highs.passOptions(_HIGHS_OPTIONS[primal_tol])
    highs.passModel(lp)
    highs.run()
    if highs.getModelStatus() != hc.HighsModelStatus.kOptimal:
        return 2, None, None
    fun = float(highs.getInfo().objective_function_value)
    sol = highs.getSolution()
    x = np.array(sol.col_value)
    slack = rhs - np.asarray(sol.row_value)
    tol = _LINPROG_CHECK_TOL
    if (
        np.isnan(x).any()
        or np.isnan(slack).any()
        or not np.all((x >= lower - tol) & (x <= upper + tol))
        or (slack < -tol).any()
    ):
        return 4, None, None
    return 0, x, fun


def _random_lp(rng: np.random.Generator) -> tuple:
    n = int(rng.integers(1, 7))
    m = int(rng.integers(1, 13))
    A = rng.normal(size=(m, n))
    A[rng.uniform(size=(m, n)) < 0.4] = 0.0
    A[rng.uniform(size=(m, n)) < 0.05] = -0.0
    b = rng.normal(size=m) * 3 + 1
    lower = np.where(rng.uniform(size=n) < 0.3, -math.inf, -rng.uniform(0, 5, size=n))
    upper = np.where(rng.uniform(size=n) < 0.3, math.inf, rng.uniform(0, 5, size=n))
    cost = rng.normal(size=n)
    return cost, A, b, lower, upper


@pytest.mark.parametrize("tol", [None, 1e-10])
def test_highs_direct_on_floats_is_the_array_formulation_and_linprog(tol: float | None) -> None:
    rng = np.random.default_rng(7 if tol is None else 8)
    optimal = 0
    for _ in range(300):
        cost, A, b, lower, upper = _random_lp(rng)
        got = _highs_direct(cost, A, b, lower, upper, tol)
        for want in (
            _highs_arrays(cost, A, b, lower, upper, tol),
            _linprog(cost, A, b, lower, upper, tol),
        ):
            assert (got[0] == 0) == (want[0] == 0)
            if got[0] == 0:
                assert got[1] is not None and want[1] is not None
                assert got[1].tobytes() == np.asarray(want[1], dtype=float).tobytes()
                assert got[2] == want[2]
        optimal += got[0] == 0
    assert optimal > 50  # the comparison saw many solutions, not only refusals


def test_large_lps_take_the_array_path_with_the_same_answers(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    rng = np.random.default_rng(9)
    lps = [_random_lp(rng) for _ in range(150)]
    floats = [_highs_direct(*lp, None) for lp in lps]
    monkeypatch.setattr(partition, "_FLOAT_LP_ENTRIES", 0)  # every LP is "large" now
    arrays = [_highs_direct(*lp, None) for lp in lps]
    solved = 0
    for f, a in zip(floats, arrays, strict=True):
        assert f[0] == a[0]
        if f[0] == 0:
            assert f[1] is not None and a[1] is not None
            assert f[1].tobytes() == a[1].tobytes() and f[2] == a[2]
            solved += 1
    assert solved > 20


# -- the partition's boundaries on floats -------------------------------------------------


def test_partition_boundaries_on_floats_are_numpys() -> None:
    rng = np.random.default_rng(11)
    for _ in range(2000):
        M = int(rng.integers(1, 30))
        w = rng.uniform(0.01, 1.0, size=M)
        w = w * (2 * math.pi / w.sum())
        start = float(rng.choice([-0.0, 0.0, rng.normal() * 10]))
        part = AnglePartition(start, w)
        want = start + np.concatenate([[0.0], np.cumsum(part.widths[:-1])])
        assert part.boundaries.tobytes() == want.tobytes()
        assert not part._phi.flags.writeable
        for m in range(M):
            if part.widths[m] <= math.pi:
                phi_s = float(part.boundaries[m])
                phi_e = phi_s + float(part.widths[m])
                want_A = np.array(
                    [[math.sin(phi_s), -math.cos(phi_s)], [-math.sin(phi_e), math.cos(phi_e)]]
                )
                assert part.halfplanes(m).tobytes() == want_A.tobytes()
