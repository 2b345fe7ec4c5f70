"""Team assignment for several evaders: exact MILP against brute force, greedy validity."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from encircle import ValidationError, find_egp
from encircle.assignment import (
    Assignment,
    assign_exact,
    assign_greedy,
    predicted_capture_times,
)

MARGIN = 1e-6  # the library's default angular margin, restated: the rule is the paper's

# -- an independent brute force -------------------------------------------------------------


def encircling_quads(P: np.ndarray, e: np.ndarray, M: int = 4) -> list[int]:
    """Bitmasks of the M-subsets whose cyclic angular gaps around e are in [2 d, pi - 2 d].

    Plain Python (math.atan2, sorted lists): shares no code with the library.
    """
    ang = []
    for x, y in P.tolist():
        dx, dy = x - e[0], y - e[1]
        ang.append(None if math.hypot(dx, dy) < 1e-7 else math.atan2(dy, dx) % (2 * math.pi))
    out = []
    for combo in itertools.combinations(range(len(P)), M):
        if any(ang[i] is None for i in combo):
            continue
        a = sorted(ang[i] for i in combo)  # type: ignore[type-var]
        gaps = [a[k + 1] - a[k] for k in range(M - 1)] + [a[0] + 2 * math.pi - a[-1]]
        if all(2 * MARGIN <= g <= math.pi - 2 * MARGIN for g in gaps):
            out.append(sum(1 << i for i in combo))
    return out


def valid_team_table(P: np.ndarray, e: np.ndarray) -> np.ndarray:
    """valid[mask]: the pursuers in ``mask`` contain an encircling 4-subset of e."""
    masks = np.arange(1 << len(P))
    valid = np.zeros(masks.size, dtype=bool)
    for q in encircling_quads(P, e):
        valid |= (masks & q) == q
    return valid


def brute_force(P: np.ndarray, E: np.ndarray, cost: np.ndarray, objective: str):
    """Best (covered count, primary, secondary) over all (E + 1)^N maps of pursuers."""
    N, K = len(P), len(E)
    tables = [valid_team_table(P, E[j]) for j in range(K)]
    codes = np.arange((K + 1) ** N)
    maps = ((codes[:, None] // (K + 1) ** np.arange(N)[None, :]) % (K + 1)).astype(np.int8)
    bits = (1 << np.arange(N)).astype(np.int64)
    count = np.zeros(len(maps), dtype=int)
    teamcost = np.full((len(maps), K), np.nan)
    for j in range(K):
        member = maps == j
        ok = tables[j][(member * bits).sum(axis=1)]
        tc = np.where(member, cost[None, :, j], np.inf).min(axis=1)
        teamcost[:, j] = np.where(ok, tc, np.nan)
        count += ok
    best = count.max()
    sel = teamcost[count == best]
    if best == 0:
        return 0, math.nan, math.nan
    s = np.nansum(sel, axis=1)
    if objective == "sum":
        return int(best), float(s.min()), math.nan
    m = np.nanmax(sel, axis=1)
    top = m.min()
    tie = m <= top + 1e-9 * max(1.0, top)
    return int(best), float(top), float(s[tie].min())


def check_valid(a: Assignment, P: np.ndarray, E: np.ndarray, cost: np.ndarray) -> None:
    """The assignment's invariants, checked from the positions alone."""
    seen: set[int] = set()
    for j, team in enumerate(a.teams):
        assert not seen & set(team), "teams must be disjoint"
        seen |= set(team)
        if j in a.uncovered:
            assert team == () and a.guardians[j] == () and math.isnan(a.team_costs[j])
            continue
        if not team:
            continue
        egp = find_egp(P[list(team)], E[j], 4)
        assert egp.exists, (j, team, egp.reason)
        assert set(a.guardians[j]) | set(a.chasers[j]) == set(team)
        assert len(a.guardians[j]) == 4 and not set(a.guardians[j]) & set(a.chasers[j])
        # the guardians hold their sectors of the reported partition
        part = a.partitions[j]
        assert part is not None and part.is_encirclement_guaranteed()
        np.testing.assert_array_equal(part.sector_of(P[list(a.guardians[j])], E[j]), range(4))
        assert a.team_costs[j] == pytest.approx(cost[list(team), j].min(), rel=1e-12)
    assert seen | set(a.unassigned) == set(range(len(P)))
    assert len(a.reasons) == len(a.uncovered)
    assert set(a.covered) | set(a.uncovered) == set(range(len(E)))
    live = [c for c in a.team_costs if not math.isnan(c)]
    if live:
        want = max(live) if a.objective == "max" else math.fsum(live)
        assert a.value == pytest.approx(want, rel=1e-12)


