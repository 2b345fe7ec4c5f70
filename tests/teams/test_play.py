"""simulate_teams: E = 1 equals simulate, per-team hulls checked independently, release rules."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from encircle.errors import EncircleError, InfeasibleError, ScenarioError, ValidationError
from encircle.scenario import Scenario
from encircle.simulate import simulate
from encircle.teams import TeamEpisode, simulate_teams, split_pursuers


def ring(n: int, radius: float, centre=(0.0, 0.0), phase: float = 0.1) -> np.ndarray:
    t = phase + 2 * np.pi * np.arange(n) / n
    return np.column_stack([np.cos(t), np.sin(t)]) * radius + np.asarray(centre)


#: Two evaders 70 apart, ringed by 5 pursuers of radius 20 and 32 (the nearest pursuers of
#: each evader are its own ring), so the teams close in fast and one capture comes first.
P2 = np.vstack([ring(5, 20.0, (-35.0, 0.0)), ring(5, 32.0, (35.0, 0.0), phase=0.4)])
SC2 = Scenario(pursuers=P2, evaders=[[-35.0, 0.0], [35.0, 0.0]], max_steps=400, name="two")


def hull_margin_scipy(points: np.ndarray, q: np.ndarray) -> float | None:
    """Signed distance to the hull boundary when q is inside (>= 0), else None (outside).

    From scipy's Qhull facet equations (unit outward normals): inside iff every
    ``n . q + b <= 0``, and then the margin is ``min(-(n . q + b))``.
    """
    h = ConvexHull(points)
    s = h.equations[:, :2] @ q + h.equations[:, 2]
    return float(-s.max()) if s.max() <= 0 else None


def in_hull_lp(points: np.ndarray, q: np.ndarray) -> bool:
    """q is a convex combination of points (LP feasibility, HiGHS)."""
    n = len(points)
    A_eq = np.vstack([points.T, np.ones(n)])
    res = linprog(np.zeros(n), A_eq=A_eq, b_eq=np.r_[q, 1.0], bounds=[(0, None)] * n)
    return bool(res.status == 0)


@pytest.mark.parametrize("strategy", ["egp-tmpc", "voronoi", "direct-charge"])
def test_one_evader_equals_simulate_bit_for_bit(strategy: str) -> None:
    sc = Scenario.paper()
    a = simulate(sc, strategy, "widest-gap", seed=3, max_steps=70)
    b = simulate_teams(sc, strategy, "widest-gap", seed=3, max_steps=70)
    assert b.capture_steps == (a.capture_step,)
    assert np.array_equal(a.pursuers, b.pursuers)
    assert np.array_equal(a.evader, b.evaders[:, 0])
    assert np.array_equal(a.pursuer_inputs, b.pursuer_inputs)
    assert np.array_equal(a.evader_inputs, b.evader_inputs[:, 0])
    assert np.array_equal(a.hull_margin, b.hull_margin[:, 0])
    assert np.array_equal(a.encircled, b.encircled[:, 0])


def test_one_evader_random_evader_same_streams() -> None:
    sc = Scenario.paper()
    a = simulate(sc, "egp-tmpc", "random", seed=11, max_steps=15)
    b = simulate_teams(sc, "egp-tmpc", "random", seed=11, max_steps=15)
    assert np.array_equal(a.evader, b.evaders[:, 0])
    assert np.array_equal(a.pursuers, b.pursuers)


def test_two_teams_hulls_against_scipy_and_lp() -> None:
    ep = simulate_teams(SC2, "egp-tmpc", "widest-gap", seed=0)
    assert ep.captured and ep.losses == ()
    checked = 0
    for t in range(ep.steps + 1):
        for j in range(2):
            if not ep.active[t, j]:
                assert np.isnan(ep.hull_margin[t, j])
                continue
            members = np.flatnonzero(ep.team_of[t] == j)
            pts, q = ep.pursuers[t, members], ep.evaders[t, j]
            # the guarantee is owed: the evader is in its own team's hull, LP says so too
            assert ep.guaranteed[t, j] and ep.encircled[t, j]
            assert in_hull_lp(pts, q)
            m = hull_margin_scipy(pts, q)
            assert m is not None and abs(m - ep.hull_margin[t, j]) <= 1e-9 * max(1.0, m)
            # and at the guarantee's strength (the closed hull): no negative margin at all
            assert ep.hull_margin[t, j] >= 0.0
            checked += 1
    assert checked > 20


def test_release_never_removes_a_guardian_and_teams_stay_disjoint() -> None:
    ep = simulate_teams(SC2, "egp-tmpc", "widest-gap", seed=0)
    first = min(c for c in ep.capture_steps if c is not None)
    assert first < ep.steps  # one capture happens before the end: a release is exercised
    for t in range(ep.steps):
        for j in range(2):
            if not ep.active[t + 1, j]:
                continue
            g_now = set(np.flatnonzero(ep.guardian[t] & (ep.team_of[t] == j)))
            g_next = set(np.flatnonzero(ep.guardian[t + 1] & (ep.team_of[t + 1] == j)))
            assert g_now == g_next  # guardians of a free evader never change (no re-partition)
            members_now = set(np.flatnonzero(ep.team_of[t] == j))
            assert members_now <= set(np.flatnonzero(ep.team_of[t + 1] == j))
    # after the first capture, the captured team's pursuers chase the other evader
    j_cap = int(np.argmin([c if c is not None else 10**9 for c in ep.capture_steps]))
    other = 1 - j_cap
    if ep.steps >= first + 1:
        released = np.flatnonzero(ep.team_of[first] == j_cap)
        assert np.all(ep.team_of[first + 1, released] == other)
        assert not np.any(ep.guardian[first + 1, released])


def test_split_matches_the_game_and_the_guardians_encircle() -> None:
    split = split_pursuers(SC2)
    assert split.complete
    ep = simulate_teams(SC2, "egp-tmpc", "straight", seed=1, max_steps=5, assignment=split)
    for j in range(2):
        assert set(np.flatnonzero(ep.team_of[0] == j)) == set(split.teams[j])
        g = np.flatnonzero(ep.guardian[0] & (ep.team_of[0] == j))
        assert len(g) == 4 and in_hull_lp(P2[g], SC2.evader_positions[j])


def test_baselines_assign_nearest_evader() -> None:
    ep = simulate_teams(SC2, "voronoi", "straight", seed=0, max_steps=3)
    d = np.linalg.norm(P2[:, None, :] - SC2.evader_positions[None], axis=2)
    assert np.array_equal(ep.team_of[0], np.argmin(d, axis=1))
    assert not ep.guaranteed.any() and ep.losses == ()


def test_determinism_same_seed_same_bits() -> None:
    a = simulate_teams(SC2, "egp-tmpc", "random", seed=5, max_steps=6)
    b = simulate_teams(SC2, "egp-tmpc", "random", seed=5, max_steps=6)
    for name in ("pursuers", "evaders", "hull_margin", "team_of", "evader_inputs"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True)
    c = simulate_teams(SC2, "egp-tmpc", "random", seed=6, max_steps=6)
    assert not np.array_equal(a.evaders, c.evaders)


def test_per_evader_speeds_project_each_evader() -> None:
    sc = SC2.with_(evader_speeds=[1.0, 0.5])
    ep = simulate_teams(sc, "egp-tmpc", "straight", seed=0, max_steps=4)
    steps = np.abs(ep.evader_inputs).max(axis=2)  # box norm
    assert np.allclose(steps[:, 0], 1.0) and np.allclose(steps[:, 1], 0.5)


def test_one_line_errors() -> None:
    with pytest.raises(ValidationError, match="strategy must be one of"):
        simulate_teams(SC2, "nope")
    with pytest.raises(ValidationError, match="assignment must be one of"):
        simulate_teams(SC2, assignment="best")
    with pytest.raises(ValidationError, match="lists 3 policies for 2 evaders"):
        simulate_teams(SC2, evaders=["straight"] * 3)
    with pytest.raises(ValidationError, match="partial must be True or False, got 'yes'"):
        simulate_teams(SC2, partial="yes")  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match="noise"):
        simulate_teams(SC2.with_(position_noise=0.1))
    di = SC2.with_(dynamics="double-integrator", accel_limit=0.5)
    with pytest.raises(ScenarioError, match="double-integrator"):
        simulate_teams(di)
    # 6 pursuers cannot give two disjoint EGPs of 4 sectors: which evader, and why
    few = Scenario(pursuers=ring(6, 30.0), evaders=[[0.0, 0.0], [3.0, 1.0]])
    with pytest.raises(InfeasibleError, match=r"cannot be covered") as info:
        simulate_teams(few)
    assert "\n" not in str(info.value)
    for exc in (ValidationError, InfeasibleError):
        assert issubclass(exc, EncircleError)


def test_partial_plays_the_covered_evader() -> None:
    few = Scenario(pursuers=ring(6, 30.0), evaders=[[0.0, 0.0], [3.0, 1.0]])
    ep = simulate_teams(few, "egp-tmpc", "straight", seed=0, max_steps=3, partial=True)
    assert ep.guaranteed[0].sum() == 1


def test_team_episode_type() -> None:
    ep = simulate_teams(SC2, "direct-charge", "split", seed=0, max_steps=3)
    assert isinstance(ep, TeamEpisode) and ep.n_evaders == 2 and ep.steps == 3


@pytest.mark.slow
@pytest.mark.parametrize("evaders", ["widest-gap", "split", "shared-gap", "team-look-ahead"])
def test_guarantee_on_random_starts(evaders: str) -> None:
    from encircle.experiments.families import sample_teams_start

    rng = np.random.default_rng(123)
    for k in range(6):
        sc = sample_teams_start(rng, n_evaders=2, n_pursuers=10, max_steps=800)
        ep = simulate_teams(sc, "egp-tmpc", evaders, seed=k)
        assert ep.losses == () and ep.captured, ep.summary()
        owed = ep.owed()
        for t, j in zip(*np.nonzero(owed), strict=True):
            members = np.flatnonzero(ep.team_of[t] == j)
            assert in_hull_lp(ep.pursuers[t, members], ep.evaders[t, j])


@pytest.mark.slow
def test_repartition_keeps_every_guarantee() -> None:
    from encircle.experiments.families import sample_teams_start

    rng = np.random.default_rng(9)
    accepted = 0
    for k in range(6):
        sc = sample_teams_start(rng, n_evaders=3, n_pursuers=14, max_steps=800)
        ep = simulate_teams(sc, "egp-tmpc", "split", seed=k, repartition=True)
        assert ep.losses == () and ep.captured, ep.summary()
        accepted += sum(1 for e in ep.info["events"] if e.get("accepted"))
        for e in ep.info["events"]:
            if e.get("accepted"):
                t, j = e["t"], e["repartition"]
                if t + 1 <= ep.steps and ep.active[t + 1, j]:
                    g = set(np.flatnonzero(ep.guardian[t + 1] & (ep.team_of[t + 1] == j)))
                    assert g == set(e["guardians"])
    assert accepted >= 1


@pytest.mark.parametrize("strategy", ["egp-tmpc", "voronoi", "direct-charge"])
def test_one_evader_with_noise_equals_simulate(strategy: str) -> None:
    """Every strategy: the reset's sensing is drawn too (the baselines once missed it)."""
    sc = Scenario.paper().with_(position_noise=0.02, input_noise=0.01, pursuer_speed=1.3)
    a = simulate(sc, strategy, "random", seed=4, max_steps=40)
    b = simulate_teams(sc, strategy, "random", seed=4, max_steps=40)
    assert a.pursuers.tobytes() == b.pursuers.tobytes()
    assert a.pursuer_inputs.tobytes() == b.pursuer_inputs.tobytes()
    assert a.evader.tobytes() == np.ascontiguousarray(b.evaders[:, 0]).tobytes()
    assert a.hull_margin.tobytes() == np.ascontiguousarray(b.hull_margin[:, 0]).tobytes()


