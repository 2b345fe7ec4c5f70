"""The multi-evader game rules: capture, per-team encirclement, release, re-partition."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from encircle import ValidationError, find_egp
from encircle.assignment import assign_exact, assign_greedy
from encircle.multi import (
    MultiState,
    Team,
    advance,
    captured_now,
    encirclement_kept,
    encirclement_margins,
    initial_state,
    release,
    repartition,
)


def ring(n: int, radius: float, centre=(0.0, 0.0), phase: float = 0.1) -> np.ndarray:
    t = phase + 2 * np.pi * np.arange(n) / n
    return np.column_stack([np.cos(t), np.sin(t)]) * radius + np.asarray(centre)


P2 = np.vstack([ring(4, 20.0, (-50.0, 0.0)), ring(4, 20.0, (50.0, 0.0)), [[50.0, 30.0]]])
E2 = np.array([[-50.0, 0.0], [50.0, 0.0]])
A2 = assign_exact(P2, E2)


def two_teams() -> tuple[np.ndarray, np.ndarray, MultiState]:
    """Evader 0 at (-50, 0) ringed by pursuers 0-3, evader 1 at (50, 0) by 4-7 (+ chaser 8)."""
    assert A2.complete
    return P2.copy(), E2.copy(), initial_state(A2)


def test_compact_teams_on_the_two_rings():
    """With tied objectives the exact split keeps each ring with its own evader."""
    assert A2.teams == ((0, 1, 2, 3), (4, 5, 6, 7, 8))
    assert set(A2.guardians[0]) == {0, 1, 2, 3} and set(A2.guardians[1]) == {4, 5, 6, 7}


def scipy_margin(points: np.ndarray, q: np.ndarray) -> float:
    """Signed distance to the hull boundary from scipy's facet equations (inside only)."""
    hull = ConvexHull(points)
    return float(np.min(-(hull.equations[:, :2] @ q + hull.equations[:, 2])))


# -- capture ---------------------------------------------------------------------------------


def test_capture_is_per_evader_and_by_any_pursuer():
    rng = np.random.default_rng(0)
    for _ in range(50):
        P, E, state = two_teams()
        P = P + rng.normal(0.0, 15.0, P.shape)
        r_c = float(rng.uniform(1.0, 25.0))
        got = captured_now(P, E, r_c, state)
        want = np.linalg.norm(P[:, None, :] - E[None, :, :], axis=2).min(axis=0) <= r_c
        np.testing.assert_array_equal(got, want)


def test_capture_radius_is_closed_and_captured_evaders_leave():
    P, E, state = two_teams()
    P = P.copy()
    P[4] = E[0] + [5.0, 0.0]  # a pursuer of team 1 reaches evader 0 at exactly r_c
    out = advance(state, P, E, 5.0)
    assert out.captured == (0,)
    # margins are those of the teams that played the step, the captured evader's included
    np.testing.assert_array_equal(out.margins, encirclement_margins(P, E, state))
    assert out.kept == tuple(encirclement_kept(P, E, state))
    assert out.state.active == (False, True) and out.state.teams[0].members == ()
    # evader 0 never comes back, even with a pursuer on top of it
    P[0] = E[0]
    again = advance(out.state, P, E, 5.0)
    assert again.captured == () and again.state.active == (False, True)
    assert np.isnan(again.margins[0]) and again.kept[0]


# -- encirclement ------------------------------------------------------------------------------


def test_encirclement_counts_only_the_evaders_own_team():
    P, E, state = two_teams()
    # move evader 1 into team 0's ring: encircled by team 0, not by its own team
    E2 = E.copy()
    E2[1] = [-45.0, 0.0]
    m = encirclement_margins(P, E2, state)
    kept = encirclement_kept(P, E2, state)
    assert m[1] < 0 and not kept[1]
    assert m[0] > 0 and kept[0]
    members = list(state.teams[0].members)
    assert m[0] == pytest.approx(scipy_margin(P[members], E2[0]), rel=1e-9)


