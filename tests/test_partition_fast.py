"""Algorithm 1's float paths (issue 14) give the array formulation's answers, bit for bit.

:func:`~encircle.partition.choose_subset`, :func:`~encircle.partition.solve_egp_qp`,
:meth:`~encircle.partition.AnglePartition.sector_of` and Theorem 1's test work on Python
floats where numpy's per-call cost dominated (a handful of angles). Each is compared here
with the array formulation written out (numpy ``searchsorted``/``where``/``sort`` on the
candidate table, the QP's bounds as array expressions, ``np.cumsum`` and ``searchsorted``
for the sectors) on random, regular (tied), near-critical and degenerate configurations:
the same subsets, the same QP answers, the same sectors, the same EGPs.
"""

from __future__ import annotations

import math

import daqp
import numpy as np
import pytest

from encircle.errors import ValidationError
from encircle.geometry import TWO_PI, angles, geom_tol, wrap_angle
from encircle.partition import (
    _EGP_PRIMAL_TOL,
    ANGLE_MARGIN,
    AnglePartition,
    _find_egp,
    _score,
    _theorem1,
    _valid,
    choose_subset,
    find_egp,
    solve_egp_qp,
    theorem1_holds,
)


def _subset_arrays(alphas: np.ndarray, M: int, margin: float) -> np.ndarray | None:
    """Step 1 of :func:`choose_subset` as array code (None: no anchored candidate valid)."""
    a_all = wrap_angle(alphas)
    n = a_all.size
    order = np.argsort(a_all, kind="stable")
    a = a_all[order]
    ext = np.concatenate([a - TWO_PI, a, a + TWO_PI])
    ext_idx = np.concatenate([np.arange(n)] * 3)
    targets = a[:, None] + (TWO_PI / M) * np.arange(M)[None, :]
    pos = np.clip(np.searchsorted(ext, targets), 1, ext.size - 1)
    left, right = ext[pos - 1], ext[pos]
    pick = np.where(targets - left <= right - targets, pos - 1, pos)
    pick[:, 0] = n + np.arange(n)
    sel_sorted = np.sort(ext_idx[pick], axis=1)
    distinct = np.all(np.diff(sel_sorted, axis=1) > 0, axis=1)
    sel_ang = a[sel_sorted]
    ok = distinct & _valid(sel_ang, margin)
    if not np.any(ok):
        return None
    best = int(np.argmin(np.where(ok, _score(sel_ang, M), np.inf)))
    return np.asarray(order[sel_sorted[best]], dtype=np.intp)


def _egp_qp_arrays(alphas: np.ndarray, margin: float) -> tuple[str, float, bytes]:
    """eq. (ERPQP) built and verified by array expressions: (status, start, widths bytes)."""
    a = np.sort(wrap_angle(alphas))
    M = a.size
    g = np.diff(np.concatenate([a, a[:1] + TWO_PI]))
    if not (np.all(g >= 2 * margin) and np.all(g <= math.pi - 2 * margin)):
        return "infeasible", math.nan, b""
    n = M + 1
    H = 2.0 * np.eye(n)
    f = np.concatenate([[0.0], np.full(M, -2.0 * TWO_PI / M)])
    A = np.zeros((2 * M, n))
    A[: M - 1, 0] = 1.0
    A[: M - 1, 1:] = np.tri(M - 1, M)
    m = np.arange(M)
    A[M - 1 + m, 1 + m] = 1.0
    A[M - 1 + m, 1 + (m + 1) % M] = 1.0
    A[2 * M - 1, 1:] = 1.0
    lo = np.concatenate([a[:-1] + margin, np.full(M, -np.inf), [TWO_PI]])
    hi = np.concatenate([a[1:] - margin, np.full(M, math.pi), [TWO_PI]])
    b_lo = np.concatenate([[a[-1] - TWO_PI + margin], np.full(M, margin), lo])
    b_hi = np.concatenate([[a[0] - margin], np.full(M, math.pi), hi])
    sense = np.zeros(b_lo.size, dtype=np.int32)
    sense[-1] = 5
    x, _, exitflag, _ = daqp.solve(H, f, A, b_hi, b_lo, sense, primal_tol=_EGP_PRIMAL_TOL)
    if exitflag < 1:
        return "solver-failure", math.nan, b""
    w = np.asarray(x[1:], dtype=float)
    w = w * (TWO_PI / w.sum())
    part = AnglePartition(float(x[0]), w)
    theorem1 = bool(np.all(w + np.roll(w, -1) <= math.pi + 1e-9))
    if not (theorem1 and np.array_equal(_sectors_arrays(part, np.cos(a), np.sin(a)), np.arange(M))):
        return "solver-failure", math.nan, b""
    return "optimal", part.start, part.widths.tobytes()