def team_sum(a: Assignment) -> float:
    return math.fsum(c for c in a.team_costs if not math.isnan(c))


def random_case(rng: np.random.Generator, N: int, K: int) -> tuple[np.ndarray, np.ndarray]:
    return rng.uniform(-100, 100, (N, 2)), rng.uniform(-30, 30, (K, 2))


def distance_costs(P: np.ndarray, E: np.ndarray, r_c: float, u_p: float, u_e) -> np.ndarray:
    """t_ij computed independently: np.linalg.norm instead of hypot."""
    d = np.linalg.norm(P[:, None, :] - E[None, :, :], axis=2)
    return np.maximum(d - r_c, 0.0) / (u_p - np.broadcast_to(u_e, (len(E),)))[None, :]


def compare_with_brute_force(P, E, objective, cost, **kwargs) -> Assignment:
    a = assign_exact(P, E, objective=objective, partial=True, **kwargs)
    check_valid(a, P, E, cost)
    best, primary, secondary = brute_force(P, E, cost, objective)
    assert len(a.covered) == best
    if best:
        # the library holds earlier optima within 1e-9 of the largest cost when it breaks ties
        tol = 1e-8 * max(1.0, float(cost.max()))
        assert a.value == pytest.approx(primary, rel=1e-9, abs=tol)
        if objective == "max":
            assert team_sum(a) == pytest.approx(secondary, rel=1e-9, abs=tol)
    return a


# -- exact == brute force ---------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("objective", ["max", "sum"])
def test_exact_matches_brute_force_small(objective):
    rng = np.random.default_rng(16 if objective == "max" else 61)
    complete = incomplete = 0
    for _ in range(28):
        K = int(rng.integers(1, 3))
        N = int(rng.integers(4, 10 if K == 2 else 8))
        P, E = random_case(rng, N, K)
        u_e = rng.uniform(0.2, 1.0, K)
        cost = distance_costs(P, E, 5.0, 1.1, u_e)
        a = compare_with_brute_force(
            P, E, objective, cost, capture_radius=5.0, pursuer_speed=1.1, evader_speeds=u_e
        )
        complete += a.complete
        incomplete += not a.complete
    assert complete > 5 and incomplete > 5  # both outcomes are exercised


def test_exact_matches_brute_force_random_costs():
    """Any pairwise costs (not only distances): the MILP's closers and ties are exact."""
    rng = np.random.default_rng(7)
    for k in range(10):
        K = 2
        N = int(rng.integers(8, 10))
        P, E = random_case(rng, N, K)
        cost = rng.integers(0, 4, (N, K)).astype(float)  # many exact ties
        compare_with_brute_force(P, E, "max" if k % 2 else "sum", cost, costs=cost)


@pytest.mark.parametrize("N", [8, pytest.param(10, marks=pytest.mark.slow)])
def test_exact_matches_brute_force_three_evaders(N):
    rng = np.random.default_rng(3 + N)
    for k in range(2 if N < 10 else 6):
        P, E = random_case(rng, N, 3)
        # pull the evaders together so that a complete split is likely but not certain
        E = 0.3 * E
        cost = distance_costs(P, E, 0.0, 1.0, 0.0)
        compare_with_brute_force(P, E, "max" if k % 2 else "sum", cost)


