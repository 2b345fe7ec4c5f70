"""Frozen results hold read-only arrays: Episode, TeamEpisode and EGP refuse writes."""

from __future__ import annotations

import numpy as np
import pytest

from encircle import Scenario, find_egp, simulate
from encircle.episode import Episode
from encircle.teams.episode import TeamEpisode

EPISODE_ARRAYS = (
    "pursuers",
    "evader",
    "pursuer_inputs",
    "evader_inputs",
    "encircled",
    "hull_margin",
    "nearest_distance",
    "compute_time",
)


@pytest.fixture(scope="module")
def ep() -> Episode:
    return simulate(Scenario.paper(), "egp-tmpc", seed=0)


def test_episode_arrays_refuse_writes_and_summary_is_unchanged(ep: Episode) -> None:
    before = ep.summary()
    assert ep.encirclement_kept
    with pytest.raises(ValueError, match="read-only"):
        ep.encircled[0] = False
    for name in EPISODE_ARRAYS:
        arr = getattr(ep, name)
        assert not arr.flags.writeable, name
        with pytest.raises(ValueError, match="read-only"):
            arr[...] = 0
    with pytest.raises(ValueError, match="read-only"):
        ep.pursuers += 1.0
    with pytest.raises(ValueError, match="read-only"):
        np.copyto(ep.hull_margin, 0.0)
    assert ep.summary() == before and ep.encirclement_kept


def test_double_integrator_velocities_are_read_only() -> None:
    sc = Scenario.paper().with_(dynamics="double-integrator", accel_limit=0.3)
    di = simulate(sc, "egp-tmpc", seed=0, max_steps=3)
    assert di.pursuer_velocities is not None
    with pytest.raises(ValueError, match="read-only"):
        di.pursuer_velocities[0, 0, 0] = 1.0


def test_the_caller_arrays_are_left_writable(ep: Episode) -> None:
    """Episode keeps read-only views: the arrays given to it are not frozen."""
    margin = np.array(ep.hull_margin)
    again = Episode(**{**ep.__dict__, "hull_margin": margin})
    assert margin.flags.writeable and not again.hull_margin.flags.writeable
    np.testing.assert_array_equal(again.hull_margin, ep.hull_margin)


def test_a_copy_is_writable(ep: Episode) -> None:
    P = ep.pursuers.copy()
    P[0] = 0.0
    assert ep.pursuers[0].any()


def test_team_episode_arrays_refuse_writes(ep: Episode) -> None:
    team = TeamEpisode.from_episode(ep)
    before = team.summary()
    for name in (
        "pursuers",
        "evaders",
        "pursuer_inputs",
        "evader_inputs",
        "active",
        "guaranteed",
        "encircled",
        "hull_margin",
        "team_of",
        "guardian",
        "compute_time",
    ):
        arr = getattr(team, name)
        with pytest.raises(ValueError, match="read-only"):
            arr[...] = 0
    assert team.summary() == before


def test_egp_arrays_refuse_writes() -> None:
    sc = Scenario.paper()
    egp = find_egp(sc.pursuers, sc.evader)
    assert egp.exists
    want = egp.pursuers.copy()
    with pytest.raises(ValueError, match="read-only"):
        egp.pursuers[0] = 3
    with pytest.raises(ValueError, match="read-only"):
        egp.widths[0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        egp.evader[0] = 1.0
    np.testing.assert_array_equal(find_egp(sc.pursuers, sc.evader).pursuers, want)
    none = find_egp(np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [4.0, 0.0]]), [0.0, 0.0])
    assert not none.exists
    with pytest.raises(ValueError, match="read-only"):
        none.evader[0] = 1.0
