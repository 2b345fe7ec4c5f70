"""QP backends of the tube: exactness, infeasibility, DAQP's misfires, row scaling, pickling.

Every claim is checked against a computation that shares no code with the backend: quadprog
(Goldfarb-Idnani) and brute-force active-set enumeration for optima, scipy's ``linprog`` on
its own formulation for (in)feasibility, closed forms for margins and multipliers.
"""

from __future__ import annotations

import copy
import itertools
import math
import pickle
from collections.abc import Iterator
from fractions import Fraction
from typing import Any

import numpy as np
import pytest
import quadprog
from scipy.optimize import linprog

import encircle
from encircle import InputSet, Limits, TubeSettings
from encircle.errors import RegistryError, ValidationError
from encircle.partition import AnglePartition
from encircle.tube import SectorTube
from encircle.tube.solvers import (
    FALLBACK_SOLVER,
    SOLVERS,
    CertifiedBackend,
    QPBackend,
    ScaledBackend,
    make_backend,
    scale_rows,
)
from encircle.tube.solvers.daqp_ import DAQPBackend
from encircle.tube.solvers.highs_ import HiGHSBackend
from encircle.tube.solvers.scaling import MarginLP, feasibility_margin

TOL = 1e-10  # the tube's primal tolerance
SEEDS = {("inf", 1.1): 1, ("inf", 1.0): 2, ("2", 1.1): 3, ("2", 1.0): 4}
QP = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]


# -- independent references ---------------------------------------------------------------
def rows(A: np.ndarray, ns: int) -> np.ndarray:
    return np.vstack([np.eye(ns, A.shape[1]), A])


def quadprog_solve(H, f, A, bu, bl, ns) -> np.ndarray | None:
    """The optimum by quadprog, or None when it reports the constraints inconsistent."""
    G = rows(A, ns)
    iu, il = np.flatnonzero(np.isfinite(bu)), np.flatnonzero(np.isfinite(bl))
    C = np.vstack([-G[iu], G[il]]).T
    b = np.concatenate([-bu[iu], bl[il]])
    try:
        return quadprog.solve_qp(H, -f, C, b)[0]
    except ValueError:
        return None


def linprog_margin(A, bu, bl, ns) -> float:
    """max t s.t. every row holds with slack t (rows of unit 2-norm), by scipy's linprog.

    Written independently of MarginLP: inequality form ``[g, 1] (y, t) <= b`` for every
    finite side, ``t`` capped at 10.
    """
    G = rows(A, ns)
    G = G / np.linalg.norm(G, axis=1)[:, None]
    scale = np.linalg.norm(rows(A, ns), axis=1)
    iu, il = np.isfinite(bu), np.isfinite(bl)
    A_ub = np.vstack([np.c_[G[iu], np.ones(iu.sum())], np.c_[-G[il], np.ones(il.sum())]])
    b_ub = np.concatenate([bu[iu] / scale[iu], -bl[il] / scale[il]])
    n = G.shape[1]
    c = np.r_[np.zeros(n), -1.0]
    res = linprog(
        c,
        A_ub=A_ub,
        b_ub=b_ub,
        bounds=[(None, None)] * n + [(None, 10.0)],
        method="highs",
        options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10},
    )
    assert res.status == 0, res.message
    return float(-res.fun)


def kkt_residual(H, f, A, bu, bl, ns, y, lam) -> dict[str, float]:
    """Stationarity, primal violation, complementarity and sign of ``lam`` (signed: + upper)."""
    G = rows(A, ns)
    g = G @ y
    with np.errstate(invalid="ignore"):
        viol = max(np.max(g - bu), np.max(bl - g), 0.0)
        comp_u = np.where(lam > 0, lam * (bu - g), 0.0)
        comp_l = np.where(lam < 0, -lam * (g - bl), 0.0)
    return {
        "stat": float(np.max(np.abs(H @ y + f + G.T @ lam))),
        "viol": float(viol),
        "comp": float(max(np.max(np.abs(comp_u)), np.max(np.abs(comp_l)))),
    }


