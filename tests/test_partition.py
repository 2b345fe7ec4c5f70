"""Angle partitions, Theorem 1, the EGP QP and Algorithm 1 (Section IV-A)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from encircle import Scenario, ValidationError, find_egp
from encircle.geometry import TWO_PI, angles, hull_margin
from encircle.partition import (
    ANGLE_MARGIN,
    TARGET_CLEARANCE,
    TARGET_CLEARANCE_BONUS,
    AnglePartition,
    choose_subset,
    egp_feasible,
    solve_egp_qp,
    theorem1_holds,
)

# -- helpers ------------------------------------------------------------------------------


def random_partition(rng: np.random.Generator, M: int) -> AnglePartition:
    w = rng.dirichlet(np.full(M, rng.uniform(0.3, 3.0))) * TWO_PI
    w = np.maximum(w, 1e-3)
    w *= TWO_PI / w.sum()
    return AnglePartition(rng.uniform(-math.pi, math.pi), w)


def pick_points(rng: np.random.Generator, part: AnglePartition) -> np.ndarray:
    """One point per closed sector; boundary rays are picked often (the hard cases)."""
    b = part.boundaries
    u = rng.uniform(size=part.n_sectors)
    u = np.where(rng.uniform(size=u.size) < 0.3, rng.choice([0.0, 1.0], size=u.size), u)
    ang = b + u * part.widths
    r = rng.uniform(0.1, 10.0, size=u.size)
    return np.column_stack([r * np.cos(ang), r * np.sin(ang)])


def counterexample(part: AnglePartition) -> np.ndarray:
    """The necessity construction of Theorem 1's proof for a violated pair."""
    w = part.widths
    M = part.n_sectors
    m = int(np.argmax(w + np.roll(w, -1)))
    b = np.concatenate([part.boundaries, [part.start + TWO_PI]])
    excess = w[m] + w[(m + 1) % M] - math.pi
    d = min(excess / 4, 0.25 * w.min())
    ang = np.empty(M)
    ang[m] = b[m] + d  # just after the start of sector m
    ang[(m + 1) % M] = b[m] + w[m] + w[(m + 1) % M] - d  # just before the end of m+1
    for k in range(M):
        if k not in (m, (m + 1) % M):
            ang[k] = b[k] + 0.5 * w[k]
    return np.column_stack([np.cos(ang), np.sin(ang)])


# -- Theorem 1 ------------------------------------------------------------------------------


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), M=st.integers(3, 8))
def test_theorem1_iff_every_pick_encircles(seed: int, M: int) -> None:
    rng = np.random.default_rng(seed)
    part = random_partition(rng, M)
    holds = part.is_encirclement_guaranteed()
    margins = [hull_margin(pick_points(rng, part), (0.0, 0.0)) for _ in range(100)]
    if holds:
        # closed sectors, closed hull: the origin is never strictly outside
        assert min(margins) >= -1e-9
    else:
        cex = counterexample(part)
        assert hull_margin(cex, (0.0, 0.0)) < 0
        # and the counterexample really has one point per sector
        assert sorted(part.sector_of(cex).tolist()) == list(range(M))


def test_theorem1_requires_four_sectors() -> None:
    # Corollary 1: no 3-sector partition satisfies the condition
    rng = np.random.default_rng(0)
    for _ in range(200):
        assert not random_partition(rng, 3).is_encirclement_guaranteed()
    assert theorem1_holds(np.full(4, math.pi / 2))


# -- the partition object ------------------------------------------------------------------


def test_sector_lookup_boundary_convention() -> None:
    part = AnglePartition(0.0, np.full(4, math.pi / 2))
    pts = np.array([[1, 0], [0, 1], [-1, 0], [0, -1], [1, 1], [1, -1e-12], [0, 0]], float)
    assert part.sector_of(pts).tolist() == [0, 1, 2, 3, 0, 3, -1]


