"""Evaders that cooperate: one policy moves all ``E`` evaders.

A **team policy** maps a :class:`TeamObservation` (every evader, every pursuer, which
evaders are still free and who is in which team) to one input per evader, an ``(E, 2)``
array; :func:`encircle.teams.simulate_teams` projects each row onto that evader's input set
``W_j`` (its own speed bound) and ignores the rows of captured evaders. Like single
evaders, a team policy may have ``reset(observation, limits, rng)``.

The evaders are given the teams (the strongest adversary: the assignment is a
deterministic function of the start, so they could compute it themselves).

Built in (:data:`TEAM_EVADERS`)
-------------------------------
``"split"``
    Every free evader runs at full speed away from the centroid of the other free evaders
    (with one left: along the widest angular gap of its own team), pulling the teams apart
    so that no pursuer can serve two of them, the assignment's weak point.
``"shared-gap"``
    The evaders pick one gap: the hull edge of the free evader nearest its own team's hull
    boundary (smallest margin), and all of them head for a point just beyond that edge's
    midpoint; they converge on one weak spot and crowd it.
``"team-look-ahead"``
    A bounded-depth, seeded random search over joint move sequences (each evader one of
    ``headings`` extreme inputs, or standing still, per step) against a model of the
    pursuers (every team member charges its evader at full speed); the first move of the
    sequence that drives some evader's margin w.r.t. its team's hull lowest (ties: farthest
    from the nearest pursuer) is played.

:class:`PerEvader` plays a single-evader policy (a registered name of
:data:`encircle.evaders.EVADERS` or a callable, resolved by
:func:`encircle.teams.simulate_teams`, one fresh instance per evader) for each evader on
its own :class:`~encircle.observation.Observation` (its position, every pursuer's).
:class:`OneEvader` runs a team policy as a single-evader policy (for
:func:`encircle.testing.check_evader`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from encircle._validate import as_int
from encircle.errors import RegistryError, UsageError, ValidationError
from encircle.geometry import TWO_PI, angles, hull_margin
from encircle.observation import Observation, check_observation
from encircle.registry import Registry
from encircle.scenario import Limits, check_reset
from encircle.sets import InputSet

__all__ = [
    "TeamObservation",
    "TeamEvaderPolicy",
    "TeamEvader",
    "Split",
    "SharedGap",
    "TeamLookAhead",
    "PerEvader",
    "OneEvader",
    "TEAM_EVADERS",
    "make_team_evader",
]


@dataclass(frozen=True, eq=False)
class TeamObservation:
    """What the evaders see at step ``t``.

    Attributes
    ----------
    t : int
    evaders : ndarray, shape (E, 2)
        Every evader's position (captured ones where they were caught).
    pursuers : ndarray, shape (N, 2)
    active : tuple of bool
        Evader ``j`` still free.
    teams : tuple of tuple of int
        The members of evader ``j``'s team (empty: none, or captured).
    speeds : tuple of float
        Each evader's speed bound ``u_{e,j}``.
    """

    t: int
    evaders: NDArray[np.float64]
    pursuers: NDArray[np.float64]
    active: tuple[bool, ...]
    teams: tuple[tuple[int, ...], ...]
    speeds: tuple[float, ...]

    @property
    def n_evaders(self) -> int:
        """Number of evaders ``E``."""
        return int(self.evaders.shape[0])

    def single(self, j: int) -> Observation:
        """Evader ``j``'s single-evader observation (its position, every pursuer)."""
        return Observation(self.t, self.evaders[j], self.pursuers)


@runtime_checkable
class TeamEvaderPolicy(Protocol):
    """Anything that maps a :class:`TeamObservation` to ``(E, 2)`` inputs."""

    def __call__(self, observation: TeamObservation) -> Any:
        """One input per evader (each projected onto its ``W_j``)."""
        ...


def _unit(angle: float) -> NDArray[np.float64]:
    return np.array([math.cos(angle), math.sin(angle)])