def exact_qp(H, f, A, bu, bl, ns) -> tuple[list[Fraction], Fraction] | None:
    """The exact optimum ``(y, value)`` of a small QP, in rational arithmetic, or None if empty.

    Enumerates every active set of at most ``n`` sides, solves its KKT equations exactly
    (the data's doubles are rationals) and keeps the best feasible point: no rounding, so
    near-parallel faces are no harder than any others.
    """
    G = rows(A, ns)
    n = H.shape[0]
    Hq = [[Fraction(v) for v in r] for r in H]
    fq = [Fraction(v) for v in f]
    Gq = [[Fraction(v) for v in r] for r in G]
    sides = [
        (i, s, Fraction((bu if s > 0 else bl)[i]))
        for i in range(G.shape[0])
        for s in (1, -1)
        if np.isfinite((bu if s > 0 else bl)[i])
    ]
    best: tuple[list[Fraction], Fraction] | None = None
    for k in range(n + 1):
        for act in itertools.combinations(sides, k):
            if len({i for i, _, _ in act}) < k:
                continue
            # [H G_a'; G_a 0] (y, mu) = (-f, b_a)
            N = n + k
            M = [Hq[r][:] + [Gq[i][r] for i, _, _ in act] + [-fq[r]] for r in range(n)]
            M += [Gq[i][:] + [Fraction(0)] * k + [b] for i, _, b in act]
            if not _gauss(M, N):
                continue
            y = [M[r][N] for r in range(n)]
            g = [sum(Gq[i][j] * y[j] for j in range(n)) for i in range(G.shape[0])]
            if any(g[i] > Fraction(bu[i]) for i in range(len(g)) if np.isfinite(bu[i])):
                continue
            if any(g[i] < Fraction(bl[i]) for i in range(len(g)) if np.isfinite(bl[i])):
                continue
            val = sum(y[r] * Hq[r][c] * y[c] for r in range(n) for c in range(n)) / 2
            val += sum(fq[r] * y[r] for r in range(n))
            if best is None or val < best[1]:
                best = (y, val)
    return best


def _gauss(M: list[list[Fraction]], N: int) -> bool:
    """Gauss-Jordan elimination in place on the augmented N x (N+1) matrix; False if singular."""
    for c in range(N):
        p = next((r for r in range(c, N) if M[r][c] != 0), None)
        if p is None:
            return False
        M[c], M[p] = M[p], M[c]
        piv = M[c][c]
        M[c] = [v / piv for v in M[c]]
        for r in range(N):
            if r != c and M[r][c] != 0:
                fac = M[r][c]
                M[r] = [a - fac * b for a, b in zip(M[r], M[c], strict=True)]
    return True


# -- tube QPs -----------------------------------------------------------------------------
def tube(norm: str, up: float, start: float, widths: np.ndarray, m: int, K: int) -> SectorTube:
    A = AnglePartition(start, widths).halfplanes(m)
    lim = Limits(InputSet(up, norm), InputSet(1.0, norm), 5.0)  # type: ignore[arg-type]
    return SectorTube(A, lim, TubeSettings(horizon=K))