def test_margins_match_scipy_on_random_teams():
    rng = np.random.default_rng(4)
    checked = 0
    for _ in range(10):
        P = rng.uniform(-100, 100, (14, 2))
        E = rng.uniform(-30, 30, (3, 2))
        state = initial_state(assign_greedy(P, E, partial=True))
        for guardians_only in (False, True):
            m = encirclement_margins(P, E, state, guardians_only=guardians_only)
            for j, team in enumerate(state.teams):
                if not team.guaranteed:
                    assert np.isnan(m[j])
                    continue
                who = list(team.guardians if guardians_only else team.members)
                assert m[j] > 0  # at t = 0 every covered evader is strictly inside
                assert m[j] == pytest.approx(scipy_margin(P[who], E[j]), rel=1e-9)
                checked += 1
    assert checked > 40


# -- release -----------------------------------------------------------------------------------


def test_release_cannot_break_another_teams_guarantee():
    rng = np.random.default_rng(16)
    cases = 0
    for _ in range(12):
        P = rng.uniform(-100, 100, (13, 2))
        E = rng.uniform(-30, 30, (3, 2))
        a = assign_greedy(P, E)
        if not a.complete:
            continue
        state = initial_state(a)
        P = P + rng.normal(0.0, 5.0, P.shape)  # the game has moved on
        E = E + rng.normal(0.0, 5.0, E.shape)
        before = encirclement_margins(P, E, state)
        cap = np.zeros(3, dtype=bool)
        cap[int(rng.integers(3))] = True
        new = release(state, cap, P, E)
        after = encirclement_margins(P, E, new)
        (c,) = np.flatnonzero(cap)
        freed = set(state.teams[c].members)
        for j in range(3):
            if j == c:
                assert not new.active[j] and new.teams[j].members == ()
                continue
            old, now = state.teams[j], new.teams[j]
            assert now.guardians == old.guardians and now.partition is old.partition
            assert set(old.chasers) <= set(now.chasers)
            assert set(now.members) - set(old.members) <= freed  # only released pursuers join
            assert after[j] >= before[j] - 1e-12  # the hull only grows
        # every released pursuer joined the nearest remaining evader, as a chaser
        live = [j for j in range(3) if j != c]
        for i in freed:
            d = [np.linalg.norm(P[i] - E[j]) for j in live]
            assert new.team_of(i) == live[int(np.argmin(d))]
            assert i in new.teams[new.team_of(i)].chasers
        cases += 1
    assert cases > 8


def test_release_prefers_evaders_without_guarantee():
    P, E, state = two_teams()
    E3 = np.vstack([E, [[0.0, 500.0]]])
    teams = (*state.teams, Team(2))  # evader 2 has no team, far from everyone
    state3 = MultiState(teams, (True, True, True))
    new = release(state3, [True, False, False], P, E3)
    assert new.teams[2].chasers == state.teams[0].members and not new.teams[2].guaranteed
    assert new.teams[1] == state.teams[1]


def test_release_of_the_last_evader_makes_pursuers_idle():
    P, E, state = two_teams()
    s1 = release(state, [True, False], P, E)
    s2 = release(s1, [False, True], P, E)
    assert s2.done and s2.idle == tuple(range(9))
    assert all(t.members == () for t in s2.teams)


def test_release_without_capture_returns_the_same_state():
    P, E, state = two_teams()
    assert release(state, [False, False], P, E) is state


# -- re-partition ------------------------------------------------------------------------------


class Recorder:
    def __init__(self, refuse: tuple[int, int] | None = None) -> None:
        self.calls: list[tuple[int, int, int]] = []
        self.refuse = refuse

    def __call__(self, pursuer, sector, partition, evader):
        self.calls.append((pursuer, sector, evader))
        assert partition.is_encirclement_guaranteed()
        return (pursuer, sector) != self.refuse


