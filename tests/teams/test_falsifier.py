"""The falsifier with E evaders: open-loop joint sequences, seeded search, no escape."""

from __future__ import annotations

import numpy as np
import pytest

from encircle.errors import ValidationError
from encircle.evaders.coordinated import TeamObservation
from encircle.scenario import Scenario
from encircle.verify.teams import TeamSequenceEvader, falsify_teams, score

P = np.array(
    [
        [-60, 20],
        [-60, -20],
        [-20, 20],
        [-20, -20],
        [20, 20],
        [20, -20],
        [60, 20],
        [60, -20],
        [0, 40],
    ],
    dtype=float,
)
SC = Scenario(pursuers=P, evaders=[[-40, 0], [40, 0]], max_steps=300, name="pair")


def test_sequence_evader_plays_its_headings() -> None:
    h = np.array([[0.0, np.pi / 2], [np.pi, -np.pi / 2]])
    ev = TeamSequenceEvader(h, segment_length=3)
    ev.reset(
        TeamObservation(0, SC.evader_positions, P, (True, True), ((), ()), (1.0, 1.0)),
        SC.limits,
        np.random.default_rng(0),
    )
    o = TeamObservation(4, SC.evader_positions, P, (True, True), ((), ()), (1.0, 0.5))
    u = ev(o)
    assert np.allclose(u[0], [-1.0, 0.0]) and np.allclose(u[1], [0.0, -0.5])
    with pytest.raises(ValidationError):
        TeamSequenceEvader(np.zeros(3))


@pytest.mark.slow
def test_falsifier_is_seeded_and_finds_no_escape() -> None:
    a = falsify_teams(SC, budget=4, seed_evaders=("split",), segments=2, seed=1)
    b = falsify_teams(SC, budget=4, seed_evaders=("split",), segments=2, seed=1)
    assert a.rollouts == 4 and a.losses == 0
    assert a.worst_margin == b.worst_margin and score(a.best) == score(b.best)
    assert a.worst_margin >= 0.0  # the closed hull of each team, margin 0: nothing below
    assert "rollouts" in a.summary()


def test_falsifier_budget_and_errors() -> None:
    res = falsify_teams(SC, budget=2, seed_evaders=("straight",), segments=1, max_steps=10)
    assert res.rollouts == 2 and res.losses == 0 and res.worst_policy in ("straight", "sequence")
    with pytest.raises(ValidationError, match="budget"):
        falsify_teams(SC, budget=0)


@pytest.mark.slow
def test_falsifier_on_random_starts() -> None:
    from encircle.experiments.families import sample_teams_start

    rng = np.random.default_rng(77)
    for k in range(3):
        sc = sample_teams_start(rng, n_evaders=3, n_pursuers=14, max_steps=800)
        res = falsify_teams(sc, budget=12, seed=k)
        assert res.losses == 0 and res.never_captured == 0, res.summary()
