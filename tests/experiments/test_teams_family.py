"""The "teams" family: starts with several evaders, a valid split, and the sweep's rows."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from encircle.errors import ValidationError
from encircle.experiments.families import (
    TEAM_FAMILIES,
    sample_scenario,
    sample_teams_start,
    team_evaders,
)
from encircle.experiments.plan import Plan, builtin_plans, load_plan
from encircle.geometry import hull_margin
from encircle.partition import find_egp
from encircle.teams import split_pursuers


def test_team_evaders_rule() -> None:
    assert [team_evaders(n) for n in (6, 10, 14, 18)] == [1, 2, 3, 4]


def test_sampled_start_admits_a_valid_split() -> None:
    rng = np.random.default_rng(3)
    rej: Counter[str] = Counter()
    sc = sample_teams_start(rng, n_evaders=2, n_pursuers=10, rejections=rej)
    assert sc.n_evaders == 2 and sc.n_pursuers == 10
    for e in sc.evader_positions:  # each evader strictly inside all pursuers' hull, not caught
        assert hull_margin(sc.pursuers, e) > 0
        assert np.min(np.linalg.norm(sc.pursuers - e, axis=1)) > sc.capture_radius
    split = split_pursuers(sc)
    seen: set[int] = set()
    for j, team in enumerate(split.teams):  # disjoint teams, each with an EGP (Algorithm 1)
        assert team and not (seen & set(team))
        seen |= set(team)
        assert find_egp(sc.pursuers[list(team)], sc.evader_positions[j], 4).exists
    again = sample_teams_start(np.random.default_rng(3), n_evaders=2, n_pursuers=10)
    assert np.array_equal(again.pursuers, sc.pursuers)
    assert np.array_equal(again.evader_positions, sc.evader_positions)


def test_family_dispatch_and_errors() -> None:
    assert "teams" in TEAM_FAMILIES
    sc = sample_scenario("teams", np.random.default_rng(0), n_pursuers=10)
    assert sc.n_evaders == 2
    with pytest.raises(ValidationError, match="sectors \\* n_evaders"):
        sample_teams_start(np.random.default_rng(0), n_evaders=3, n_pursuers=10)


def test_teams_plan_is_built_in() -> None:
    assert "teams" in builtin_plans()
    plan = load_plan("teams")
    assert plan.axes.family == ("teams",) and plan.axes.n_pursuers == (10, 14)
    assert "split" in plan.axes.evader and "voronoi" in plan.axes.strategy


@pytest.mark.slow
def test_play_teams_row() -> None:
    from encircle.experiments.executors import play

    plan = Plan.from_dict(
        {
            "name": "t",
            "seeds": 1,
            "axes": {
                "family": ["teams"],
                "n_pursuers": [10],
                "strategy": ["egp-tmpc"],
                "evader": ["split"],
            },
            "scenario": {"max_steps": 800},
        }
    )
    spec = next(iter(plan.episodes()))
    row = play(spec)
    assert row.status == "played" and row.captured and row.encirclement_kept
    assert row.capture_step is not None and row.capture_step <= row.steps