@pytest.mark.slow
@pytest.mark.parametrize("objective", ["max", "sum"])
def test_exact_matches_brute_force_sweep(objective):
    rng = np.random.default_rng(1616)
    for k in range(300):
        K = 3 if k % 30 == 0 else int(rng.integers(1, 3))
        N = 10 if K == 3 else int(rng.integers(4, 10))
        P, E = random_case(rng, N, K)
        cost = distance_costs(P, E, 5.0, 1.1, 1.0)
        compare_with_brute_force(
            P, E, objective, cost, capture_radius=5.0, pursuer_speed=1.1, evader_speeds=1.0
        )


def test_brute_force_validity_is_find_egp():
    """The brute force's notion of a covering team is find_egp's (on random sub-teams)."""
    rng = np.random.default_rng(11)
    agree = 0
    for _ in range(25):
        P, E = random_case(rng, 8, 1)
        table = valid_team_table(P, E[0])
        for mask in rng.integers(1, 256, 6).tolist():
            team = [i for i in range(8) if mask >> i & 1]
            if len(team) < 4:
                continue
            assert find_egp(P[team], E[0], 4).exists == bool(table[mask])
            agree += 1
    assert agree > 50


# -- reasons when no complete split exists ---------------------------------------------------


def ring(n: int, radius: float, centre=(0.0, 0.0), phase: float = 0.1) -> np.ndarray:
    t = phase + 2 * np.pi * np.arange(n) / n
    return np.column_stack([np.cos(t), np.sin(t)]) * radius + np.asarray(centre)


def test_uncovered_evader_outside_every_hull_is_named():
    P = np.vstack([ring(4, 50.0), ring(4, 60.0, phase=0.5)])
    E = np.array([[0.0, 0.0], [500.0, 0.0], [5.0, 5.0]])
    for fn in (assign_exact, assign_greedy):
        a = fn(P, E, partial=True)
        assert a.uncovered == (1,)
        assert a.reasons[0].startswith("evader 1: no EGP even with all 8 pursuers")
        assert "not strictly encircled" in a.reasons[0]
        assert a.covered == (0, 2) and not a.complete
        check_valid(a, P, E, predicted_capture_times(P, E))
        lines = a.summary().splitlines()
        assert len(lines) == 4 and lines[2] == a.reasons[0]
        assert lines[1].startswith(f"evader 0: guardians {list(a.guardians[0])}")


def test_too_few_pursuers_for_every_evader():
    P = ring(7, 50.0)
    E = np.array([[1.0, 0.0], [-1.0, 2.0]])
    a = assign_exact(P, E, partial=True)
    assert len(a.covered) == 1 and len(a.uncovered) == 1
    (j,) = a.uncovered
    assert a.reasons[0].startswith(f"evader {j}: admits an EGP on its own")
    assert "at most 1 of the 2" in a.reasons[0] and "7 pursuers" in a.reasons[0]
    # without partial no team is formed but the same evader is named
    b = assign_exact(P, E)
    assert b.teams == ((), ()) and b.unassigned == tuple(range(7))
    assert b.uncovered == a.uncovered and b.reasons == a.reasons
    assert math.isnan(b.value)


def test_fewer_pursuers_than_sectors():
    a = assign_exact(ring(3, 10.0), np.zeros(2))
    assert a.uncovered == (0,) and "needs 4 pursuers, there are 3" in a.reasons[0]


def test_single_evader_form_and_find_egp_agree():
    P = np.array([[10.0, 90.0], [-60.0, 80.0], [-90.0, -90.0], [90.0, -10.0], [-90.0, 30.0]])
    a = assign_exact(P, [0.0, 0.0], capture_radius=5.0)
    egp = find_egp(P, [0.0, 0.0], 4)
    assert a.complete and a.guardians == (tuple(int(i) for i in egp.pursuers),)
    assert a.teams == ((0, 1, 2, 3, 4),)


# -- greedy ---------------------------------------------------------------------------------