def test_an_unknown_evader_name_lists_the_team_evaders_too() -> None:
    from encircle.errors import RegistryError

    with pytest.raises(RegistryError, match=r"unknown evader 'bogus'.*team evaders.*split"):
        simulate_teams(SC2, "egp-tmpc", "bogus", seed=0)
    with pytest.raises(RegistryError, match=r"unknown evader 'bogus'"):
        simulate_teams(SC2, "egp-tmpc", ["straight", "bogus"], seed=0)


def test_one_evader_captured_at_the_start_has_simulates_margin() -> None:
    """Captured at t = 0 (no team is formed): judged against every pursuer, as simulate does."""
    sc = Scenario.paper().with_(evader=[10.0, 87.0])  # pursuer 0 at (10, 90), r_c = 5
    a = simulate(sc, "egp-tmpc", "straight", seed=0)
    b = simulate_teams(sc, "egp-tmpc", "straight", seed=0)
    assert a.capture_step == 0 and b.capture_steps == (0,)
    assert a.hull_margin.tobytes() == np.ascontiguousarray(b.hull_margin[:, 0]).tobytes()
    assert a.encircled.tolist() == b.encircled[:, 0].tolist() == [True]


@pytest.mark.parametrize("value", ["yes", 1, None])
def test_repartition_must_be_a_bool(value: object) -> None:
    with pytest.raises(ValidationError, match=f"repartition must be True or False, got {value!r}"):
        simulate_teams(Scenario.paper(), "egp-tmpc", "straight", seed=0, repartition=value)  # type: ignore[arg-type]