def random_tube_qps(seed: int, norm: str, up: float, count: int) -> Iterator[tuple[QP, float]]:
    """Tube QPs at random states of random sectors, with the linprog margin of each."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        w = rng.uniform(0.3, math.pi - 0.3)
        widths = np.r_[w, np.full(3, (2 * math.pi - w) / 3)]
        t = tube(norm, up, rng.uniform(0, 2 * math.pi), widths, 0, int(rng.integers(1, 9)))
        A = t.A
        mid = -(A[0] + A[1])
        mid /= np.hypot(*mid)
        x = mid * rng.uniform(3, 150) + rng.normal(size=2) * rng.uniform(0, 3)
        H, f, Am, bu, bl, ns = t.qp_matrices(x)
        yield (H, f, Am, bu, bl, ns), linprog_margin(Am, bu, bl, ns)


def backends() -> list[str]:
    return SOLVERS.names()


def fresh(name: str, qp: QP) -> QPBackend:
    H, f, A, _, _, ns = qp
    b = make_backend(name, TOL)
    b.setup(H.copy(), f.copy(), A.copy(), ns)
    return b


# -- the 2-variable family on which DAQP misfires -----------------------------------------
def sliver_qps(count: int, seed: int = 0) -> list[QP]:
    """A box around ``x`` cut by a face ``delta`` rad from one of the box's sides.

    The tube QP's geometry at a guardian ``delta`` from its sector's ray (issue 11), in two
    variables: minimise ``c ||y||^2`` over ``|y - x|_inf <= r`` and ``a . y <= b`` with
    ``a = (-sin delta, -cos delta)``, the face placed so that the feasible set is a sliver
    of width ``w`` under the side ``y_1 <= x_1 + r``; the whole problem rotated by a
    multiple of 90 degrees (the box stays a box).
    """
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        delta = 10 ** rng.uniform(-7, -5)
        w = 10 ** rng.uniform(-8, -6)
        x = np.array([rng.uniform(20, 150), 0.0])
        r = 1.0 + 1e-7
        a = np.array([-math.sin(delta), -math.cos(delta)])
        # the face crosses y_1 = x_1 + r - w at y_0 = x_0 + r (the box's right side)
        p = np.array([x[0] + r, x[1] + r - w])
        b = float(a @ p)
        k = int(rng.integers(4))
        R = np.linalg.matrix_power(np.array([[0.0, -1.0], [1.0, 0.0]]), k)
        xr, ar = R @ x, R @ a
        H = 2 * rng.uniform(1, 30) * np.eye(2)
        bu = np.r_[xr + r, b]
        bl = np.r_[xr - r, -np.inf]
        out.append((H, np.zeros(2), ar[None, :], bu, bl, 2))
    return out


# ==========================================================================================
def test_registry_has_daqp_default_and_highs_fallback() -> None:
    assert encircle.tube.DEFAULT_SOLVER == "daqp" and "daqp" in SOLVERS
    assert FALLBACK_SOLVER == "highs" and FALLBACK_SOLVER in SOLVERS
    assert isinstance(make_backend("highs", TOL), HiGHSBackend)
    with pytest.raises(RegistryError, match=r"unknown QP solver 'nope'.*daqp.*highs"):
        make_backend("nope", TOL)


@pytest.mark.parametrize("name", backends())
@pytest.mark.parametrize("norm", ["inf", "2"])
@pytest.mark.parametrize("up", [1.1, 1.0], ids=["slack", "hold"])
def test_backends_agree_with_quadprog_on_random_tube_qps(name: str, norm: str, up: float) -> None:
    """Optimum to 1e-8 of quadprog's; multipliers that satisfy the KKT conditions."""
    checked = 0
    for qp, margin in random_tube_qps(seed=SEEDS[norm, up], norm=norm, up=up, count=12):
        if margin < 1e-6:  # thin or empty: not the subject of this test
            continue
        res = fresh(name, qp).solve(qp[3], qp[4])
        ref = quadprog_solve(*qp)
        assert ref is not None and res.optimal, (res.status, res.exitflag)
        assert res.y is not None
        np.testing.assert_allclose(res.y, ref, atol=1e-8, rtol=0)
        assert res.lam is not None and res.lam.shape == (qp[3].size,)
        k = kkt_residual(*qp, res.y, res.lam)
        assert k["stat"] <= 1e-7 and k["viol"] <= 1e-9 and k["comp"] <= 1e-6, k
        checked += 1
    assert checked >= 6


@pytest.mark.parametrize("name", backends())
@pytest.mark.parametrize("norm", ["inf", "2"])
@pytest.mark.parametrize("up", [1.1, 1.0], ids=["slack", "hold"])
def test_empty_tube_qps_are_reported_infeasible(name: str, norm: str, up: float) -> None:
    """States beyond the sector's apex: linprog certifies the QP empty; so does the backend."""
    rng = np.random.default_rng(3)
    seen = 0
    for _ in range(6):
        t = tube(norm, up, rng.uniform(0, 2 * math.pi), np.full(4, math.pi / 2), 0, 5)
        mid = -(t.A[0] + t.A[1]) / np.hypot(*(t.A[0] + t.A[1]))
        x = -mid * rng.uniform(5, 50)  # in the opposite cone: no tube can start there
        qp = t.qp_matrices(x)
        assert linprog_margin(qp[2], qp[3], qp[4], qp[5]) < -1.0
        res = fresh(name, qp).solve(qp[3], qp[4])
        assert res.status == "infeasible", (res.status, res.exitflag)
        assert res.y is None
        seen += 1
    assert seen == 6