def _sectors_arrays(part: AnglePartition, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``sector_of`` of the offsets ``(x, y)`` by ``cumsum`` and ``searchsorted``."""
    d = np.column_stack([x, y])
    rel = wrap_angle(angles(d) - part.start)
    edges = np.concatenate([[0.0], np.cumsum(part.widths)])
    idx = np.clip(np.searchsorted(edges, rel, side="right") - 1, 0, part.n_sectors - 1)
    return np.where((d[:, 0] == 0.0) & (d[:, 1] == 0.0), -1, idx)


def _configurations(seed: int, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        n = int(rng.integers(4, 12))
        kind = k % 5
        if kind == 0:
            P = rng.uniform(-60, 60, size=(n, 2))
        elif kind == 1:  # a regular polygon: tied candidates and scores
            ang = 2 * np.pi * np.arange(n) / n + (rng.normal(0, 1e-3, n) if k % 2 else 0.0)
            P = 30 * np.column_stack([np.cos(ang), np.sin(ang)])
        elif kind == 2:  # a gap near pi: near-critical feasibility
            ang = np.sort(rng.uniform(0, np.pi + 0.01, n))
            P = rng.uniform(5, 50, (n, 1)) * np.column_stack([np.cos(ang), np.sin(ang)])
        elif kind == 3:  # a small grid: duplicate directions, a pursuer on the evader
            P = rng.integers(-3, 4, size=(n, 2)).astype(float)
        else:
            P = rng.uniform(-1e6, 1e6, size=(n, 2)) * 10.0 ** int(rng.integers(-6, 3))
        e = rng.uniform(-1, 1, 2) if k % 3 == 0 else np.zeros(2)
        out.append((P, e))
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_subset_and_qp_are_the_array_formulation(seed: int) -> None:
    checked = found = 0
    for P, e in _configurations(seed, 400):
        d = P - e
        alpha = angles(d[np.hypot(d[:, 0], d[:, 1]) > geom_tol(P, e)])
        for M in sorted({4, 5, min(alpha.size, 8)}):
            if alpha.size < M:
                continue
            for margin in (ANGLE_MARGIN, 0.05):
                want = _subset_arrays(alpha, M, margin)
                got = choose_subset(alpha, M, margin)
                if want is not None:
                    assert got is not None and got.dtype == np.intp
                    assert got.tolist() == want.tolist()
                    # any order of the same angles: the QP sorts them
                    sel = alpha[got][::-1]
                    res = solve_egp_qp(sel, margin)
                    status, start, widths = _egp_qp_arrays(sel, margin)
                    assert res.status == status
                    if res.partition is not None:
                        assert res.partition.start == start
                        assert res.partition.widths.tobytes() == widths
                        found += 1
                checked += 1
    assert checked > 1000 and found > 300


@pytest.mark.parametrize("seed", [2, 3])
def test_find_egp_orders_the_pursuers_by_the_array_sectors(seed: int) -> None:
    found = 0
    for P, e in _configurations(seed, 300):
        for M in (4, 5):
            if P.shape[0] < M:
                continue
            egp = _find_egp(P, e, M, ANGLE_MARGIN)
            if not egp.exists:
                continue
            found += 1
            assert egp.partition is not None
            d = P[egp.pursuers] - e
            assert _sectors_arrays(egp.partition, d[:, 0], d[:, 1]).tolist() == list(range(M))
            # the public entry point (memoised) gives the same
            again = find_egp(P, e, M)
            assert again.pursuers.tolist() == egp.pursuers.tolist()
            assert again.widths.tobytes() == egp.widths.tobytes()
    assert found > 100


def test_sector_of_is_cumsum_and_searchsorted() -> None:
    rng = np.random.default_rng(7)
    for _ in range(300):
        M = int(rng.integers(1, 9))
        w = rng.uniform(0.05, 1.0, M)
        w = w * (TWO_PI / w.sum())
        part = AnglePartition(float(rng.uniform(-10, 10)), w)
        pts = rng.normal(size=(20, 2)) * 10.0 ** float(rng.uniform(-3, 3))
        pts[0] = 0.0  # the origin: no sector
        # points exactly on the boundary rays (the half-open convention decides them)
        phi = part.boundaries
        pts[1 : 1 + min(M, 8)] = np.column_stack([np.cos(phi), np.sin(phi)])[:8]
        want = _sectors_arrays(part, pts[:, 0], pts[:, 1])
        got = part.sector_of(pts)
        assert got.dtype == np.intp and got.tolist() == want.tolist()
        o = rng.normal(size=2)
        want_o = _sectors_arrays(part, pts[:, 0] - o[0], pts[:, 1] - o[1])
        assert part.sector_of(pts, o).tolist() == want_o.tolist()


def test_theorem1_on_floats_is_the_array_test() -> None:
    rng = np.random.default_rng(8)
    checked = 0
    for _ in range(2000):
        M = int(rng.integers(2, 9))
        w = rng.uniform(0.0, 2.0, M)
        if rng.random() < 0.3:  # pairs exactly at pi, and a hair above
            w[0] = math.pi - w[1]
            w[1] = np.nextafter(w[1], 10.0) if rng.random() < 0.5 else w[1]
        tol = float(rng.choice([0.0, 1e-9]))
        want = bool(np.all(w + np.roll(w, -1) <= math.pi + tol))
        # theorem1_holds takes partitions only (widths summing to 2*pi); its float test
        # is _theorem1, checked here on any widths
        assert _theorem1(w.tolist(), tol) is want
        if abs(float(w.sum()) - TWO_PI) <= 1e-9:
            assert theorem1_holds(w, tol) is want
            checked += 1
        scaled = w * (TWO_PI / float(w.sum()))
        if abs(float(scaled.sum()) - TWO_PI) <= 1e-9:
            want_s = bool(np.all(scaled + np.roll(scaled, -1) <= math.pi + tol))
            assert theorem1_holds(scaled, tol) is want_s
            checked += 1
    assert checked > 1000


def test_choose_subset_rejects_non_finite_angles() -> None:
    with pytest.raises(ValidationError, match="alphas must be finite"):
        choose_subset([0.0, 1.0, math.nan, 3.0, 4.5], 4)
    with pytest.raises(ValidationError, match="alphas must be finite"):
        choose_subset([0.0, 1.0, math.inf, 3.0, 4.5], 4)


def test_solve_egp_qp_refuses_non_finite_angles() -> None:
    with pytest.raises(ValidationError, match="alphas must be finite"):
        solve_egp_qp([0.0, 1.5, math.nan, 4.5])
