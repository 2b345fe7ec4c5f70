"""The E-evader falsifier on strategies that guarantee nothing (voronoi, direct-charge).

A baseline has no guaranteed step, so it is scored by its hull margin over the active
steps and a loss is an active evader outside its team's closed hull; egp-tmpc keeps the
owed-steps rule, bit for bit. Every margin here is recomputed independently of the
library's geometry: the team's hull by :class:`scipy.spatial.ConvexHull`, the signed
distance by explicit segment distances.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull, QhullError

import encircle
from encircle.cli import main
from encircle.errors import ValidationError
from encircle.teams import TeamEpisode, simulate_teams
from encircle.verify import falsify_teams
from encircle.verify.teams import DEFAULT_SEEDS, lost_evaders, score, scored_steps

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "teams.toml"
SC = encircle.load_scenario(EXAMPLE).with_(max_steps=200)
BASELINES = ("direct-charge", "voronoi")


def _segment_distance(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = b - a
    den = float(d @ d)
    s = 0.0 if den == 0.0 else min(1.0, max(0.0, float((q - a) @ d) / den))
    return float(np.linalg.norm(q - (a + s * d)))


def _margin(points: np.ndarray, q: np.ndarray) -> float:
    """Signed distance of ``q`` to the boundary of conv(points): + inside, - outside."""
    try:
        hull = ConvexHull(points)
    except QhullError:  # a point or a segment: no interior
        if len(points) == 1:
            return -float(np.linalg.norm(q - points[0]))
        far = np.argmax(np.linalg.norm(points - points[0], axis=1))
        lo = np.argmax(np.linalg.norm(points - points[far], axis=1))
        return -_segment_distance(q, points[far], points[lo])
    # equations: n . x + c <= 0 inside, n a unit outward normal
    offsets = hull.equations[:, :2] @ q + hull.equations[:, 2]
    if np.all(offsets <= 0):
        return float(-offsets.max())
    v = points[hull.vertices]  # counter-clockwise in 2-D
    return -min(_segment_distance(q, v[i], v[(i + 1) % len(v)]) for i in range(len(v)))


def _independent(ep: TeamEpisode) -> tuple[float, bool, np.ndarray]:
    """(min margin over active steps with a team, any outside, margins (T+1, E) or NaN)."""
    T1, E = ep.active.shape
    m = np.full((T1, E), np.nan)
    for t in range(T1):
        for j in range(E):
            members = np.flatnonzero(ep.team_of[t] == j)
            if ep.active[t, j] and members.size:
                m[t, j] = _margin(ep.pursuers[t, members], ep.evaders[t, j])
    scored = np.isfinite(m)
    worst = float(m[scored].min()) if scored.any() else math.inf
    # no margin in the tolerance band: "outside" is then unambiguous
    assert not np.any((m[scored] < 0) & (m[scored] > -1e-6))
    return worst, bool(np.any(m[scored] < 0)), m


@pytest.mark.parametrize("strategy", BASELINES)
def test_review_reproduction_reports_the_hull_losses(strategy: str) -> None:
    res = falsify_teams(SC, strategy, budget=12, seed=0)
    assert res.rule == "hull"
    assert math.isfinite(res.worst_margin)
    text = res.summary()
    assert "inf" not in text and "no guarantee, baseline" in text
    worst, outside, m = _independent(res.best)
    assert res.worst_margin == pytest.approx(worst, abs=1e-9)
    assert np.array_equal(np.isfinite(m), scored_steps(res.best))
    assert bool(lost_evaders(res.best)) == outside
    if strategy == "direct-charge":  # widest-gap alone already leaves both hulls
        assert res.losses > 0 and res.worst_margin < 0
        assert f"{res.losses} losses" in text


@pytest.mark.parametrize("strategy", BASELINES)
def test_baseline_seed_rollouts_match_an_independent_count(strategy: str) -> None:
    # a budget of the seeds only: every rollout is a closed-loop seed, replayed here
    res = falsify_teams(SC, strategy, budget=len(DEFAULT_SEEDS), seed=0)
    worsts, lost = [], 0
    for name in DEFAULT_SEEDS:
        ep = simulate_teams(SC, strategy, name, seed=0)
        worst, outside, _ = _independent(ep)
        worsts.append(worst)
        lost += outside
    assert res.rollouts == len(DEFAULT_SEEDS)
    assert res.losses == lost
    assert res.worst_margin == pytest.approx(min(worsts), abs=1e-9)


def test_direct_charge_vs_widest_gap_leaves_both_hulls() -> None:
    ep = simulate_teams(SC, "direct-charge", "widest-gap", seed=0)
    worst, outside, m = _independent(ep)
    assert outside and worst < 0
    per_evader = np.nanmin(m, axis=0)
    assert np.all(per_evader < 0)  # the review's -2.14 and -2.77
    assert score(ep)[0] == pytest.approx(worst, abs=1e-9)
    assert lost_evaders(ep) == (0, 1)
    text = ep.summary()
    head = text.splitlines()[0]
    assert "guarantees lost" not in head and "no guarantee (baseline)" in head
    n_steps = int(np.sum(np.isfinite(m) & (m < 0)))
    assert f"2 of 2 evaders outside their team's hull, at {n_steps} evader-steps" in head
    for j in range(2):
        assert f"min margin {per_evader[j]:.4g}" in text.splitlines()[1 + j]


def _old_rule(ep: TeamEpisode) -> tuple[float, bool]:
    """The scoring rule before baselines were scored: the owed steps only."""
    owed = ep.active & ep.guaranteed
    m = ep.hull_margin[owed]
    return (float(m.min()) if m.size else math.inf), bool(np.any(owed & ~ep.encircled))


@pytest.mark.parametrize("seed", [0, 1])
def test_egp_tmpc_keeps_the_owed_rule(seed: int) -> None:
    res = falsify_teams(SC, "egp-tmpc", budget=len(DEFAULT_SEEDS), seed=seed)
    assert res.rule == "guarantee"
    olds = [_old_rule(simulate_teams(SC, "egp-tmpc", n, seed=seed)) for n in DEFAULT_SEEDS]
    assert res.worst_margin == min(w for w, _ in olds)  # bit for bit
    assert res.losses == sum(lost for _, lost in olds) == 0
    assert res.summary().startswith(f"teams: egp-tmpc, {len(DEFAULT_SEEDS)} rollouts: 0 losses")


def test_no_scored_step_is_said_in_words() -> None:
    res = falsify_teams(SC, "direct-charge", budget=1, seed_evaders=("straight",), seed=0)
    for rule in ("hull", "guarantee"):
        empty = dataclasses.replace(res, worst_margin=math.inf, rule=rule)
        text = empty.summary()
        assert "inf" not in text and "no step scored" in text


def test_score_rule_is_checked() -> None:
    ep = simulate_teams(SC.with_(max_steps=3), "voronoi", "straight", seed=0)
    with pytest.raises(ValidationError, match=r"rule must be one of .* got 'owed'"):
        score(ep, rule="owed")
    # forcing the guarantee rule on a baseline: nothing owed, so nothing scored
    assert score(ep, rule="guarantee")[0] == math.inf
    assert math.isfinite(score(ep)[0])


def test_cli_verify_points_to_falsify_teams(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["verify", "--scenario", str(EXAMPLE), "--no-plot"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert "encircle.verify.falsify_teams" in err and "simulate_teams for several" not in err


def test_one_list_of_guaranteed_strategies() -> None:
    # the episode's rule (summary, falsifier, figures) and the team game read one constant
    from encircle.teams import GUARANTEED_STRATEGIES, episode, play

    assert play.GUARANTEED_STRATEGIES is episode.GUARANTEED_STRATEGIES is GUARANTEED_STRATEGIES
    assert GUARANTEED_STRATEGIES == ("egp-tmpc", "egp-tmpc-paper")