def test_raw_daqp_misfires_on_the_sliver_and_the_registered_path_does_not() -> None:
    """DAQP says "infeasible" on feasible slivers; the certified path never does."""
    raw_misfires = overturned = 0
    for qp in sliver_qps(40):
        H, f, A, bu, bl, ns = qp
        margin = linprog_margin(A, bu, bl, ns)
        assert margin > 0  # feasible by construction, and linprog agrees
        raw = DAQPBackend(TOL)
        raw.setup(H, f, A.copy(), ns)
        r_raw = raw.solve(bu, bl)
        r = fresh("daqp", qp).solve(bu, bl)
        assert r.status != "infeasible"
        raw_misfires += r_raw.status == "infeasible"
        if r_raw.status == "infeasible":
            assert r.status == "failed" and r.exitflag == r_raw.exitflag
            overturned += 1
        elif r_raw.optimal:  # an answer that was right passes unchanged
            assert r.optimal and r.y is not None and r_raw.y is not None
            np.testing.assert_array_equal(r.y, r_raw.y)
    # the family reproduces the bug (if DAQP is fixed upstream, the certificate is idle)
    assert raw_misfires >= 10 and overturned == raw_misfires


def test_highs_solves_the_slivers_exactly() -> None:
    """The second backend against the exact (rational) optimum: value, point, feasibility."""
    for qp in sliver_qps(15, seed=1):
        H, f, _, bu, bl, _ = qp
        res = fresh("highs", qp).solve(bu, bl)
        assert res.optimal and res.y is not None and res.lam is not None
        ex = exact_qp(*qp)
        assert ex is not None
        y_ex = np.array([float(v) for v in ex[0]])
        value = 0.5 * res.y @ H @ res.y + f @ res.y
        assert abs(value - float(ex[1])) <= 1e-10 * abs(float(ex[1]))
        # the vertex of two faces 1e-5..1e-7 rad apart is ill-conditioned: ~cond * eps * |y|
        np.testing.assert_allclose(res.y, y_ex, atol=1e-6, rtol=0)
        k = kkt_residual(*qp, res.y, res.lam)
        assert k["viol"] <= 1e-10 and k["stat"] <= 1e-6 * max(1, np.abs(res.lam).max()), k


def test_row_scaling_does_not_cure_daqp() -> None:
    """DAQP behind ScaledBackend misfires on the same slivers (it normalises rows itself)."""
    for norm in ("inf", "2"):
        same = []
        for qp in sliver_qps(20, seed=2):
            H, f, A, bu, bl, ns = qp
            plain = DAQPBackend(TOL)
            plain.setup(H, f, A.copy(), ns)
            scaled = ScaledBackend(DAQPBackend(TOL), norm=norm)  # type: ignore[arg-type]
            scaled.setup(H, f, A.copy() * 7.0, ns)  # rows off unit norm, bounds to match
            s = np.r_[np.ones(ns), np.full(A.shape[0], 7.0)]
            same.append((plain.solve(bu, bl).status, scaled.solve(bu * s, bl * s).status))
        assert all(a == b for a, b in same), same
        assert sum(a == "infeasible" for a, _ in same) >= 5