def test_halfplanes_describe_closed_sector() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        part = random_partition(rng, int(rng.integers(4, 8)))
        if not part.is_encirclement_guaranteed():
            continue
        for m in range(part.n_sectors):
            A = part.halfplanes(m)
            np.testing.assert_allclose(np.hypot(A[:, 0], A[:, 1]), 1.0)
            pts = rng.normal(size=(400, 2)) * 5
            inside = np.all(pts @ A.T <= 0, axis=1)
            # random points are never exactly on a ray, where the closed cones overlap
            assert np.array_equal(inside, part.sector_of(pts) == m)


@pytest.mark.parametrize(
    ("start", "widths", "match"),
    [
        (0.0, [1.0, 1.0], "sum to 2"),
        (0.0, [math.pi, math.pi, 0.0], "> 0"),
        (math.nan, [math.pi, math.pi], "start"),
        (0.0, [math.pi, math.nan, math.pi], "finite"),
    ],
)
def test_partition_validation(start: float, widths: list[float], match: str) -> None:
    with pytest.raises(ValidationError, match=match):
        AnglePartition(start, np.array(widths))


# -- the EGP QP ------------------------------------------------------------------------------


def lp_feasible(alphas: np.ndarray, margin: float) -> bool:
    """Feasibility of eq. (ERPQP) by an independent LP (HiGHS), no closed form."""
    a = np.sort(alphas)
    M = a.size
    n = M + 1
    A_ub, b_ub = [], []
    for j in range(M - 1):
        r = np.zeros(n)
        r[0] = 1
        r[1 : j + 2] = 1
        A_ub += [r, -r]
        b_ub += [a[j + 1] - margin, -(a[j] + margin)]
    for m in range(M):
        r = np.zeros(n)
        r[1 + m] = r[1 + (m + 1) % M] = 1
        A_ub.append(r)
        b_ub.append(math.pi)
    A_eq = [np.r_[0.0, np.ones(M)]]
    bounds = [(a[-1] - TWO_PI + margin, a[0] - margin)] + [(margin, None)] * M
    res = linprog(np.zeros(n), A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=[TWO_PI], bounds=bounds)
    return bool(res.status == 0)


@pytest.mark.slow
def test_closed_form_feasibility_matches_lp() -> None:
    rng = np.random.default_rng(7)
    agree = {True: 0, False: 0}
    for _ in range(400):
        M = int(rng.integers(4, 9))
        spread = rng.choice([1.0, 1.3, 2.0])
        a = np.sort(rng.uniform(0, spread * math.pi, M) % TWO_PI)
        margin = float(rng.choice([ANGLE_MARGIN, 0.05]))
        f = egp_feasible(a, margin)
        assert f == lp_feasible(a, margin)
        agree[f] += 1
    assert agree[True] > 50 and agree[False] > 50


def test_egp_qp_solution_is_valid_and_strict() -> None:
    rng = np.random.default_rng(11)
    solved = 0
    for _ in range(300):
        M = int(rng.integers(4, 9))
        a = np.sort(rng.uniform(0, TWO_PI, M))
        res = solve_egp_qp(a)
        if not egp_feasible(a):
            assert res.status == "infeasible" and res.partition is None
            continue
        assert res.status == "optimal"
        part = res.partition
        assert part is not None
        solved += 1
        assert part.is_encirclement_guaranteed()
        assert np.all(part.widths >= ANGLE_MARGIN)
        assert np.array_equal(part.sector_of(np.column_stack([np.cos(a), np.sin(a)])), np.arange(M))
        # every pursuer at least the margin away from both rays of its sector
        b = part.boundaries
        rel = (a - b) % TWO_PI
        assert np.all(rel >= ANGLE_MARGIN * (1 - 1e-6))
        assert np.all(part.widths - rel >= ANGLE_MARGIN * (1 - 1e-6))
        # (part_q1): the start ray lies in the gap before the smallest angle
        assert a[-1] - TWO_PI < part.start < a[0]
    assert solved > 100