def _full(W: InputSet, d: NDArray[np.float64]) -> NDArray[np.float64]:
    if not np.any(d):
        return np.zeros(2)
    return np.asarray(W.full_speed(d), dtype=float)


def _widest_gap_heading(offsets: NDArray[np.float64]) -> float | None:
    keep = np.any(offsets != 0, axis=1)
    if not keep.any():
        return None
    a = np.sort(angles(offsets[keep]))
    gaps = np.diff(np.concatenate([a, [a[0] + TWO_PI]]))
    k = int(np.argmax(gaps))
    return float(a[k] + 0.5 * gaps[k])


class TeamEvader:
    """Base class of the built-in team policies: stores limits and rng on reset."""

    name: str = "team-evader"

    def __init__(self) -> None:
        self.limits: Limits | None = None
        self.rng: np.random.Generator = np.random.default_rng(0)

    def reset(self, observation: TeamObservation, limits: Limits, rng: np.random.Generator) -> None:
        """Store the limits (norm) and the generator."""
        self.limits = limits
        self.rng = rng

    def _sets(self, observation: TeamObservation) -> list[InputSet]:
        if self.limits is None:
            raise UsageError(f"team evader {self.name!r} used before reset()")
        return [InputSet(s, self.limits.norm) for s in observation.speeds]

    def __call__(self, observation: TeamObservation) -> NDArray[np.float64]:
        """One input per evader; subclasses override."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


def _own_gap(observation: TeamObservation, j: int) -> float | None:
    team = list(observation.teams[j]) or list(range(observation.pursuers.shape[0]))
    return _widest_gap_heading(observation.pursuers[team] - observation.evaders[j])


class Split(TeamEvader):
    """Each free evader runs away from the centroid of the other free evaders."""

    name = "split"

    def __call__(self, observation: TeamObservation) -> NDArray[np.float64]:
        """Full speed away from the others (alone: the widest gap of its own team)."""
        sets = self._sets(observation)
        E = observation.n_evaders
        out = np.zeros((E, 2))
        live = [j for j in range(E) if observation.active[j]]
        for j in live:
            others = [k for k in live if k != j]
            d = np.zeros(2)
            if others:
                d = observation.evaders[j] - observation.evaders[others].mean(axis=0)
            if not np.any(d):
                h = _own_gap(observation, j)
                d = np.zeros(2) if h is None else _unit(h)
            out[j] = _full(sets[j], d)
        return out


def _weakest_edge(
    pursuers: NDArray[np.float64], evader: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """Midpoint and outward unit normal of the hull edge nearest ``evader``."""
    from encircle.geometry import convex_hull

    hull = convex_hull(pursuers)
    if len(hull) < 3:
        return None
    nxt = np.roll(hull, -1, axis=0)
    edge = nxt - hull
    length = np.hypot(edge[:, 0], edge[:, 1])
    inward = np.column_stack([-edge[:, 1], edge[:, 0]]) / length[:, None]
    dist = np.einsum("ij,ij->i", evader - hull, inward)
    k = int(np.argmin(dist))
    return 0.5 * (hull[k] + nxt[k]), -inward[k]


class SharedGap(TeamEvader):
    """All free evaders converge on one gap: beyond the weakest edge of some team's hull.

    Parameters
    ----------
    beyond : float
        How far beyond the edge's midpoint the shared target lies (in the scenario's
        length unit).
    """

    name = "shared-gap"

    def __init__(self, beyond: float = 20.0) -> None:
        super().__init__()
        self.beyond = float(beyond)
        if not (math.isfinite(self.beyond) and self.beyond >= 0):
            raise ValidationError(f"beyond must be finite and >= 0, got {beyond!r}")

    def __call__(self, observation: TeamObservation) -> NDArray[np.float64]:
        """Every free evader at full speed toward the shared target."""
        sets = self._sets(observation)
        E = observation.n_evaders
        out = np.zeros((E, 2))
        live = [j for j in range(E) if observation.active[j]]
        best: tuple[float, NDArray[np.float64]] | None = None
        for j in live:
            team = list(observation.teams[j])
            if len(team) < 3:
                continue
            m = hull_margin(observation.pursuers[team], observation.evaders[j])
            weak = _weakest_edge(observation.pursuers[team], observation.evaders[j])
            if weak is not None and (best is None or m < best[0]):
                best = (m, weak[0] + self.beyond * weak[1])
        for j in live:
            if best is None:
                h = _own_gap(observation, j)
                d = np.zeros(2) if h is None else _unit(h)
            else:
                d = best[1] - observation.evaders[j]
            out[j] = _full(sets[j], d)
        return out

    def __repr__(self) -> str:
        return f"SharedGap(beyond={self.beyond!r})"


class TeamLookAhead(TeamEvader):
    """Seeded random search over joint move sequences of bounded depth.

    Parameters
    ----------
    depth : int
        Steps per sequence (>= 1).
    samples : int
        Sequences tried per step (>= 1), drawn from the reset generator.
    headings : int
        Extreme inputs per evader and step (plus standing still).
    """

    name = "team-look-ahead"

    def __init__(self, depth: int = 4, samples: int = 24, headings: int = 8) -> None:
        super().__init__()
        self.depth = as_int(depth, "depth", minimum=1, maximum=64)
        self.samples = as_int(samples, "samples", minimum=1, maximum=10_000)
        self.headings = as_int(headings, "headings", minimum=2, maximum=360)

    def _moves(self, W: InputSet) -> NDArray[np.float64]:
        a = TWO_PI * np.arange(self.headings) / self.headings
        dirs = np.column_stack([np.cos(a), np.sin(a)])
        return np.vstack([np.asarray(W.full_speed(dirs), dtype=float), np.zeros((1, 2))])

    def __call__(self, observation: TeamObservation) -> NDArray[np.float64]:
        """The first joint move of the best sampled sequence."""
        sets = self._sets(observation)
        assert self.limits is not None  # set by reset (checked in _sets)
        U = self.limits.pursuer
        E = observation.n_evaders
        live = [j for j in range(E) if observation.active[j] and observation.teams[j]]
        out = np.zeros((E, 2))
        if not live:
            return out
        moves = [self._moves(sets[j]) for j in range(E)]
        K = self.headings + 1
        picks = self.rng.integers(0, K, size=(self.samples, self.depth, E))
        best_key: tuple[float, float] | None = None
        best = 0
        r_c = self.limits.capture_radius
        for s in range(self.samples):
            e = observation.evaders.copy()
            P = observation.pursuers.copy()
            for k in range(self.depth):
                for j in live:
                    team = list(observation.teams[j])
                    P[team] = P[team] + U.toward(e[j] - P[team])
                for j in live:
                    e[j] = e[j] + moves[j][picks[s, k, j]]
            worst = math.inf
            room = math.inf
            for j in live:
                team = list(observation.teams[j])
                worst = min(worst, hull_margin(P[team], e[j]))
                d = P - e[j]
                room = min(room, float(np.hypot(d[:, 0], d[:, 1]).min()) - r_c)
            key = (worst, -room)
            if best_key is None or key < best_key:
                best_key, best = key, s
        for j in live:
            out[j] = moves[j][picks[best, 0, j]]
        return out

    def __repr__(self) -> str:
        return (
            f"TeamLookAhead(depth={self.depth}, samples={self.samples}, headings={self.headings})"
        )


class PerEvader(TeamEvader):
    """A single-evader policy per evader, each on its own observation.

    Parameters
    ----------
    policies : sequence of callables
        One resolved single-evader policy per evader (``observation -> (2,)``; see
        :func:`encircle.evaders.make_evader`), distinct instances when they keep state.
    """

    def __init__(self, policies: Sequence[Any]) -> None:
        super().__init__()
        self.policies = list(policies)
        if not self.policies or not all(callable(p) for p in self.policies):
            raise ValidationError(
                f"policies must be a non-empty list of callables, got {policies!r}"
            )
        names = [
            str(getattr(p, "name", getattr(p, "__name__", type(p).__name__))) for p in self.policies
        ]
        self.name = names[0] if len(set(names)) == 1 else "+".join(names)

    def reset_each(
        self,
        observation: TeamObservation,
        limits: list[Limits],
        rngs: list[np.random.Generator],
    ) -> None:
        """Reset evader ``j``'s policy with its own limits (speed ``u_{e,j}``) and stream."""
        self.limits = limits[0]
        for j, pol in enumerate(self.policies):
            reset = getattr(pol, "reset", None)
            if callable(reset):
                reset(observation.single(j), limits[j], rngs[j])

    def __call__(self, observation: TeamObservation) -> NDArray[np.float64]:
        """Each active evader's policy on its own observation (rows stay unprojected)."""
        raise UsageError("PerEvader is played evader by evader by simulate_teams")

    def __repr__(self) -> str:
        return f"PerEvader({self.name!r})"