def test_repartition_asks_every_new_guardian_and_then_switches():
    P, E, state = two_teams()
    s = release(state, [True, False], P, E)  # team 1 now has chasers 0-3 and 8
    team = s.teams[1]
    check = Recorder()
    res = repartition(team, P, E[1], check)
    assert res.accepted and res.team.evader == 1
    egp = find_egp(P[list(team.members)], E[1], 4)
    want = tuple(team.members[int(k)] for k in egp.pursuers)
    assert res.team.guardians == want
    assert check.calls == [(i, m, 1) for m, i in enumerate(want)]
    assert set(res.team.members) == set(team.members)
    part = res.team.partition
    assert part is not None
    np.testing.assert_array_equal(part.sector_of(P[list(want)], E[1]), range(4))


def test_repartition_refused_keeps_the_team_exactly():
    P, E, state = two_teams()
    team = release(state, [True, False], P, E).teams[1]
    first = repartition(team, P, E[1], Recorder())
    g = first.team.guardians
    check = Recorder(refuse=(g[2], 2))
    res = repartition(team, P, E[1], check)
    assert not res.accepted and res.team is team
    assert f"pursuer {g[2]} cannot take sector 2" in res.reason
    assert len(check.calls) == 3  # stops at the first refusal


def test_repartition_can_give_an_unguarded_team_its_guarantee():
    P = ring(5, 30.0)
    team = Team(0, (), (0, 1, 2, 3, 4))
    res = repartition(team, P, [0.0, 0.0], Recorder())
    assert res.accepted and res.team.guaranteed and len(res.team.guardians) == 4


def test_repartition_without_egp_is_refused():
    P = np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 1.0], [4.0, 2.0]])
    team = Team(0, (), (0, 1, 2, 3))
    check = Recorder()
    res = repartition(team, P, [-5.0, 0.0], check)
    assert not res.accepted and res.team is team and "no EGP" in res.reason
    assert check.calls == []
    few = repartition(Team(0, (), (0, 1)), P, [0.0, 0.0], check)
    assert not few.accepted and "needs 4" in few.reason


# -- state and validation -----------------------------------------------------------------------


def test_initial_state_mirrors_the_assignment():
    a = A2
    state = initial_state(a)
    for j, team in enumerate(state.teams):
        assert team.guardians == a.guardians[j] and team.chasers == a.chasers[j]
        assert team.partition is a.partitions[j]
    assert state.active == (True, True) and state.idle == ()


def test_invalid_teams_and_states_raise():
    with pytest.raises(ValidationError, match="both guardian and chaser"):
        Team(0, (1, 2, 3, 4), (4,))
    with pytest.raises(ValidationError, match="must not repeat"):
        Team(0, (1, 1, 2, 3))
    with pytest.raises(ValidationError, match="evader must be >= 0"):
        Team(-1)
    with pytest.raises(ValidationError, match=r"pursuers \[2\] are in two teams"):
        MultiState((Team(0, (), (1, 2)), Team(1, (), (2,))), (True, True))
    with pytest.raises(ValidationError, match="must be a Team of evader 1"):
        MultiState((Team(0), Team(0)), (True, True))
    with pytest.raises(ValidationError, match="is captured but its team"):
        MultiState((Team(0, (), (1,)),), (False,))
    P, E, state = two_teams()
    with pytest.raises(ValidationError, match=r"evaders must be finite \(2, 2\)"):
        captured_now(P, E[:1], 5.0, state)
    with pytest.raises(ValidationError, match="teams name pursuer 8"):
        encirclement_margins(P[:5], E, state)
    with pytest.raises(ValidationError, match="captured must have one flag per evader"):
        release(state, [True], P, E)
    with pytest.raises(ValidationError, match="capture_radius must be finite"):
        captured_now(P, E, -1.0, state)
    part = state.teams[0].partition
    with pytest.raises(ValidationError, match="partition has 4 sectors but there are 3"):
        Team(0, (0, 1, 2), (), part)