def test_egp_qp_reports_infeasible_as_result() -> None:
    res = solve_egp_qp(np.radians([0.0, 10.0, 20.0, 30.0]))
    assert res.status == "infeasible"
    assert "gap" in res.message


# -- Algorithm 1 --------------------------------------------------------------------------


def brute_force_exists(alphas: np.ndarray, M: int) -> bool:
    return any(egp_feasible(alphas[list(c)]) for c in itertools.combinations(range(alphas.size), M))


@pytest.mark.slow
def test_subset_choice_finds_an_egp_whenever_one_exists() -> None:
    rng = np.random.default_rng(5)
    counts = {True: 0, False: 0}
    for _ in range(1500):
        N = int(rng.integers(4, 9))
        M = int(rng.integers(4, N + 1))
        spread = rng.choice([2.0, 1.2, 1.05])
        a = rng.uniform(0, spread * math.pi, N)
        sub = choose_subset(a, M)
        exists = brute_force_exists(a, M)
        assert (sub is not None) == exists
        counts[exists] += 1
        if sub is not None:
            assert len(set(sub.tolist())) == M
            assert egp_feasible(a[sub])
    assert counts[True] > 200 and counts[False] > 200


def test_subset_prefers_even_spacing() -> None:
    # 8 pursuers on a regular octagon: the best 4 are every other one (gaps of 90 deg)
    ang = np.arange(8) * TWO_PI / 8 + 0.1
    sub = choose_subset(ang, 4)
    assert sub is not None
    gaps = np.diff(np.sort(ang[sub]))
    np.testing.assert_allclose(gaps, math.pi / 2)


def test_paper_scenario_egp() -> None:
    s = Scenario.paper()
    egp = find_egp(s.pursuers, s.evader, 4)
    assert egp.exists, egp.reason
    part = egp.require()
    assert part.is_encirclement_guaranteed()
    assert egp.widths.sum() == pytest.approx(TWO_PI, abs=1e-12)
    assert np.array_equal(part.sector_of(s.pursuers[egp.pursuers], s.evader), np.arange(4))
    # the pursuer left out is the one at (-60, 80), between (10, 90) and (-90, 30)
    assert set(egp.pursuers.tolist()) == {0, 2, 3, 4}
    # recorded regression value: the quadrants theta_bar = 0, theta_m = pi/2
    assert egp.start == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(egp.widths, math.pi / 2, atol=1e-9)


@pytest.mark.parametrize("M", [4, 5, 6])
def test_random_seven_pursuer_configurations(M: int) -> None:
    """The paper's Fig. ERP experiment: 7 pursuers uniform in [-5, 5]^2, evader at 0."""
    rng = np.random.default_rng(2021 + M)
    found = missing = 0
    for _ in range(200):
        p = rng.uniform(-5, 5, size=(7, 2))
        egp = find_egp(p, (0.0, 0.0), M)
        alpha = angles(p)
        if egp.exists:
            found += 1
            part = egp.require()
            assert part.n_sectors == M and part.is_encirclement_guaranteed()
            assert np.array_equal(part.sector_of(p[egp.pursuers]), np.arange(M))
        else:
            missing += 1
            assert egp.reason
            assert not brute_force_exists(alpha, M)
            assert math.isnan(egp.start) and egp.widths.size == 0
    assert found > 50 and missing > 0


def test_no_egp_cases_are_reported() -> None:
    # evader outside: all pursuers on one side
    egp = find_egp([[1, 1], [2, 1], [1, 2], [3, 3]], (0, 0), 4)
    assert not egp.exists and "not strictly encircled" in egp.reason
    # evader on an edge of the hull (collinear with two pursuers)
    egp = find_egp([[-1, 0], [1, 0], [0, 1], [0.5, 2]], (0, 0), 4)
    assert not egp.exists
    # encircled, but fewer than M distinct directions
    egp = find_egp([[1, 0], [2, 0], [-1, 1], [-1, -1]], (0, 0), 4)
    assert not egp.exists and "distinct" in egp.reason
    with pytest.raises(Exception, match="no encirclement guaranteed partition"):
        egp.require()