def _cross(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([(100, 0), (0, 100), (-100, 0), (0, -100)], float) @ np.array([[c, s], [-s, c]])


def _cross_states_check(norm: str, deg: float, steps: int) -> dict[str, int]:
    """Drive each sector's tube along its own trajectory; check every DAQP-path answer."""
    P = _cross(deg)
    lim = Limits(InputSet(1.1, norm), InputSet(1.0, norm), 5.0)  # type: ignore[arg-type]
    part = encircle.find_egp(P, np.zeros(2), 4).require()
    guardians = encircle.find_egp(P, np.zeros(2), 4).pursuers
    rng = np.random.default_rng(int(deg))
    W = lim.evader
    counts = {"solves": 0, "infeasible": 0, "failed": 0}
    for m, g in enumerate(guardians):
        t = SectorTube(part.halfplanes(m), lim, TubeSettings())
        H, f, A, _, _, ns = t.qp_matrices(np.zeros(2))
        path = make_backend("daqp", TOL)
        path.setup(H.copy(), f.copy(), A.copy(), ns)
        x = P[g].copy()
        t.reset(x)
        for _ in range(steps):
            _, _, _, bu, bl, _ = t.qp_matrices(x)
            res = path.solve(bu, bl)
            counts["solves"] += 1
            counts[res.status] = counts.get(res.status, 0) + 1
            if res.status == "infeasible":
                assert linprog_margin(A, bu, bl, ns) < 0.0, (norm, deg, m, x)
            # the evader: toward the guardian's nearer sector face half of the time
            w = (
                W.full_speed(t.A[int(np.argmax(t.A @ x))])
                if rng.random() < 0.5
                else W.project(rng.uniform(-1, 1, 2))
            )
            x = x + t.control(x).u + w
    return counts


@pytest.mark.parametrize("norm", ["inf", "2"])
@pytest.mark.parametrize("deg", [0, 1, 45])
def test_cross_configuration_no_false_infeasibility(norm: str, deg: int) -> None:
    counts = _cross_states_check(norm, deg, steps=20)
    assert counts["solves"] == 80


@pytest.mark.slow
@pytest.mark.parametrize("norm", ["inf", "2"])
def test_cross_configuration_every_degree(norm: str) -> None:
    for deg in range(90):
        _cross_states_check(norm, deg, steps=60)


@pytest.mark.slow
@pytest.mark.parametrize("norm", ["inf", "2"])
def test_cross_configuration_strategy_states_every_degree(norm: str) -> None:
    """The states egp-tmpc visits (both evaders), through its own tubes' QPs."""
    for deg in range(90):
        sc = encircle.Scenario(_cross(deg), (0, 0), pursuer_speed=1.1, norm=norm)  # type: ignore[arg-type]
        for ev in ("widest-gap", "random"):
            strat = encircle.STRATEGIES.get("egp-tmpc")()
            ep = encircle.simulate(sc, strat, ev, seed=0)
            for t, g in zip(strat.tubes, strat.guardians, strict=True):
                H, f, A, _, _, ns = t.qp_matrices(np.zeros(2))
                path = make_backend("daqp", TOL)
                path.setup(H.copy(), f.copy(), A.copy(), ns)
                for x in ep.pursuers[:, g] - ep.evader:
                    _, _, _, bu, bl, _ = t.qp_matrices(x)
                    if path.solve(bu, bl).status == "infeasible":
                        assert linprog_margin(A, bu, bl, ns) < 0.0, (norm, deg, ev)


# -- row scaling --------------------------------------------------------------------------
def test_scale_rows_divides_by_each_rows_norm() -> None:
    rng = np.random.default_rng(5)
    A = rng.normal(size=(6, 3)) * 10 ** rng.uniform(-3, 3, (6, 1))
    A[2] = 0.0
    bu = np.r_[np.ones(3), rng.normal(size=6)]
    bl = np.r_[-np.ones(3), np.full(6, -np.inf)]
    for norm, ref in (("inf", np.abs(A).max(axis=1)), ("2", np.sqrt((A**2).sum(axis=1)))):
        ref = np.where(ref > 0, ref, 1.0)
        A_s, bu_s, bl_s, d = scale_rows(A, bu, bl, norm=norm)  # type: ignore[arg-type]
        np.testing.assert_array_equal(d[:3], 1.0)
        np.testing.assert_allclose(d[3:], ref, rtol=1e-15)
        np.testing.assert_allclose(A_s * ref[:, None], A, rtol=1e-14)
        np.testing.assert_allclose(bu_s * d, bu, rtol=1e-14)
        assert np.all(np.isneginf(bl_s[3:])) and np.all(bl_s[:3] == -1.0)
    with pytest.raises(ValidationError, match="norm"):
        scale_rows(A, bu, bl, norm="1")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="fewer than the m = 6 rows"):
        scale_rows(A, bu[:4], bl[:4])
    with pytest.raises(ValidationError, match="differ in length"):
        scale_rows(A, bu, bl[:-1])


