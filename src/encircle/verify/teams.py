"""The falsifier with ``E`` evaders: search joint evader inputs that break a team's hull.

:func:`falsify_teams` replays :func:`encircle.teams.simulate_teams` from the scenario's
start (same seed every time, so the teams are the same deterministic function of the
evaders' inputs) against candidate joint input sequences, played open loop by
:class:`TeamSequenceEvader`: ``segments`` segments of ``segment_length`` steps, each evader
at full speed (on the boundary of its ``W_j``) along one heading per segment, the last
heading kept after the sequence ends.

Objective. Which steps are scored depends on what the strategy promises
(:func:`scoring_rule`), as in the single-evader falsifier (:mod:`encircle.verify.falsifier`),
which scores every strategy by its hull margin up to capture:

* ``"guarantee"`` (egp-tmpc, ``egp-tmpc-paper``: the strategies of
  :data:`~encircle.teams.GUARANTEED_STRATEGIES`): the steps at which an evader's
  encirclement is owed (:meth:`~encircle.teams.episode.TeamEpisode.owed`: active, up to and
  including its capture, and its team has guardians). A rollout in which some guaranteed
  evader leaves its team's closed hull
  (:attr:`~encircle.teams.episode.TeamEpisode.losses`) is a **loss**.
* ``"hull"`` (the baselines voronoi and direct-charge, which guarantee nothing): every
  active step of every evader that has a team (its hull margin is recorded, not NaN). A
  rollout with such a step at which the evader is outside its team's closed hull
  (``encircled`` False) is a **loss**.

A rollout's score is the smallest hull margin, w.r.t. its own team, of any evader over
its scored steps; ties go to longer survival (the last capture step, or the step limit
when some evader is never captured). A rollout with no scored step at all scores
``inf``; the summary then says so in words.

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
from encircle.teams.play import GUARANTEED_STRATEGIES, simulate_teams

__all__ = [
    "TeamSequenceEvader",
    "TeamFalsifierResult",
    "falsify_teams",
    "score",
    "scoring_rule",
    "scored_steps",
    "lost_evaders",
    "RULES",
    "DEFAULT_SEEDS",
]

#: Closed-loop evaders played first by :func:`falsify_teams`.
DEFAULT_SEEDS: tuple[str, ...] = ("split", "shared-gap", "widest-gap", "straight")

#: The scoring rules of :func:`score`: owed (guaranteed) steps, or every active step.
RULES: tuple[str, ...] = ("guarantee", "hull")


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


def scoring_rule(episode: TeamEpisode) -> str:
    """The rule that scores ``episode``: ``"guarantee"`` or ``"hull"``.

    ``"guarantee"`` when its strategy is one of
    :data:`~encircle.teams.GUARANTEED_STRATEGIES` or some step of it is guaranteed (a
    single-evader egp-tmpc episode read as ``E = 1``); ``"hull"`` otherwise (the baselines,
    which guarantee nothing).
    """
    return "guarantee" if episode.guarantees else "hull"


def _rule(episode: TeamEpisode, rule: str | None) -> str:
    if rule is None:
        return scoring_rule(episode)
    if rule not in RULES:
        raise ValidationError(f"rule must be one of {RULES} or None, got {rule!r}")
    return rule


def scored_steps(episode: TeamEpisode, rule: str | None = None) -> NDArray[np.bool_]:
    """``(T+1, E)``: the steps :func:`score` looks at under ``rule``.

    Parameters
    ----------
    episode : TeamEpisode
    rule : {"guarantee", "hull"}, optional
        Default: :func:`scoring_rule` of the episode. ``"guarantee"``: the owed steps
        (:meth:`~encircle.teams.episode.TeamEpisode.owed`); ``"hull"``: the active steps of
        an evader that has a team (finite ``hull_margin``).

    Returns
    -------
    ndarray of bool, shape (T+1, E)
    """
    if _rule(episode, rule) == "guarantee":
        return episode.owed()
    return episode.in_team()


def lost_evaders(episode: TeamEpisode, rule: str | None = None) -> tuple[int, ...]:
    """Evaders outside their team's closed hull at some scored step (see :func:`scored_steps`).

    Under ``"guarantee"`` this is :attr:`~encircle.teams.episode.TeamEpisode.losses`.
    """
    if _rule(episode, rule) == "guarantee":
        return episode.losses
    bad = np.any(episode.outside_hull(), axis=0)
    return tuple(int(j) for j in np.flatnonzero(bad))


def score(episode: TeamEpisode, rule: str | None = None) -> tuple[float, int]:
    """``(worst margin over the scored steps, -survival)``: smaller is a stronger attack.

    Parameters
    ----------
    episode : TeamEpisode
    rule : {"guarantee", "hull"}, optional
        Which steps are scored (:func:`scored_steps`); default :func:`scoring_rule`.

    Returns
    -------
    tuple of (float, int)
        The smallest hull margin over the scored steps (``inf`` when there is none), and
        minus the last capture step (the step limit + 1 when some evader is not captured).
    """
    m = episode.hull_margin[scored_steps(episode, rule)]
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
        Rollouts with a loss under :attr:`rule`: some guaranteed evader (``"guarantee"``),
        or some active evader (``"hull"``), outside its team's closed hull.
    worst_margin : float
        Smallest hull margin over the scored steps of all rollouts (``inf``: no step was
        scored).
    worst_policy : str
        The candidate that reached it (a seed's name or ``"sequence"``).
    never_captured : int
        Rollouts in which some evader was not captured within the step limit.
    longest_survival : int
        Largest last-capture step over the rollouts (the step limit + 1 if not all caught).
    seconds : float
    best : TeamEpisode
        The strongest rollout, replayed.
    rule : str
        ``"guarantee"`` (the owed steps are scored) or ``"hull"`` (a strategy that
        guarantees nothing: every active step of an evader with a team); see
        :func:`scored_steps`.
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
    rule: str = "guarantee"

    def summary(self) -> str:
        """One line (under the ``"hull"`` rule, it says so)."""
        hull = self.rule == "hull"
        if math.isfinite(self.worst_margin):
            worst = f"worst margin {self.worst_margin:.4g} ({self.worst_policy})"
        elif hull:
            worst = "no step scored (no active evader with a team)"
        else:
            worst = "no step scored (no guaranteed step)"
        if hull:
            head = (
                f"{self.scenario_name}: {self.strategy} (no guarantee, baseline: scored by the "
                f"hull margin over the active steps), {self.rollouts} rollouts: {self.losses} "
                f"losses (rollouts with an evader outside its team's hull)"
            )
        else:
            head = (
                f"{self.scenario_name}: {self.strategy}, {self.rollouts} rollouts: "
                f"{self.losses} losses"
            )
        return (
            f"{head}, {worst}, {self.never_captured} not all captured, longest survival "
            f"{self.longest_survival}"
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

    Rollouts of a strategy of :data:`~encircle.teams.GUARANTEED_STRATEGIES` are scored on
    the owed steps, those of a baseline on every active step (see :func:`scored_steps`).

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
    rule = "guarantee" if strategy in GUARANTEED_STRATEGIES else "hull"

    def run(spec: Any, label: str, headings: Any = None) -> None:
        nonlocal best, rollouts, losses, never, longest
        ep = simulate_teams(scenario, strategy, spec, seed=seed, max_steps=max_steps, **play)
        rollouts += 1
        losses += bool(lost_evaders(ep, rule))
        never += not ep.captured
        key = score(ep, rule)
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
        rule=rule,
    )