def test_large_teams_without_enumeration() -> None:
    rng = np.random.default_rng(0)
    for N, M in [(200, 4), (200, 12), (1000, 8)]:
        p = rng.uniform(-50, 50, size=(N, 2))
        egp = find_egp(p, (0.0, 0.0), M)
        assert egp.exists
        assert egp.require().is_encirclement_guaranteed()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"pursuers": [[1, 0], [0, 1], [-1, 0]], "sectors": 4}, "at least 4 pursuers"),
        ({"sectors": 3}, "sectors must be >= 4"),
        ({"pursuers": [[1, 0], [0, 1], [-1, 0], [0, math.nan]]}, "finite"),
        ({"evader": [0, 0, 0]}, "shape"),
        ({"margin": -1.0}, "margin"),
    ],
)
def test_find_egp_bad_input(kwargs: dict, match: str) -> None:
    args = {"pursuers": [[1, 0], [0, 1], [-1, 0], [0, -1]], "evader": [0, 0], "sectors": 4}
    args.update(kwargs)
    extra = {"margin": args.pop("margin")} if "margin" in args else {}
    with pytest.raises(ValidationError, match=match):
        find_egp(args["pursuers"], args["evader"], args["sectors"], **extra)


# -- the centred partition (an LP), against a brute-force grid -------------------------------


def _clearance_grid(alpha: np.ndarray, steps: int) -> float:
    """Best clearance over a grid of boundary angles (M = 4), checking Theorem 1 (numpy)."""
    M = alpha.size
    prev = np.concatenate([[alpha[-1] - 2 * math.pi], alpha[:-1]])
    grids = [np.linspace(prev[m], alpha[m], steps) for m in range(M)]
    phi = np.stack(np.meshgrid(*grids, indexing="ij"), axis=-1).reshape(-1, M)
    widths = np.diff(np.concatenate([phi, phi[:, :1] + 2 * math.pi], axis=1), axis=1)
    ok = np.all(widths + np.roll(widths, -1, axis=1) <= math.pi + 1e-12, axis=1)
    if not ok.any():
        return -1.0
    c = np.minimum((phi - prev).min(axis=1), (alpha - phi).min(axis=1))
    return float(c[ok].max())


def test_centred_partition_is_optimal_against_a_grid() -> None:
    from encircle.partition import centred_partition

    rng = np.random.default_rng(5)
    done = 0
    while done < 8:
        alpha = np.sort(rng.uniform(0, 2 * math.pi, size=4))
        gaps = np.diff(np.concatenate([alpha, [alpha[0] + 2 * math.pi]]))
        if gaps.max() >= math.pi - 0.05:
            continue
        part = centred_partition(alpha)
        assert theorem1_holds(part.widths)
        # every guardian in its own sector, with the LP's clearance
        bounds = part.start + np.concatenate([[0.0], np.cumsum(part.widths)[:-1]])
        ahead = np.mod(alpha - bounds, 2 * math.pi)
        assert np.all(ahead < part.widths)
        c_lp = float(min(ahead.min(), (part.widths - ahead).min()))
        steps = 25
        c_grid = _clearance_grid(alpha, steps)
        spacing = float(np.max(np.concatenate([alpha, [alpha[0] + 2 * math.pi]])[1:] - alpha))
        assert c_lp >= c_grid - 1e-9  # no grid point beats the LP
        if c_grid >= 0:  # and where the grid has a feasible point, it comes close
            assert c_lp <= c_grid + spacing / (steps - 1) + 1e-9
        done += 1