def test_multipliers_map_back_closed_form() -> None:
    """min 0.5|y|^2 s.t. a.y <= b (b < 0): y = b a/|a|^2, lam = -b/|a|^2 (closed form)."""
    a = np.array([[3.0, -4.0]]) * 1e3
    b = -2.0e3
    bu, bl = np.array([b]), np.array([-np.inf])
    A_s, bu_s, _, d = scale_rows(a, bu, bl, norm="2")
    # the scaled problem's multiplier, in closed form, mapped back with lam = lam_s / d
    lam_s = -bu_s[0] / float(A_s[0] @ A_s[0])
    assert lam_s / d[0] == pytest.approx(-b / float(a[0] @ a[0]), rel=1e-14)
    for inner in (HiGHSBackend(TOL), DAQPBackend(TOL)):
        sb = ScaledBackend(inner, norm="2")
        sb.setup(np.eye(2), np.zeros(2), a, 0)
        res = sb.solve(bu, bl)
        assert res.optimal and res.lam is not None and res.y is not None
        np.testing.assert_allclose(res.y, b * a[0] / (a[0] @ a[0]), atol=1e-12)
        assert res.lam[0] == pytest.approx(-b / float(a[0] @ a[0]), rel=1e-9)


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_scaled_backend_answers_in_the_original_scaling(norm: str) -> None:
    """Badly scaled tube QPs: same optimum as unscaled quadprog, KKT of the *original* QP."""
    rng = np.random.default_rng(8)
    done = 0
    for qp, margin in random_tube_qps(seed=9, norm=norm, up=1.1, count=8):
        if margin < 1e-6:
            continue
        H, f, A, bu, bl, ns = qp
        s = 10 ** rng.uniform(-3, 3, A.shape[0])
        full = np.r_[np.ones(ns), s]
        A2, bu2, bl2 = A * s[:, None], bu * full, bl * full
        sb = ScaledBackend(HiGHSBackend(TOL), norm=norm)  # type: ignore[arg-type]
        sb.setup(H.copy(), f.copy(), A2, ns)
        res = sb.solve(bu2, bl2)
        assert res.optimal and res.y is not None and res.lam is not None
        np.testing.assert_allclose(res.y, quadprog_solve(*qp), atol=1e-8, rtol=0)
        k = kkt_residual(H, f, A2, bu2, bl2, ns, res.y, res.lam)
        assert k["stat"] <= 1e-6 and k["viol"] <= 1e-7, k
        done += 1
    assert done >= 4


# -- the margin LP ------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ["highs", "scipy"])
def test_margin_closed_forms(engine: str) -> None:
    # a box [l, u] in R^3 (simple bounds only): the half of its smallest side
    lo, up = np.array([0.0, -2.0, 5.0]), np.array([0.5, 2.0, 9.0])
    t = feasibility_margin(np.zeros((0, 3)), up, lo, 3, engine=engine)
    assert t == pytest.approx(0.25, abs=1e-12)
    # a regular k-gon of inradius rho around c (general rows): rho
    k, rho, c = 7, 0.3, np.array([40.0, -3.0])
    ang = 2 * math.pi * np.arange(k) / k
    N = np.c_[np.cos(ang), np.sin(ang)] * np.arange(1, k + 1)[:, None]  # not unit rows
    bu = N @ c + rho * np.linalg.norm(N, axis=1)
    t = feasibility_margin(N, bu, np.full(k, -np.inf), 0, engine=engine)
    assert t == pytest.approx(rho, abs=1e-12)
    # crossed half-planes y <= -1 and y >= 1: no point; the best violates both by 1
    t = feasibility_margin(
        np.array([[1.0], [2.0]]),
        np.array([-1.0, np.inf]),
        np.array([-np.inf, 2.0]),
        0,
        engine=engine,
    )
    assert t == pytest.approx(-1.0, abs=1e-12)
    # a violated zero row caps the margin at minus its violation
    t = feasibility_margin(
        np.array([[0.0, 0.0]]),
        np.array([np.inf, np.inf, -0.5]),
        np.array([-1.0, -1.0, -np.inf]),
        2,
        engine=engine,
    )
    assert t == pytest.approx(-0.5)
    with pytest.raises(ValidationError, match="n_simple"):
        MarginLP(np.zeros((1, 2)), 3)
    with pytest.raises(ValidationError, match="engine"):
        MarginLP(np.zeros((1, 2)), 0, engine="glpk")
    with pytest.raises(ValidationError, match="entries"):
        MarginLP(np.zeros((1, 2)), 2).margin(np.zeros(2), np.zeros(2))