@pytest.mark.parametrize("starts", [6, pytest.param(200, marks=pytest.mark.slow)])
def test_greedy_is_valid_and_close_to_exact(starts):
    rng = np.random.default_rng(5)
    ratios, lost = [], 0
    for _ in range(starts):
        K = int(rng.integers(2, 4))
        N = int(rng.integers(4 * K, 4 * K + 5))
        P, E = random_case(rng, N, K)
        cost = distance_costs(P, E, 5.0, 1.1, 1.0)
        kw = {"capture_radius": 5.0, "pursuer_speed": 1.1, "evader_speeds": 1.0}
        g = assign_greedy(P, E, partial=True, **kw)
        x = assign_exact(P, E, partial=True, **kw)
        check_valid(g, P, E, cost)
        assert g.method == "greedy" and x.method == "exact"
        assert len(g.covered) <= len(x.covered)
        if len(g.covered) < len(x.covered):
            lost += 1
        elif g.covered:
            assert g.value >= x.value - 1e-9 * max(1.0, x.value)
            ratios.append(g.value / x.value)
    # measured (200 starts): greedy misses ~3 % of the complete splits, its objective is
    # the exact one in ~95 % of the starts and at most ~1.3 times it
    assert lost <= max(1, starts // 15)
    assert max(ratios) <= 1.5 and np.mean(ratios) <= 1.05


def test_greedy_large_is_valid():
    # its speed is a benchmark figure (benchmarks/), not a timed assertion here
    rng = np.random.default_rng(50)
    P, E = random_case(rng, 50, 5)
    g = assign_greedy(P, E, capture_radius=5.0)
    check_valid(g, P, E, predicted_capture_times(P, E, capture_radius=5.0))
    assert g.complete


# -- determinism, validation, serialisation --------------------------------------------------


def test_same_input_same_assignment():
    rng = np.random.default_rng(9)
    P, E = random_case(rng, 10, 2)
    for fn in (assign_exact, assign_greedy):
        a, b = fn(P, E), fn(P, E)
        assert a == b  # seconds is not compared
        assert a.to_dict() == b.to_dict()  # bit for bit, NaN as None


def test_to_dict_round_trips_the_teams():
    import json

    rng = np.random.default_rng(2)
    P, E = random_case(rng, 10, 2)
    a = assign_exact(P, E, partial=True)
    d = json.loads(json.dumps(a.to_dict()))
    assert d["teams"] == [list(t) for t in a.teams] and d["method"] == "exact"
    assert all(a.team_of(i) in (-1, *range(2)) for i in range(10))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"objective": "min"}, "objective must be one of"),
        ({"sectors": 3}, "sectors must be >= 4"),
        ({"pursuer_speed": 1.0}, "give both pursuer_speed and evader_speeds"),
        ({"pursuer_speed": 1.0, "evader_speeds": 1.0}, r"evader_speeds must be < pursuer_speed"),
        ({"costs": np.ones((3, 1))}, r"costs must have shape \(5, 1\)"),
        ({"costs": -np.ones((5, 1))}, "costs must be finite and >= 0"),
        ({"capture_radius": -1.0}, "capture_radius must be >= 0"),
    ],
)
def test_bad_arguments_raise(kwargs, match):
    P = ring(5, 10.0)
    for fn in (assign_exact, assign_greedy):
        with pytest.raises(ValidationError, match=match):
            fn(P, np.zeros(2), **kwargs)


def test_bad_positions_raise():
    with pytest.raises(ValidationError, match="evaders must have shape"):
        assign_exact(ring(5, 1.0), np.zeros((2, 3)))
    with pytest.raises(ValidationError, match="pursuers must be finite"):
        assign_greedy([[np.nan, 0.0]] * 5, np.zeros(2))
    with pytest.raises(ValidationError, match="N \\* E <= MAX_EXACT_SIZE"):
        assign_exact(np.zeros((101, 2)) + 1.0, np.zeros((2, 2)))