def _target_shortfall(
    phi: np.ndarray, alpha: np.ndarray, tau: np.ndarray, beta: np.ndarray, w: np.ndarray
) -> float:
    """Weighted angular shortfall of the targets from their tightened sectors (rows: phi):
    from the lower ray plus from the upper ray."""
    M = alpha.size
    t = alpha + np.remainder(tau - alpha + math.pi, 2 * math.pi) - math.pi
    ends = np.concatenate([phi[:, 1:], phi[:, :1] + 2 * math.pi], axis=1)
    short = np.maximum(0.0, phi + beta - t) + np.maximum(0.0, t + beta - ends)
    assert short.shape[1] == M
    return short @ w


def test_target_partition_beats_every_sampled_partition() -> None:
    """The LP's shortfall is the least over a fine grid of the EGPs for the same guardians
    (M = 4), and its partition satisfies Theorem 1 with every guardian in
    its own sector."""
    from encircle.partition import target_partition

    rng = np.random.default_rng(17)
    M = 4
    for _ in range(6):
        while True:
            alpha = np.sort(rng.uniform(0, 2 * math.pi, size=M))
            gaps = np.diff(np.concatenate([alpha, [alpha[0] + 2 * math.pi]]))
            if gaps.max() < math.pi - 0.1 and gaps.min() > 0.1:
                break
        tau = alpha + rng.normal(scale=0.6, size=M)
        beta = rng.uniform(0.0, 0.3, size=M)
        w = rng.uniform(1.0, 50.0, size=M)
        part, short = target_partition(alpha, tau, beta, w)
        assert theorem1_holds(part.widths)
        unit = np.column_stack([np.cos(alpha), np.sin(alpha)])
        assert np.array_equal(part.sector_of(unit), np.arange(M))
        phi = alpha - np.mod(alpha - part.boundaries, 2 * math.pi)  # unwrapped below alpha
        got = float(_target_shortfall(phi[None, :], alpha, tau, beta, w)[0])
        assert short == pytest.approx(got, abs=1e-7)
        prev = np.concatenate([[alpha[-1] - 2 * math.pi], alpha[:-1]])
        # with M = 4 Theorem 1 forces phi_2 = phi_0 + pi and phi_3 = phi_1 + pi: a 2-D grid
        g0, g1 = np.meshgrid(
            np.linspace(prev[0], alpha[0], 400), np.linspace(prev[1], alpha[1], 400)
        )
        cand = np.column_stack([g0.ravel(), g1.ravel(), g0.ravel() + math.pi, g1.ravel() + math.pi])
        ok = np.all((cand >= prev + ANGLE_MARGIN) & (cand <= alpha - ANGLE_MARGIN), axis=1)
        assert ok.sum() > 100
        # the LP trades at most TARGET_CLEARANCE_BONUS * TARGET_CLEARANCE * sum(w) of
        # shortfall for clearance (its documented bound)
        slack = TARGET_CLEARANCE_BONUS * TARGET_CLEARANCE * float(w.sum())
        best = float(_target_shortfall(cand[ok], alpha, tau, beta, w).min())
        assert short <= best + slack + 1e-9