def test_margin_engines_agree_with_linprog_on_tube_qps() -> None:
    for qp, margin in random_tube_qps(seed=12, norm="2", up=1.1, count=4):
        _, _, A, bu, bl, ns = qp
        for engine in ("highs", "scipy"):
            assert feasibility_margin(A, bu, bl, ns, engine=engine) == pytest.approx(
                min(margin, 1.0), abs=1e-9
            )


def test_certified_backend_validates_and_fails_safe() -> None:
    with pytest.raises(ValidationError, match="QPBackend"):
        CertifiedBackend(object())  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="tol"):
        CertifiedBackend(DAQPBackend(TOL), tol=-1.0)
    with pytest.raises(ValidationError, match="QPBackend"):
        ScaledBackend("daqp")  # type: ignore[arg-type]

    class Liar(QPBackend):
        name = "liar"

        def solve(self, bupper, blower):
            return encircle.tube.QPResult("infeasible", None, None, -1, self.name)

        def invalidate(self) -> None:
            pass

    qp = sliver_qps(1)[0]
    cb = CertifiedBackend(Liar(TOL))
    cb.setup(*qp[:3], qp[5])
    assert cb.solve(qp[3], qp[4]).status == "failed" and cb.overturned == 1
    # a truly empty QP: the lie is the truth, and stands
    bu = qp[3].copy()
    bu[1] = qp[4][1] - 1.0  # y_1's upper bound below its lower bound
    assert cb.solve(bu, qp[4]).status == "infeasible" and cb.overturned == 1
    # NaN bounds: nothing can be certified
    assert cb.solve(np.full_like(bu, np.nan), qp[4]).status == "failed"


# -- robustness and pickling ---------------------------------------------------------------
@pytest.mark.parametrize("name", backends())
def test_backends_never_raise(name: str) -> None:
    qp = next(random_tube_qps(seed=1, norm="inf", up=1.1, count=1))[0]
    b = make_backend(name, TOL)
    assert b.solve(qp[3], qp[4]).status == "failed"  # before setup
    b.setup(*qp[:3], qp[5])
    assert b.solve(qp[3][:-1], qp[4][:-1]).status == "failed"  # wrong length
    bad = qp[3].copy()
    bad[0] = np.nan
    assert b.solve(bad, qp[4]).status in ("failed", "infeasible")
    assert b.solve(qp[3], qp[4]).optimal  # and it recovers


@pytest.mark.parametrize(
    "make",
    [
        lambda: make_backend("daqp", TOL),
        lambda: make_backend("highs", TOL),
        lambda: ScaledBackend(HiGHSBackend(TOL), "2"),
        lambda: CertifiedBackend(HiGHSBackend(TOL), engine="scipy"),
    ],
    ids=["daqp", "highs", "scaled-highs", "certified-highs"],
)
def test_backends_pickle_and_copy_to_the_same_bits(make: Any) -> None:
    qps = [qp for qp, _ in random_tube_qps(seed=4, norm="2", up=1.1, count=1)]
    H, f, A, bu, bl, ns = qps[0]
    b = make()
    b.setup(H.copy(), f.copy(), A.copy(), ns)
    first = b.solve(bu, bl)
    assert first.optimal
    for clone in (pickle.loads(pickle.dumps(b)), copy.deepcopy(b)):
        again, orig = clone.solve(bu, bl), b.solve(bu, bl)
        assert again.optimal and again.y is not None and orig.y is not None
        np.testing.assert_array_equal(again.y, orig.y)
        np.testing.assert_array_equal(again.lam, orig.lam)
    np.testing.assert_allclose(first.y, orig.y, atol=1e-9)