class OneEvader:
    """A team policy as a single-evader policy (``E = 1``, the whole team is its team).

    Parameters
    ----------
    policy : TeamEvader
    """

    def __init__(self, policy: TeamEvader) -> None:
        if not isinstance(policy, TeamEvader):
            raise ValidationError(f"policy must be a TeamEvader, got {policy!r}")
        self.policy = policy
        self.name = policy.name
        self._speed = 1.0

    def _wrap(self, observation: Observation) -> TeamObservation:
        n = observation.pursuers.shape[0]
        return TeamObservation(
            observation.t,
            np.asarray(observation.evader, dtype=float)[None, :],
            np.asarray(observation.pursuers, dtype=float),
            (True,),
            (tuple(range(n)),),
            (self._speed,),
        )

    def reset(self, observation: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Reset the team policy on the one-evader view."""
        check_reset(observation, limits, self.name)
        self._speed = float(limits.evader.radius)
        self.policy.reset(self._wrap(observation), limits, rng)

    def __call__(self, observation: Observation) -> NDArray[np.float64]:
        """The team policy's row for the one evader."""
        check_observation(observation, self.name)
        out: NDArray[np.float64] = np.asarray(self.policy(self._wrap(observation)), dtype=float)
        row: NDArray[np.float64] = out[0]
        return row

    def __repr__(self) -> str:
        return f"OneEvader({self.policy!r})"


#: The built-in team policies by name.
TEAM_EVADERS: Registry[TeamEvader] = Registry(
    "team evader",
    note="a policy for several evaders: simulate_teams, or a scenario with `evaders`",
)
TEAM_EVADERS.register(Split.name, Split, summary="the evaders run apart (overload the split)")
TEAM_EVADERS.register(
    SharedGap.name, SharedGap, summary="the evaders converge on one gap of the teams' hulls"
)
TEAM_EVADERS.register(
    TeamLookAhead.name,
    TeamLookAhead,
    summary="seeded bounded-depth search over joint moves against charging teams",
)


def make_team_evader(spec: Any, **options: Any) -> TeamEvader:
    """A team policy from a registered name (:data:`TEAM_EVADERS`) or an instance as is.

    Raises
    ------
    RegistryError
        ``spec`` is a name that is not registered, or its factory built something that is
        not a :class:`TeamEvader`.
    ValidationError
        ``spec`` is neither, or options come with an instance.
    """
    if isinstance(spec, str):
        built: object = TEAM_EVADERS.get(spec)(**options)
        if not isinstance(built, TeamEvader):
            text = repr(built)
            text = text if len(text) <= 60 else text[:57] + "..."
            raise RegistryError(
                f"team evader {spec!r}: its registered factory returned "
                f"{type(built).__name__} {text}, not a TeamEvader"
            )
        return built
    if isinstance(spec, TeamEvader):
        if options:
            raise ValidationError("options are only accepted with a team evader name")
        return spec
    raise ValidationError(
        f"team evader must be a registered name ({', '.join(TEAM_EVADERS.names())}) or a "
        f"TeamEvader, got {spec!r}"
    )