def test_target_partition_widens_a_thin_sector_whose_other_ray_is_pinned() -> None:
    """Found by the equal-speed campaign (box norm, N = 10, a straight runner): guardians
    0 and 3 nearly opposite pin the ray between sectors 2 and 3 (Theorem 1 with M = 4
    puts it exactly pi from the ray between 0 and 1), so guardian 3's target falls short
    of that ray whatever the partition. Its other ray must still clear the target: the
    least shortfall over a fine grid of every EGP, the target's upper side satisfied."""
    from encircle.partition import target_partition

    deg = math.pi / 180
    alpha = np.array([5.86, 16.15, 95.15, 186.52]) * deg
    tau = np.array([5.0, 15.73, 95.19, 190.98]) * deg
    beta = np.array([1.08, 0.55, 0.56, 5.57]) * deg
    w = np.array([65.88, 128.47, 126.76, 12.78])
    part, short = target_partition(alpha, tau, beta, w)
    phi = alpha - np.mod(alpha - part.boundaries, 2 * math.pi)
    end3 = phi[0] + 2 * math.pi
    assert tau[3] + beta[3] <= end3  # the upper ray clears guardian 3's target
    assert phi[3] + beta[3] > tau[3]  # the lower ray cannot: it is pinned
    prev = np.concatenate([[alpha[-1] - 2 * math.pi], alpha[:-1]])
    g0, g1 = np.meshgrid(np.linspace(prev[0], alpha[0], 2000), np.linspace(prev[1], alpha[1], 400))
    cand = np.column_stack([g0.ravel(), g1.ravel(), g0.ravel() + math.pi, g1.ravel() + math.pi])
    ok = np.all((cand >= prev + ANGLE_MARGIN) & (cand <= alpha - ANGLE_MARGIN), axis=1)
    best = float(_target_shortfall(cand[ok], alpha, tau, beta, w).min())
    slack = TARGET_CLEARANCE_BONUS * TARGET_CLEARANCE * float(w.sum())
    assert short <= best + slack + 1e-9
    assert short == pytest.approx(float(_target_shortfall(phi[None, :], alpha, tau, beta, w)[0]))


def test_target_partition_holds_targets_that_fit() -> None:
    """Targets drawn inside the tightened sectors of a known EGP: shortfall 0, and every
    target at least its clearance from its sector's rays."""
    from encircle.partition import target_partition

    rng = np.random.default_rng(23)
    for _ in range(20):
        M = int(rng.integers(4, 8))
        known = random_partition(rng, M)
        if not theorem1_holds(known.widths) or known.widths.min() < 0.3:
            continue
        phi = known.boundaries
        alpha = phi + known.widths * rng.uniform(0.2, 0.8, size=M)
        beta = known.widths * rng.uniform(0.0, 0.15, size=M)
        tau = phi + beta + (known.widths - 2 * beta) * rng.uniform(0.0, 1.0, size=M)
        part, short = target_partition(alpha, tau, beta)
        assert short <= 1e-9
        phi = alpha - np.mod(alpha - part.boundaries, 2 * math.pi)
        got = _target_shortfall(phi[None, :], alpha, tau, beta, np.ones(M))
        assert float(got[0]) <= 1e-9


def test_target_partition_bad_input() -> None:
    from encircle.partition import target_partition

    a = np.array([0.0, 1.5, 3.0, 4.5])
    with pytest.raises(ValidationError, match="target_angles"):
        target_partition(a, a[:3], np.zeros(4))
    with pytest.raises(ValidationError, match="weights"):
        target_partition(a, a, np.zeros(4), -np.ones(4))
    with pytest.raises(ValidationError, match="guardian_angles"):
        target_partition(a[::-1], a, np.zeros(4))


def test_theorem1_on_huge_widths_is_refused_without_overflow() -> None:
    """Found by the fuzz tests: widths near the float maximum overflowed the pair sums.

    They are no partition (the sum is not ``2*pi``): refused, with no overflow warning.
    """
    huge = np.finfo(float).max
    with pytest.raises(ValidationError, match="sum to 2\\*pi"):
        theorem1_holds([huge, 1.0, 1.0, 1.0])
    with pytest.raises(ValidationError, match="sum to 2\\*pi"):
        theorem1_holds([huge, huge, 1.0, 1.0])


def test_no_egp_for_pursuers_within_the_tolerance_names_it() -> None:
    P = Scenario.paper().pursuers
    egp = find_egp(P * 1e-200, [0.0, 0.0])
    assert not egp.exists
    assert "only 0 pursuers are away from the evader" in egp.reason
    assert "tolerance 1e-09" in egp.reason and "fewer than the 4 sectors" in egp.reason
