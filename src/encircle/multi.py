"""The rules of the game with several evaders, as pure functions of the state.

Independent of any pursuit strategy: a strategy decides how the pursuers move, these rules
decide who belongs to which team, when an evader is captured, and whether each evader is
still encircled by *its* team. Every function returns new values and changes nothing.

Rules (choices where the paper, which has one evader, says nothing)
-------------------------------------------------------------------
* **Teams.** Evader ``j`` has one team (:class:`Team`): its guardians (``guardians[m]``
  holds sector ``m`` of the team's partition) and its chasers. Teams are disjoint. A team
  without guardians carries no guarantee (its evader could not be covered).
* **Capture** (Definition 2, per evader): an active evader is captured at a step when
  *some* pursuer, of any team, is within ``r_c`` of it (Euclidean,
  :func:`encircle.geometry.is_captured`). A captured evader leaves the game for good.
* **Encirclement** (Definition 1, per evader): active evader ``j`` is encircled when it
  lies in the closed convex hull of its own team's pursuers
  (:func:`encircle.geometry.hull_margin`, the tolerance of
  :func:`encircle.geometry.is_encircled`); other teams' pursuers do not count.
* **Release after a capture.** The captured evader's team is dissolved; each of its
  pursuers joins another active evader's team **as a chaser only**: the nearest active
  evader whose team has no guardians if there is one (pursuers are sent where no
  guarantee exists yet), otherwise the nearest active evader (Euclidean, ties to the lower
  index). With no active evader left they become idle. No other team loses a member or
  changes its guardians or partition, and a hull only grows when points are added, so
  this cannot break any other team's guarantee.
* **Re-partition.** A team may replace its guardians and partition (Algorithm 1 on all its
  members, e.g. to use released pursuers) only if the caller's predicate
  ``can_take_sector(pursuer, sector, partition, evader)`` accepts every new
  (guardian, sector) pair, i.e. says that guardian's tube problem is feasible in that
  sector; otherwise the team is left exactly as it was.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle.errors import ValidationError
from encircle.geometry import geom_tol, hull_margin, is_captured
from encircle.partition import ANGLE_MARGIN, AnglePartition, find_egp

if TYPE_CHECKING:
    from encircle.assignment import Assignment

__all__ = [
    "SectorCheck",
    "Team",
    "MultiState",
    "StepOutcome",
    "Repartition",
    "initial_state",
    "captured_now",
    "encirclement_margins",
    "encirclement_kept",
    "release",
    "advance",
    "repartition",
]


class SectorCheck(Protocol):
    """The caller's predicate deciding whether a pursuer may hold a sector.

    It should say True only when that guardian's tube problem (eq. (TMPCOp)) is feasible
    from its current position in that sector.
    """

    def __call__(self, pursuer: int, sector: int, partition: AnglePartition, evader: int) -> bool:
        """Whether ``pursuer`` may hold ``sector`` of ``partition`` around ``evader``."""
        ...


def _index_tuple(value: Sequence[int], name: str) -> tuple[int, ...]:
    try:
        items = tuple(value)
    except TypeError as exc:
        raise ValidationError(f"{name} must be a sequence of indices, got {value!r}") from exc
    out = []
    for v in items:
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ValidationError(f"{name} must hold indices >= 0, got {items!r}")
        out.append(int(v))
    if len(set(out)) != len(out):
        raise ValidationError(f"{name} must not repeat a pursuer, got {items!r}")
    return tuple(out)


@dataclass(frozen=True)
class Team:
    """The pursuers of one evader.

    Parameters
    ----------
    evader : int
        Index of the evader.
    guardians : sequence of int
        ``guardians[m]`` holds sector ``m`` of ``partition``; empty: no guarantee.
    chasers : sequence of int
        The other members.
    partition : AnglePartition, optional
        The sectors the guardians hold (``n_sectors == len(guardians)``). Not compared by
        ``==`` (teams compare by their members).
    """

    evader: int
    guardians: tuple[int, ...] = ()
    chasers: tuple[int, ...] = ()
    partition: AnglePartition | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if isinstance(self.evader, bool) or not isinstance(self.evader, (int, np.integer)):
            raise ValidationError(f"team evader must be an index, got {self.evader!r}")
        if self.evader < 0:
            raise ValidationError(f"team evader must be >= 0, got {self.evader!r}")
        g = _index_tuple(self.guardians, "team guardians")
        c = _index_tuple(self.chasers, "team chasers")
        if set(g) & set(c):
            raise ValidationError(
                f"a pursuer cannot be both guardian and chaser, got guardians {g} and chasers {c}"
            )
        if self.partition is not None and self.partition.n_sectors != len(g):
            raise ValidationError(
                f"team partition has {self.partition.n_sectors} sectors but there are "
                f"{len(g)} guardians"
            )
        object.__setattr__(self, "evader", int(self.evader))
        object.__setattr__(self, "guardians", g)
        object.__setattr__(self, "chasers", c)

    @property
    def members(self) -> tuple[int, ...]:
        """Guardians and chasers, sorted."""
        return tuple(sorted(self.guardians + self.chasers))

    @property
    def guaranteed(self) -> bool:
        """Whether the team has guardians (its evader's encirclement is guaranteed)."""
        return bool(self.guardians)


@dataclass(frozen=True)
class MultiState:
    """Who is still in the game and in which team.

    Parameters
    ----------
    teams : sequence of Team
        ``teams[j]`` is evader ``j``'s team (``teams[j].evader == j``); disjoint.
    active : sequence of bool
        Whether evader ``j`` is still in the game (not captured).
    idle : sequence of int
        Pursuers in no team.
    """

    teams: tuple[Team, ...]
    active: tuple[bool, ...]
    idle: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        teams = tuple(self.teams)
        active = tuple(bool(a) for a in self.active)
        idle = _index_tuple(self.idle, "idle pursuers")
        if len(teams) != len(active) or not teams:
            raise ValidationError(
                f"one team and one active flag per evader, got {len(teams)} teams and "
                f"{len(active)} flags"
            )
        seen = set(idle)
        for j, team in enumerate(teams):
            if not isinstance(team, Team) or team.evader != j:
                raise ValidationError(f"teams[{j}] must be a Team of evader {j}, got {team!r}")
            if not active[j] and team.members:
                raise ValidationError(f"evader {j} is captured but its team is {team.members}")
            both = seen & set(team.members)
            if both:
                raise ValidationError(f"pursuers {sorted(both)} are in two teams (or idle)")
            seen |= set(team.members)
        object.__setattr__(self, "teams", teams)
        object.__setattr__(self, "active", active)
        object.__setattr__(self, "idle", idle)

    @property
    def n_evaders(self) -> int:
        """Number of evaders ``E`` (captured ones included)."""
        return len(self.teams)

    @property
    def done(self) -> bool:
        """Whether every evader is captured."""
        return not any(self.active)

    def with_team(self, team: Team) -> MultiState:
        """The state with ``teams[team.evader]`` replaced (validated like any state)."""
        teams = list(self.teams)
        if not 0 <= team.evader < len(teams):
            raise ValidationError(f"team evader must be in [0, {len(teams)}), got {team.evader}")
        teams[team.evader] = team
        return replace(self, teams=tuple(teams))

    def team_of(self, pursuer: int) -> int:
        """Index of the evader whose team holds ``pursuer`` (``-1``: idle or unknown)."""
        for j, team in enumerate(self.teams):
            if pursuer in team.guardians or pursuer in team.chasers:
                return j
        return -1


@dataclass(frozen=True)
class StepOutcome:
    """What :func:`advance` found at one step.

    Attributes
    ----------
    state : MultiState
        The state after the captures and releases of this step.
    captured : tuple of int
        Evaders captured at this step.
    margins : tuple of float
        :func:`encirclement_margins` of every evader with the teams *before* the release
        (NaN for evaders without a guarantee or already captured before this step).
    kept : tuple of bool
        :func:`encirclement_kept` with the same teams.
    """

    state: MultiState
    captured: tuple[int, ...]
    margins: tuple[float, ...]
    kept: tuple[bool, ...]


@dataclass(frozen=True)
class Repartition:
    """Result of :func:`repartition`: the team to use next, and whether it changed."""

    team: Team
    accepted: bool
    reason: str = ""


def _positions(
    pursuers: ArrayLike, evaders: ArrayLike, state: MultiState
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    p = np.asarray(pursuers, dtype=float)
    e = np.asarray(evaders, dtype=float)
    if e.shape == (2,):
        e = e[None, :]
    if p.ndim != 2 or p.shape[1:] != (2,) or not np.all(np.isfinite(p)):
        raise ValidationError(f"pursuers must be finite (N, 2) coordinates, got shape {p.shape}")
    if e.shape != (state.n_evaders, 2) or not np.all(np.isfinite(e)):
        raise ValidationError(
            f"evaders must be finite ({state.n_evaders}, 2) coordinates, got shape {e.shape}"
        )
    used = [i for t in state.teams for i in t.members] + list(state.idle)
    if used and max(used) >= p.shape[0]:
        raise ValidationError(f"teams name pursuer {max(used)} but there are {p.shape[0]} pursuers")
    return p, e


def initial_state(assignment: Assignment) -> MultiState:
    """The state at ``t = 0`` from an :class:`~encircle.assignment.Assignment`.

    Covered evaders get their team with its guardians, chasers and partition; the others an
    empty team. Pursuers the assignment left out are idle.
    """
    teams = tuple(
        Team(j, assignment.guardians[j], assignment.chasers[j], assignment.partitions[j])
        for j in range(assignment.n_evaders)
    )
    return MultiState(teams, (True,) * len(teams), assignment.unassigned)


def captured_now(
    pursuers: ArrayLike, evaders: ArrayLike, capture_radius: float, state: MultiState
) -> NDArray[np.bool_]:
    """Which active evaders are captured: some pursuer (any team) within ``r_c`` of them.

    Returns
    -------
    ndarray of bool, shape (E,)
        False for evaders captured before.
    """
    p, e = _positions(pursuers, evaders, state)
    r_c = float(capture_radius)
    if not (math.isfinite(r_c) and r_c >= 0):
        raise ValidationError(f"capture_radius must be finite and >= 0, got {capture_radius!r}")
    out = np.zeros(state.n_evaders, dtype=bool)
    if p.shape[0] == 0:
        return out
    for j in range(state.n_evaders):
        if state.active[j]:
            out[j] = is_captured(p, e[j], r_c)
    return out


def encirclement_margins(
    pursuers: ArrayLike,
    evaders: ArrayLike,
    state: MultiState,
    *,
    guardians_only: bool = False,
) -> NDArray[np.float64]:
    """Signed hull margin of each active evader w.r.t. its own team.

    Parameters
    ----------
    pursuers : array_like, shape (N, 2)
    evaders : array_like, shape (E, 2)
    state : MultiState
    guardians_only : bool
        Use the guardians' hull (the one Theorem 1 is about) instead of the whole team's.

    Returns
    -------
    ndarray, shape (E,)
        :func:`~encircle.geometry.hull_margin` (positive inside); NaN for captured
        evaders and for teams without guardians.
    """
    p, e = _positions(pursuers, evaders, state)
    out = np.full(state.n_evaders, np.nan)
    for j, team in enumerate(state.teams):
        if state.active[j] and team.guaranteed:
            who = team.guardians if guardians_only else team.members
            out[j] = hull_margin(p[list(who)], e[j])
    return out


def encirclement_kept(
    pursuers: ArrayLike,
    evaders: ArrayLike,
    state: MultiState,
    *,
    guardians_only: bool = False,
) -> NDArray[np.bool_]:
    """Whether each evader's guarantee holds: True where none is owed.

    An active evader with guardians must lie in its own team's closed hull, up to
    :func:`~encircle.geometry.geom_tol` of the configuration (as
    :func:`~encircle.geometry.is_encircled`); captured evaders and teams without guardians
    owe nothing.
    """
    p, e = _positions(pursuers, evaders, state)
    margins = encirclement_margins(p, e, state, guardians_only=guardians_only)
    out = np.ones(state.n_evaders, dtype=bool)
    for j, team in enumerate(state.teams):
        if state.active[j] and team.guaranteed:
            who = team.guardians if guardians_only else team.members
            out[j] = bool(margins[j] >= -geom_tol(p[list(who)], e[j]))
    return out


def release(
    state: MultiState,
    captured: ArrayLike,
    pursuers: ArrayLike,
    evaders: ArrayLike,
) -> MultiState:
    """Remove captured evaders and give their pursuers (and idle ones) to other teams.

    Parameters
    ----------
    state : MultiState
    captured : array_like of bool, shape (E,)
        Evaders captured now (True for an already captured evader is ignored).
    pursuers, evaders : array_like
        Current positions (for "nearest").

    Returns
    -------
    MultiState
        Captured evaders inactive with empty teams; each released pursuer a **chaser** of
        the nearest active evader without guardians, else of the nearest active evader
        (ties to the lower index), else idle. Every other team keeps its guardians,
        partition and members.
    """
    p, e = _positions(pursuers, evaders, state)
    cap = np.asarray(captured, dtype=bool).reshape(-1)
    if cap.shape != (state.n_evaders,):
        raise ValidationError(
            f"captured must have one flag per evader ({state.n_evaders}), got shape {cap.shape}"
        )
    newly = [j for j in range(state.n_evaders) if cap[j] and state.active[j]]
    if not newly:
        return state
    active = [a and not cap[j] for j, a in enumerate(state.active)]
    freed = sorted([i for j in newly for i in state.teams[j].members] + list(state.idle))
    teams = list(state.teams)
    for j in newly:
        teams[j] = Team(j)
    live = [j for j in range(state.n_evaders) if active[j]]
    if not live:
        return MultiState(tuple(teams), tuple(active), tuple(freed))
    unguarded = [j for j in live if not teams[j].guaranteed]
    targets = np.array(unguarded or live)
    extra: dict[int, list[int]] = {int(j): [] for j in targets}
    d = p[freed][:, None, :] - e[targets][None, :, :]
    nearest = np.argmin(np.hypot(d[..., 0], d[..., 1]), axis=1)
    for i, k in zip(freed, nearest.tolist(), strict=True):
        extra[int(targets[k])].append(i)
    for j, more in extra.items():
        if more:
            t = teams[j]
            teams[j] = replace(t, chasers=tuple(sorted(t.chasers + tuple(more))))
    return MultiState(tuple(teams), tuple(active), ())


def advance(
    state: MultiState,
    pursuers: ArrayLike,
    evaders: ArrayLike,
    capture_radius: float,
) -> StepOutcome:
    """Apply the rules after the players moved: captures, encirclement, releases.

    Margins and ``kept`` are evaluated with the teams that played the step (before the
    release), for every evader active at its start, the ones captured now included.
    """
    p, e = _positions(pursuers, evaders, state)
    cap = captured_now(p, e, capture_radius, state)
    margins = encirclement_margins(p, e, state)
    kept = encirclement_kept(p, e, state)
    nxt = release(state, cap, p, e)
    return StepOutcome(
        state=nxt,
        captured=tuple(int(j) for j in np.flatnonzero(cap)),
        margins=tuple(float(m) for m in margins),
        kept=tuple(bool(k) for k in kept),
    )


def repartition(
    team: Team,
    pursuers: ArrayLike,
    evader: ArrayLike,
    can_take_sector: SectorCheck,
    *,
    sectors: int = 4,
    margin: float = ANGLE_MARGIN,
) -> Repartition:
    """Re-pick a team's guardians and partition, only if every new guardian can hold its sector.

    Parameters
    ----------
    team : Team
    pursuers : array_like, shape (N, 2)
        Current positions of all pursuers.
    evader : array_like, shape (2,)
        Current position of ``team.evader``.
    can_take_sector : SectorCheck
        Called once per sector of the proposal (in sector order, stopping at the first
        refusal) as ``can_take_sector(pursuer, sector, partition, team.evader)``.
    sectors : int
        ``M`` of the new partition.
    margin : float
        Angular margin of Algorithm 1.

    Returns
    -------
    Repartition
        ``accepted=True`` with the team whose guardians and partition are Algorithm 1
        (:func:`~encircle.partition.find_egp`) on all its members, the other members as
        chasers; or ``accepted=False`` with the *same* team object and the reason (no EGP
        for the members, or the first (pursuer, sector) the predicate refused).
    """
    members = list(team.members)
    p = np.asarray(pursuers, dtype=float)
    if p.ndim != 2 or p.shape[1:] != (2,) or (members and max(members) >= p.shape[0]):
        raise ValidationError(
            f"pursuers must be (N, 2) with N > {max(members, default=-1)}, got shape {p.shape}"
        )
    if len(members) < sectors:
        return Repartition(
            team,
            False,
            f"team of evader {team.evader} has {len(members)} pursuers, needs {sectors}",
        )
    egp = find_egp(p[members], evader, sectors, margin=margin)
    if not egp.exists or egp.partition is None:
        return Repartition(
            team, False, f"no EGP for the team of evader {team.evader}: {egp.reason}"
        )
    guardians = tuple(members[int(k)] for k in egp.pursuers)
    for m, i in enumerate(guardians):
        if not can_take_sector(i, m, egp.partition, team.evader):
            return Repartition(
                team,
                False,
                f"pursuer {i} cannot take sector {m} of the new partition of evader {team.evader}",
            )
    chasers = tuple(i for i in members if i not in guardians)
    return Repartition(Team(team.evader, guardians, chasers, egp.partition), True)