def test_highs_is_deterministic_and_silent(capfd: pytest.CaptureFixture[str]) -> None:
    qp = next(random_tube_qps(seed=6, norm="inf", up=1.1, count=1))[0]
    b = fresh("highs", qp)
    r1 = b.solve(qp[3], qp[4])
    b.solve(qp[3] + 1.0, qp[4] + 1.0)  # another problem in between
    r2 = b.solve(qp[3], qp[4])
    assert r1.y is not None and r2.y is not None
    np.testing.assert_array_equal(r1.y, r2.y)  # no hot start: the answer is the QP's alone
    out, err = capfd.readouterr()
    assert out == "" and err == ""


# -- copies of a warm workspace: DAQP replays the solves since its set-up ---------------------
def _warm_sequence(seed: int, norm: str, count: int) -> list[QP]:
    """``count`` QPs of one tube at the states of a random walk (one H, f, A; new bounds)."""
    rng = np.random.default_rng(seed)
    w = rng.uniform(0.5, math.pi - 0.5)
    widths = np.r_[w, np.full(3, (2 * math.pi - w) / 3)]
    t = tube(norm, 1.1, rng.uniform(0, 2 * math.pi), widths, 0, int(rng.integers(3, 11)))
    mid = -(t.A[0] + t.A[1])
    x = mid / np.hypot(*mid) * rng.uniform(20, 120)
    out = []
    for _ in range(count):
        out.append(t.qp_matrices(x))
        x = x + rng.normal(size=2) * 3.0
    return out


def _answers(b: QPBackend, qps: list[QP]) -> list[tuple[bytes, bytes, str]]:
    res = []
    for qp in qps:
        r = b.solve(qp[3], qp[4])
        res.append(
            (
                b"" if r.y is None else r.y.tobytes(),
                b"" if r.lam is None else r.lam.tobytes(),
                r.status,
            )
        )
    return res


@pytest.mark.parametrize("norm", ["inf", "2"])
@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_a_daqp_copy_answers_as_the_uncopied_original_would(norm: str, seed: int, how: str) -> None:
    # a twin that is never copied is the reference: the copy and the original (copied
    # mid-sequence) must both answer the rest of the sequence with the twin's bits
    qps = _warm_sequence(seed, norm, 24)
    clone = pickle.loads if how == "pickle" else None
    for cut in (1, 5, 17):
        twin, orig = fresh("daqp", qps[0]), fresh("daqp", qps[0])
        ref = _answers(twin, qps)
        assert _answers(orig, qps[:cut]) == ref[:cut]
        copied = clone(pickle.dumps(orig)) if clone is not None else copy.deepcopy(orig)
        # a copy of a copy that has not solved yet replays the same solves
        second = copy.deepcopy(copied)
        assert _answers(copied, qps[cut:]) == ref[cut:]
        assert _answers(orig, qps[cut:]) == ref[cut:]
        assert _answers(second, qps[cut:]) == ref[cut:]


def test_past_the_replay_limit_a_copy_and_its_original_restart_cold_together() -> None:
    from encircle.tube.solvers.daqp_ import REPLAY_LIMIT

    qps = _warm_sequence(3, "inf", REPLAY_LIMIT + 6)
    orig = fresh("daqp", qps[0])
    _answers(orig, qps[: REPLAY_LIMIT + 2])
    copied = pickle.loads(pickle.dumps(orig))
    # both cold now: each answers as a fresh workspace given the rest of the sequence
    cold = fresh("daqp", qps[0])
    ref = _answers(cold, qps[REPLAY_LIMIT + 2 :])
    assert _answers(copied, qps[REPLAY_LIMIT + 2 :]) == ref
    assert _answers(orig, qps[REPLAY_LIMIT + 2 :]) == ref


def test_a_copy_after_a_failed_solve_starts_from_the_next_set_up() -> None:
    qps = _warm_sequence(5, "2", 8)
    twin, orig = fresh("daqp", qps[0]), fresh("daqp", qps[0])
    bad = np.full_like(qps[0][3], -1.0)  # bupper < blower somewhere: no optimum
    for b in (twin, orig):
        _answers(b, qps[:3])
        assert not b.solve(bad, qps[0][4]).optimal
        _answers(b, qps[3:5])
    copied = copy.deepcopy(orig)
    ref = _answers(twin, qps[5:])
    assert _answers(copied, qps[5:]) == ref
    assert _answers(orig, qps[5:]) == ref
