"""The falsifier with ``E`` evaders: search joint evader inputs that break a team's hull.

:func:`falsify_teams` replays :func:`encircle.teams.simulate_teams` from the scenario's
start (same seed every time, so the teams are the same deterministic function of the
evaders' inputs) against candidate joint input sequences, played open loop by
:class:`TeamSequenceEvader`: ``segments`` segments of ``segment_length`` steps, each evader
at full speed (on the boundary of its ``W_j``) along one heading per segment, the last
heading kept after the sequence ends.

Objective. A rollout's score is the smallest hull margin, w.r.t. its own team, of any
evader over the steps its encirclement is owed (up to and including its capture, the
window of :attr:`~encircle.teams.episode.TeamEpisode.losses`); ties go to longer survival
(the last capture step, or the step limit when some evader is never captured). A rollout
in which some guaranteed evader leaves its team's closed hull (``losses``) is a **loss**.

Search, within ``budget`` rollouts: first the closed-loop seeds (``seed_evaders``: the
coordinated team policies and single policies for every evader), then random shooting
(headings uniform) for half the rest, then mutations of the best candidate so far (each
heading moved by a wrapped normal of ``sigma`` radians, or redrawn with probability 0.1).
Everything random comes from ``numpy.random.default_rng(seed)``: the same seed gives the
same result, bit for bit.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from encircle._validate import as_int
from encircle.errors import EncircleError, ValidationError
from encircle.evaders.coordinated import TeamEvader, TeamObservation
from encircle.scenario import Scenario
from encircle.teams.episode import TeamEpisode
from encircle.teams.play import simulate_teams

__all__ = [
    "TeamSequenceEvader",
    "TeamFalsifierResult",
    "falsify_teams",
    "score",
    "DEFAULT_SEEDS",
]

#: Closed-loop evaders played first by :func:`falsify_teams`.
DEFAULT_SEEDS: tuple[str, ...] = ("split", "shared-gap", "widest-gap", "straight")


class TeamSequenceEvader(TeamEvader):
    """Open-loop joint headings: ``headings[k, j]`` for evader ``j`` in segment ``k``.

    Parameters
    ----------
    headings : array_like, shape (S, E)
        Radians.
    segment_length : int
        Steps per segment (the last segment's heading is kept afterwards).
    """

    name = "team-sequence"

    def __init__(self, headings: Any, segment_length: int = 10) -> None:
        super().__init__()
        h = np.asarray(headings, dtype=float)
        if h.ndim != 2 or h.shape[0] < 1 or not np.all(np.isfinite(h)):
            raise ValidationError(f"headings must be finite (S, E) radians, got shape {h.shape}")
        self.headings = h
        self.segment_length = as_int(segment_length, "segment_length", minimum=1)

    def __call__(self, observation: TeamObservation) -> NDArray[np.float64]:
        """Full speed along this segment's heading, per evader."""
        sets = self._sets(observation)
        if observation.n_evaders != self.headings.shape[1]:
            raise ValidationError(
                f"headings are for {self.headings.shape[1]} evaders, the game has "
                f"{observation.n_evaders}"
            )
        k = min(observation.t // self.segment_length, self.headings.shape[0] - 1)
        out = np.zeros((observation.n_evaders, 2))
        for j, W in enumerate(sets):
            a = float(self.headings[k, j])
            out[j] = W.full_speed(np.array([math.cos(a), math.sin(a)]))
        return out


def score(episode: TeamEpisode) -> tuple[float, int]:
    """``(worst owed margin, -survival)``: smaller is a stronger attack."""
    owed = episode.owed()
    m = episode.hull_margin[owed]
    worst = float(m.min()) if m.size else math.inf
    last = episode.last_capture_step
    survival = episode.steps + 1 if last is None else last
    return worst, -survival


@dataclass(frozen=True)
class TeamFalsifierResult:
    """What :func:`falsify_teams` found.

    Attributes
    ----------
    scenario_name, strategy : str
    seed, rollouts : int
    losses : int
        Rollouts in which some guaranteed evader left its team's hull.
    worst_margin : float
        Smallest owed hull margin over all rollouts.
    worst_policy : str
        The candidate that reached it (a seed's name or ``"sequence"``).
    never_captured : int
        Rollouts in which some evader was not captured within the step limit.
    longest_survival : int
        Largest last-capture step over the rollouts (the step limit + 1 if not all caught).
    seconds : float
    best : TeamEpisode
        The strongest rollout, replayed.
    """

    scenario_name: str
    strategy: str
    seed: int
    rollouts: int
    losses: int
    worst_margin: float
    worst_policy: str
    never_captured: int
    longest_survival: int
    seconds: float
    best: TeamEpisode = field(repr=False, compare=False)

    def summary(self) -> str:
        """One line."""
        return (
            f"{self.scenario_name}: {self.strategy}, {self.rollouts} rollouts: {self.losses} "
            f"losses, worst margin {self.worst_margin:.4g} ({self.worst_policy}), "
            f"{self.never_captured} not all captured, longest survival {self.longest_survival}"
        )


def falsify_teams(
    scenario: Scenario,
    strategy: str = "egp-tmpc",
    *,
    budget: int = 24,
    segments: int = 6,
    segment_length: int = 10,
    sigma: float = 0.6,
    seed: int = 0,
    seed_evaders: tuple[str, ...] = DEFAULT_SEEDS,
    max_steps: int | None = None,
    **play: Any,
) -> TeamFalsifierResult:
    """Search joint evader input sequences for an escape from some team's hull.

    Parameters
    ----------
    scenario : Scenario
    strategy : str
        A strategy of :data:`encircle.teams.TEAM_STRATEGIES`.
    budget : int
        Rollouts in all (seeds included).
    segments, segment_length : int
        Shape of the open-loop candidates.
    sigma : float
        Heading perturbation (radians) of the mutation phase.
    seed : int
        Seeds the search and every rollout's game.
    seed_evaders : tuple of str
        Closed-loop evaders played first.
    max_steps : int, optional
        Step limit of every rollout.
    **play
        Passed to :func:`~encircle.teams.simulate_teams` (``assignment``, ...).

    Returns
    -------
    TeamFalsifierResult
    """
    budget = as_int(budget, "budget", minimum=1)
    S = as_int(segments, "segments", minimum=1)
    L = as_int(segment_length, "segment_length", minimum=1)
    if not (math.isfinite(sigma) and sigma >= 0):
        raise ValidationError(f"sigma must be finite and >= 0, got {sigma!r}")
    seed = as_int(seed, "seed", minimum=0)
    E = scenario.n_evaders
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    best: tuple[tuple[float, int], TeamEpisode, str, Any] | None = None
    rollouts = losses = never = 0
    longest = 0

    def run(spec: Any, label: str, headings: Any = None) -> None:
        nonlocal best, rollouts, losses, never, longest
        ep = simulate_teams(scenario, strategy, spec, seed=seed, max_steps=max_steps, **play)
        rollouts += 1
        losses += bool(ep.losses)
        never += not ep.captured
        key = score(ep)
        longest = max(longest, -key[1])
        if best is None or key < best[0]:
            best = (key, ep, label, headings)

    for name in seed_evaders[:budget]:
        try:
            run(name, name)
        except EncircleError as exc:
            raise ValidationError(f"seed evader {name!r} cannot play: {exc}") from exc
    left = budget - rollouts
    shoot = left // 2
    for _ in range(shoot):
        h = rng.uniform(0.0, 2.0 * math.pi, size=(S, E))
        run(TeamSequenceEvader(h, L), "sequence", h)
    while rollouts < budget:
        assert best is not None  # at least one rollout was played
        base = best[3] if best[3] is not None else rng.uniform(0.0, 2.0 * math.pi, size=(S, E))
        h = np.mod(base + rng.normal(0.0, sigma, size=base.shape), 2.0 * math.pi)
        redraw = rng.uniform(size=base.shape) < 0.1
        h[redraw] = rng.uniform(0.0, 2.0 * math.pi, size=int(redraw.sum()))
        run(TeamSequenceEvader(h, L), "sequence", h)
    assert best is not None
    return TeamFalsifierResult(
        scenario_name=scenario.name,
        strategy=strategy,
        seed=seed,
        rollouts=rollouts,
        losses=losses,
        worst_margin=best[0][0],
        worst_policy=best[2],
        never_captured=never,
        longest_survival=longest,
        seconds=time.perf_counter() - t0,
        best=best[1],
    )
