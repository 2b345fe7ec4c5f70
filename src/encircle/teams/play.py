"""Play a game with several evaders: ``simulate_teams(scenario, strategy, evaders, seed)``.

The rules of the teams (membership, capture, per-team encirclement, release of a captured
team's pursuers) are those of :mod:`encircle.multi`; the single-evader rules (input checks,
projection, eq. (1)) those of :mod:`encircle.game`. Moves are simultaneous, as in
:func:`encircle.simulate`.

egp-tmpc with ``E`` evaders (``strategy="egp-tmpc"`` or ``"egp-tmpc-paper"``)
------------------------------------------------------------------------------
1. **Assignment at t = 0** (:mod:`encircle.assignment`): the pursuers are split into ``E``
   disjoint teams, each admitting an EGP (Algorithm 1) for its evader, minimising the
   stated objective of predicted capture times. ``assignment="exact"`` is the MILP,
   ``"greedy"`` the heuristic, ``"auto"`` the MILP when ``N * E <= MAX_EXACT_SIZE``.
   When no split covers every evader, :class:`~encircle.errors.InfeasibleError` names the
   evaders that cannot be covered and why (or, with ``partial=True``, the game is played
   with the covered ones guaranteed and the others without a team).
2. **Each team plays Algorithm 2** on its sub-scenario: its pursuers, its evader, that
   evader's speed bound ``u_{e,j}`` as ``W`` (the tubes of eq. (TMPCOp) are built for it),
   the scenario's norm, ``r_c``, margin and tube settings. Its guardians stay in their
   closed sectors for every input of *its* evader of norm at most ``u_{e,j}``, so by
   Theorem 1 evader ``j`` stays in the hull of its team's guardians until it is captured:
   the guarantee is **per evader**. Another team's pursuers never enter a team's tube
   problems (each tube reads only its guardian's position relative to its evader).
3. **Capture and release** (:func:`encircle.multi.release`): an evader is captured when
   some pursuer (any team) is within ``r_c``; its team is dissolved and each of its
   pursuers joins the nearest still-free evader's team (one without guardians first) **as
   a chaser**. A chaser that joined a team after ``t = 0`` uses the stated charge law:
   Direct Charge, full speed straight at its team's evader
   (:func:`~encircle.strategies.direct_charge.direct_charge_inputs`), which is also what
   the team's own chasers do in Algorithm 2. No team loses a guardian this way.
4. **Re-partition** (``repartition=True``, off by default): a team that gained pursuers
   re-runs Algorithm 1 on all its members from the current state, and adopts the new
   guardians only if *every* new guardian's tube starts from its current position (the
   feasibility test of :meth:`encircle.tube.SectorTube.reset`, via
   :meth:`~encircle.strategies.EGPTubeMPC.reset`); otherwise it keeps its guardians,
   bit for bit. After an accepted re-partition the new tubes are recursively feasible, so
   Theorem 1 applies from that step on.

Baselines (``strategy="voronoi"`` or ``"direct-charge"``)
---------------------------------------------------------
Each pursuer is assigned to its **nearest free evader** (Euclidean, ties to the lower
index) at ``t = 0`` and again, all of them, after every capture; each group plays the
single-evader strategy on its evader. They carry no guarantee; their encirclement is
measured against their group's hull.

What is recorded and what is refused
------------------------------------
A :class:`~encircle.teams.episode.TeamEpisode`. Row ``t`` of ``team_of``/``guardian``/
``guaranteed`` holds the teams against which step ``t`` is judged (those that played step
``t - 1``; the initial teams at ``t = 0``), the convention of :func:`encircle.multi.advance`.
With ``E = 1`` the game is :func:`encircle.simulate`'s, bit for bit (the same streams of
one :class:`numpy.random.SeedSequence`, the same arithmetic). Refused, with one line:
double-integrator pursuers with ``E >= 2`` (their team game is not implemented) and
position or input noise with ``E >= 2`` (:class:`encircle.game.Noise` is defined relative
to one evader); both are played with ``E = 1``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from encircle._validate import as_int
from encircle.assignment import MAX_EXACT_SIZE, Assignment, assign_exact, assign_greedy
from encircle.errors import (
    InfeasibleError,
    NoEGPError,
    RegistryError,
    ScenarioError,
    ValidationError,
)
from encircle.evaders import EVADERS, make_evader
from encircle.evaders.coordinated import (
    TEAM_EVADERS,
    PerEvader,
    TeamEvader,
    TeamObservation,
    make_team_evader,
)
from encircle.game import (
    Noise,
    check_evader_input,
    check_pursuer_inputs,
    project_input,
    read_only_copy,
)
from encircle.geometry import geom_tol, hull_margin
from encircle.multi import MultiState, Team, release
from encircle.observation import checked_observation
from encircle.scenario import Limits, Scenario
from encircle.sets import InputSet
from encircle.strategies import PursuitStrategy, make_strategy
from encircle.strategies.direct_charge import direct_charge_inputs
from encircle.teams.episode import GUARANTEED_STRATEGIES, TeamEpisode

__all__ = [
    "simulate_teams",
    "TEAM_STRATEGIES",
    "GUARANTEED_STRATEGIES",
    "ASSIGNMENTS",
    "split_pursuers",
    "nearest_groups",
    "sub_scenario",
]

#: Strategies :func:`simulate_teams` plays.
TEAM_STRATEGIES: tuple[str, ...] = ("egp-tmpc", "egp-tmpc-paper", "voronoi", "direct-charge")


#: Assignment methods: the MILP, the heuristic, or the MILP when ``N * E`` is small.
ASSIGNMENTS: tuple[str, ...] = ("exact", "greedy", "auto")


def sub_scenario(
    scenario: Scenario,
    members: Sequence[int],
    positions: NDArray[np.float64],
    evader: NDArray[np.float64],
    speed: float,
) -> Scenario:
    """Evader ``j``'s game for its team: its members, its position, its speed as ``W``."""
    return scenario.with_(
        pursuers=np.asarray(positions)[list(members)],
        evader=np.asarray(evader, dtype=float),
        evader_speed=float(speed),
        name=f"{scenario.name}",
    )


def split_pursuers(
    scenario: Scenario,
    pursuers: NDArray[np.float64] | None = None,
    evaders: NDArray[np.float64] | None = None,
    *,
    method: str = "auto",
    objective: str = "max",
    sectors: int = 4,
    partial: bool = False,
    speeds: Sequence[float] | None = None,
) -> Assignment:
    """The split at ``t = 0`` (:func:`~encircle.assignment.assign_exact` or ``_greedy``).

    Costs are :func:`~encircle.assignment.predicted_capture_times` with the scenario's
    ``r_c``, ``u_p`` and each evader's ``u_{e,j}`` (``speeds``, default the scenario's, for
    the evaders given; distances when some ``u_{e,j} >= u_p``).
    """
    if method not in ASSIGNMENTS:
        raise ValidationError(f"assignment must be one of {ASSIGNMENTS}, got {method!r}")
    P = scenario.pursuers if pursuers is None else pursuers
    E = scenario.evader_positions if evaders is None else evaders
    if speeds is None:
        speeds = list(scenario.evader_speed_list) if evaders is None else None
    if speeds is not None and len(speeds) != E.shape[0]:
        raise ValidationError(f"speeds must list one per evader ({E.shape[0]}), got {speeds!r}")
    kw: dict[str, Any] = {"capture_radius": scenario.capture_radius}
    if speeds is not None and max(speeds) < scenario.pursuer_speed:
        kw["pursuer_speed"] = scenario.pursuer_speed
        kw["evader_speeds"] = speeds
    exact = method == "exact" or (method == "auto" and P.shape[0] * E.shape[0] <= MAX_EXACT_SIZE)
    fn = assign_exact if exact else assign_greedy
    return fn(P, E, sectors=sectors, objective=objective, partial=partial, **kw)  # type: ignore[arg-type]


def nearest_groups(
    pursuers: NDArray[np.float64], evaders: NDArray[np.float64], active: Sequence[bool]
) -> NDArray[np.int64]:
    """Nearest free evader of every pursuer (Euclidean, ties to the lower index; -1: none)."""
    live = np.flatnonzero(np.asarray(active, dtype=bool))
    out = np.full(pursuers.shape[0], -1, dtype=np.int64)
    if live.size == 0:
        return out
    d = pursuers[:, None, :] - evaders[live][None, :, :]
    out[:] = live[np.argmin(np.hypot(d[..., 0], d[..., 1]), axis=1)]
    return out


@dataclass
class _Ctl:
    """One team's strategy: built on ``base`` (global indices) for evader ``evader``."""

    evader: int
    base: list[int]
    strategy: PursuitStrategy
    rng: np.random.Generator
    failures_before: int = 0
    history: list[dict[str, Any]] = field(default_factory=list)


def _name(policy: Any) -> str:
    name = getattr(policy, "name", None)
    if isinstance(name, str):
        return name
    return str(getattr(policy, "__name__", type(policy).__name__))


def _resolve_evaders(spec: Any, E: int) -> TeamEvader:
    if isinstance(spec, TeamEvader) and not isinstance(spec, PerEvader):
        return spec
    if isinstance(spec, str) and spec in TEAM_EVADERS:
        return make_team_evader(spec)
    if isinstance(spec, PerEvader):
        if len(spec.policies) != E:
            raise ValidationError(f"PerEvader has {len(spec.policies)} policies for {E} evaders")
        return spec
    if isinstance(spec, (list, tuple)):
        if len(spec) != E:
            raise ValidationError(
                f"evaders lists {len(spec)} policies for {E} evaders; give one per evader or a "
                f"single one for all"
            )
        items = list(spec)
    else:
        items = [spec] * E
    for s in items:
        if isinstance(s, str) and s not in EVADERS:
            # a typo: name the team evaders too, which a single name may also be
            raise RegistryError(
                f"unknown evader {s!r}; registered: {', '.join(EVADERS.names())}; team "
                f"evaders (one name for all): {', '.join(TEAM_EVADERS.names())}"
            )
    return PerEvader([make_evader(s) for s in items])


def _start(
    strategy: str | PursuitStrategy,
    scenario: Scenario,
    members: list[int],
    P: NDArray[np.float64],
    e: NDArray[np.float64],
    j: int,
    t: int,
    speed: float,
    sectors: int,
    rng: np.random.Generator,
    seen: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
) -> PursuitStrategy:
    sub = sub_scenario(scenario, members, P, e, speed)
    name = strategy if isinstance(strategy, str) else strategy.name
    opts: dict[str, Any] = (
        {"sectors": sectors} if name in GUARANTEED_STRATEGIES and sectors != 4 else {}
    )
    strat = make_strategy(strategy, sub, **opts)
    if seen is None:
        obs = checked_observation(t, read_only_copy(e), read_only_copy(P[members]))
    else:
        obs = checked_observation(t, read_only_copy(seen[0]), read_only_copy(seen[1][members]))
    strat.reset(obs, sub.limits, rng)
    return strat


def simulate_teams(
    scenario: Scenario,
    strategy: str = "egp-tmpc",
    evaders: Any = "widest-gap",
    *,
    seed: int | None = None,
    max_steps: int | None = None,
    assignment: str | Assignment = "auto",
    objective: str = "max",
    sectors: int = 4,
    partial: bool = False,
    repartition: bool = False,
) -> TeamEpisode:
    """Play one game with ``E >= 1`` evaders and record it (module docstring).

    Parameters
    ----------
    scenario : Scenario
        Pursuers, ``E`` evaders (``scenario.evader_positions``) and their speed bounds.
    strategy : str
        One of :data:`TEAM_STRATEGIES`.
    evaders : str, callable, sequence, or TeamEvader
        A team policy (a name of :data:`~encircle.evaders.coordinated.TEAM_EVADERS` or an
        instance), or a single-evader policy (name or callable) for every evader, or one
        per evader (a sequence of length ``E``).
    seed : int, optional
        Seeds every generator (one :class:`numpy.random.SeedSequence`: its first three
        children are the ones :func:`encircle.simulate` uses, for team 0's strategy,
        evader 0 (or the team policy) and the noise; then two per further evader).
    max_steps : int, optional
        Overrides ``scenario.max_steps``.
    assignment : {"exact", "greedy", "auto"} or Assignment
        The split at ``t = 0`` (egp-tmpc only), or a split computed beforehand (of every
        evader, e.g. by :func:`split_pursuers`; each team is checked again by egp-tmpc's
        start).
    objective : {"max", "sum"}
        Objective of the split.
    sectors : int
        EGP sectors per team.
    partial : bool
        Play when only some evaders can be covered (the others without a guarantee).
    repartition : bool
        Let a team that gained pursuers re-partition under the tube-feasibility test.

    Returns
    -------
    TeamEpisode

    Raises
    ------
    ValidationError
        Bad arguments (one line naming the field).
    ScenarioError
        Double-integrator pursuers or noise with ``E >= 2``.
    InfeasibleError
        No split covers every evader (the message names them and says why), or a team's
        tubes cannot start.
    """
    if not isinstance(scenario, Scenario):
        raise ValidationError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    if not isinstance(partial, (bool, np.bool_)):
        raise ValidationError(f"partial must be True or False, got {partial!r:.80}")
    if not isinstance(repartition, (bool, np.bool_)):
        raise ValidationError(f"repartition must be True or False, got {repartition!r:.80}")
    name = strategy if isinstance(strategy, str) else getattr(strategy, "name", "")
    if not isinstance(strategy, str) or strategy not in TEAM_STRATEGIES:
        raise ValidationError(
            f"strategy must be one of {TEAM_STRATEGIES} for simulate_teams, got {strategy!r}"
        )
    if not isinstance(assignment, Assignment) and assignment not in ASSIGNMENTS:
        raise ValidationError(
            f"assignment must be one of {ASSIGNMENTS} or an Assignment, got {assignment!r}"
        )
    if objective not in ("max", "sum"):
        raise ValidationError(f"objective must be 'max' or 'sum', got {objective!r}")
    sectors = as_int(sectors, "sectors", minimum=4)
    T_max = (
        scenario.max_steps
        if max_steps is None
        else as_int(max_steps, "max_steps", minimum=0, maximum=10_000_000)
    )
    if seed is not None:
        seed = as_int(seed, "seed", minimum=0)
    E_n, N = scenario.n_evaders, scenario.n_pursuers
    if E_n >= 2 and scenario.double_integrator:
        raise ScenarioError(
            f"scenario {scenario.name!r}: double-integrator pursuers with {E_n} evaders are not "
            f"supported by simulate_teams; use dynamics = 'single-integrator', or one evader "
            f"(played by encircle.simulate)"
        )
    if E_n >= 2 and (scenario.position_noise > 0 or scenario.input_noise > 0):
        raise ScenarioError(
            f"scenario {scenario.name!r}: position_noise/input_noise with {E_n} evaders are not "
            f"supported (the noise model is relative to one evader); set them to 0 or play one "
            f"evader"
        )
    if scenario.double_integrator:
        raise ScenarioError(
            f"scenario {scenario.name!r}: double-integrator pursuers are played by "
            f"encircle.simulate, not simulate_teams"
        )
    guaranteed = name in GUARANTEED_STRATEGIES
    policy = _resolve_evaders(evaders, E_n)

    ss = np.random.SeedSequence(seed)
    rng_s0, rng_e0, rng_noise = (np.random.default_rng(s) for s in ss.spawn(3))
    more = [np.random.default_rng(s) for s in ss.spawn(2 * (E_n - 1))] if E_n > 1 else []
    rng_strat = [rng_s0, *more[0::2]]
    rng_ev = [rng_e0, *more[1::2]]
    noise = Noise(scenario, rng_noise)
    noisy = noise.active

    limits = scenario.limits
    U: InputSet = limits.pursuer
    speeds = scenario.evader_speed_list
    W = [InputSet(s, scenario.norm) for s in speeds]
    r_c = float(scenario.capture_radius)

    P = np.empty((T_max + 1, N, 2))
    EV = np.empty((T_max + 1, E_n, 2))
    UP = np.zeros((T_max, N, 2))
    UE = np.zeros((T_max, E_n, 2))
    ct = np.zeros(T_max)
    ACT = np.zeros((T_max + 1, E_n), dtype=bool)
    GUA = np.zeros((T_max + 1, E_n), dtype=bool)
    ENC = np.zeros((T_max + 1, E_n), dtype=bool)
    MAR = np.full((T_max + 1, E_n), np.nan)
    TOF = np.full((T_max + 1, N), -1, dtype=np.int64)
    GRD = np.zeros((T_max + 1, N), dtype=bool)
    P[0], EV[0] = scenario.pursuers, scenario.evader_positions
    capture: list[int | None] = [None] * E_n
    failures = [0] * E_n
    events: list[dict[str, Any]] = []

    # -- t = 0: captures, then teams --------------------------------------------------------
    active0 = [True] * E_n
    d0 = P[0][:, None, :] - EV[0][None, :, :]
    for j in range(E_n):
        if float(np.hypot(d0[:, j, 0], d0[:, j, 1]).min()) <= r_c:
            capture[j] = 0
            active0[j] = False
    live0 = [j for j in range(E_n) if active0[j]]
    ctls: dict[int, _Ctl] = {}
    assign_info: dict[str, Any] = {}
    groups = np.full(N, -1, dtype=np.int64)
    state: MultiState | None = None
    if live0 and guaranteed:
        sub_e = EV[0][live0]
        if isinstance(assignment, Assignment):
            used = [i for team in assignment.teams for i in team]
            if assignment.n_evaders != E_n or len(live0) < E_n or (used and max(used) >= N):
                raise ValidationError(
                    f"the given assignment has {assignment.n_evaders} teams over pursuers up to "
                    f"{max(used, default=-1)}; the game has {E_n} evaders (all free at t = 0 "
                    f"needed) and {N} pursuers"
                )
            listed = sorted([*used, *assignment.unassigned])
            if listed != list(range(N)):
                missing = sorted(set(range(N)) - set(listed))
                twice = sorted({i for i in listed if listed.count(i) > 1})
                outside = sorted({i for i in listed if not 0 <= i < N})
                problems = [
                    *([f"pursuers {missing} are in no team and not unassigned"] if missing else []),
                    *([f"pursuers {twice} are listed twice"] if twice else []),
                    *([f"indices {outside} are not pursuers 0..{N - 1}"] if outside else []),
                ]
                raise ValidationError(
                    f"the given assignment does not split this game's {N} pursuers: "
                    + "; ".join(problems)
                    + " (compute it from this scenario's positions: split_pursuers)"
                )
            split = assignment
        else:
            split = split_pursuers(
                scenario,
                P[0],
                sub_e,
                method=assignment,
                objective=objective,
                sectors=sectors,
                partial=partial,
                speeds=[speeds[j] for j in live0],
            )
        if not split.complete and not partial:
            why = "; ".join(split.reasons)
            raise InfeasibleError(
                f"no split of the {N} pursuers covers every evader: evaders "
                f"{[live0[k] for k in split.uncovered]} cannot be covered ({why}); add pursuers "
                f"or pass partial=True (encircle run --partial) to guarantee as many as possible"
            )
        assign_info = split.to_dict()
        teams = [Team(j) for j in range(E_n)]
        for k, j in enumerate(live0):
            members = list(split.teams[k])
            if not members:
                continue
            try:
                strat = _start(
                    strategy,
                    scenario,
                    members,
                    P[0],
                    EV[0][j],
                    j,
                    0,
                    speeds[j],
                    sectors,
                    rng_strat[j],
                    seen=noise.observe(EV[0][j], P[0]) if noisy else None,
                )
            except (InfeasibleError, NoEGPError) as exc:
                raise InfeasibleError(
                    f"the team {members} of evader {j} cannot start {strategy}: {exc}"
                ) from exc
            ctls[j] = _Ctl(j, members, strat, rng_strat[j])
            g = [members[int(i)] for i in getattr(strat, "guardians", [])]
            c = [i for i in members if i not in g]
            teams[j] = Team(j, tuple(g), tuple(c), getattr(strat, "partition", None))
        idle = tuple(i for i in range(N) if all(i not in t.members for t in teams))
        state = MultiState(tuple(teams), tuple(active0), idle)
    elif live0:
        groups = nearest_groups(P[0], EV[0], active0)
        for j in live0:
            members = [int(i) for i in np.flatnonzero(groups == j)]
            if members:
                ctls[j] = _Ctl(
                    j,
                    members,
                    _start(
                        strategy,
                        scenario,
                        members,
                        P[0],
                        EV[0][j],
                        j,
                        0,
                        speeds[j],
                        sectors,
                        rng_strat[j],
                        # the reset's sensing, as simulate draws it for every strategy
                        seen=noise.observe(EV[0][j], P[0]) if noisy else None,
                    ),
                    rng_strat[j],
                )

    def members_of(j: int) -> list[int]:
        if state is not None:
            return list(state.teams[j].members)
        return [int(i) for i in np.flatnonzero(groups == j)]

    active = list(active0)

    def record(
        t: int, pos: NDArray[np.float64], ev: NDArray[np.float64], judged: list[bool]
    ) -> None:
        for j in range(E_n):
            ACT[t, j] = judged[j]
            mem = members_of(j)
            for i in mem:
                TOF[t, i] = j
            if state is not None:
                for i in state.teams[j].guardians:
                    GRD[t, i] = True
                GUA[t, j] = judged[j] and state.teams[j].guaranteed
            if judged[j] and not mem and t == 0 and capture[j] == 0:
                # captured at the start, before any team: judged against every pursuer, as
                # simulate judges its one evader
                mem = list(range(N))
            if judged[j] and mem:
                m = hull_margin(pos[mem], ev[j])
                MAR[t, j] = m
                ENC[t, j] = bool(m >= -geom_tol(pos[mem], ev[j]))

    # step 0: evaders captured at t = 0 are judged at t = 0 (as in simulate)
    record(0, P[0], EV[0], [True] * E_n)

    obs0 = TeamObservation(
        0,
        read_only_copy(EV[0]),
        read_only_copy(P[0]),
        tuple(active),
        tuple(tuple(members_of(j)) for j in range(E_n)),
        tuple(speeds),
    )
    if live0 and T_max > 0:
        sub_limits = [
            Limits(
                pursuer=U,
                evader=W[j],
                capture_radius=limits.capture_radius,
                encirclement_margin=limits.encirclement_margin,
                position_noise=limits.position_noise,
                input_noise=limits.input_noise,
            )
            for j in range(E_n)
        ]
        if isinstance(policy, PerEvader):
            policy.reset_each(obs0, sub_limits, rng_ev)
        else:
            reset = getattr(policy, "reset", None)
            if callable(reset):
                reset(obs0, limits, rng_e0)
    who = _name(policy)
    per = policy.policies if isinstance(policy, PerEvader) else None
    clock = time.perf_counter_ns
    T = 0
    for t in range(T_max if live0 else 0):
        pos, ev = P[t], EV[t]
        # evaders
        if per is not None:
            for j in range(E_n):
                if active[j]:
                    pol = per[j]
                    obs = checked_observation(t, read_only_copy(ev[j]), read_only_copy(pos))
                    UE[t, j] = project_input(W[j], check_evader_input(pol(obs), _name(pol)))
        else:
            tobs = TeamObservation(
                t,
                read_only_copy(ev),
                read_only_copy(pos),
                tuple(active),
                tuple(tuple(members_of(j)) for j in range(E_n)),
                tuple(speeds),
            )
            raw = np.asarray(policy(tobs), dtype=float)
            if raw.shape != (E_n, 2) or not np.all(np.isfinite(raw)):
                raise ValidationError(
                    f"team evader {who!r} returned inputs of shape {raw.shape} (or non-finite), "
                    f"need finite ({E_n}, 2)"
                )
            for j in range(E_n):
                if active[j]:
                    UE[t, j] = project_input(W[j], raw[j].copy())
        # pursuers
        t0 = clock()
        if noisy:
            seen_e, seen_p = noise.observe(ev[0], pos)
        for j, ctl in ctls.items():
            if not active[j]:
                continue
            if noisy:
                sobs = checked_observation(
                    t, read_only_copy(seen_e), read_only_copy(seen_p[ctl.base])
                )
            else:
                sobs = checked_observation(t, read_only_copy(ev[j]), read_only_copy(pos[ctl.base]))
            u = ctl.strategy.act(sobs)
            UP[t, ctl.base] = check_pursuer_inputs(u, U, len(ctl.base), ctl.strategy.name)
            extra = [i for i in members_of(j) if i not in ctl.base]
            if extra:
                UP[t, extra] = direct_charge_inputs(pos[extra], ev[j], U)
        for j in range(E_n):
            # an evader without a team controller (uncovered at the start, partial=True) that
            # gained pursuers released by a capture: they chase it by Direct Charge too
            if active[j] and j not in ctls:
                members = list(members_of(j))
                if members:
                    UP[t, members] = direct_charge_inputs(pos[members], ev[j], U)
        ct[t] = (clock() - t0) * 1e-9
        if noisy:
            UP[t] = noise.apply(UP[t])
        T = t + 1
        np.add(pos, UP[t], out=P[T])
        np.add(ev, UE[t], out=EV[T])
        # captured evaders stay where they were caught
        for j in range(E_n):
            if not active[j]:
                EV[T, j] = ev[j]
        judged = list(active)
        # Definition 2 per evader, as encircle.multi.captured_now (any pursuer, Euclidean)
        d = P[T][:, None, :] - EV[T][None, :, :]
        near = np.hypot(d[..., 0], d[..., 1]).min(axis=0)
        cap = (near <= r_c) & np.asarray(active, dtype=bool)
        record(T, P[T], EV[T], judged)
        if cap.any():
            for jj in np.flatnonzero(cap).tolist():
                capture[jj] = T
                active[jj] = False
            if state is not None:
                before = {i: state.team_of(i) for i in range(N)}
                state = release(state, cap, P[T], EV[T])
                moved = {i: state.team_of(i) for i in range(N) if state.team_of(i) != before[i]}
                events.append(
                    {
                        "t": T,
                        "captured": [int(j) for j in np.flatnonzero(cap)],
                        "released": {str(i): int(k) for i, k in moved.items()},
                    }
                )
                for jj in np.flatnonzero(cap).tolist():
                    gone = ctls.pop(jj, None)
                    if gone is not None:
                        failures[jj] += gone.strategy.solver_failures
                if repartition:
                    gained = sorted({k for k in moved.values() if k >= 0})
                    for k in gained:
                        state = _try_repartition(
                            state,
                            k,
                            ctls,
                            strategy,
                            scenario,
                            P[T],
                            EV[T],
                            T,
                            speeds[k],
                            sectors,
                            events,
                            failures,
                        )
            else:
                groups = nearest_groups(P[T], EV[T], active)
                events.append(
                    {
                        "t": T,
                        "captured": [int(j) for j in np.flatnonzero(cap)],
                        "groups": groups.tolist(),
                    }
                )
                for j in list(ctls):
                    if not active[j]:
                        failures[j] += ctls.pop(j).strategy.solver_failures
                for j in range(E_n):
                    mem = [int(i) for i in np.flatnonzero(groups == j)]
                    if active[j] and mem and (j not in ctls or ctls[j].base != mem):
                        old = ctls.get(j)
                        ctls[j] = _Ctl(
                            j,
                            mem,
                            _start(
                                strategy,
                                scenario,
                                mem,
                                P[T],
                                EV[T][j],
                                j,
                                T,
                                speeds[j],
                                sectors,
                                rng_strat[j],
                            ),
                            rng_strat[j],
                        )
                        if old is not None:
                            ctls[j].history = [*old.history, old.strategy.info()]
            if not any(active):
                break
    for j, ctl in ctls.items():
        failures[j] += ctl.strategy.solver_failures
    T1 = T + 1
    info: dict[str, Any] = {
        "events": events,
        "teams": {str(j): ctl.strategy.info() for j, ctl in ctls.items()},
        "repartition": repartition,
    }
    return TeamEpisode(
        scenario=scenario,
        strategy=name,
        evader_policy=who,
        seed=seed,
        pursuers=P[:T1],
        evaders=EV[:T1],
        pursuer_inputs=UP[:T],
        evader_inputs=UE[:T],
        active=ACT[:T1],
        guaranteed=GUA[:T1],
        encircled=ENC[:T1],
        hull_margin=MAR[:T1],
        team_of=TOF[:T1],
        guardian=GRD[:T1],
        compute_time=ct[:T],
        capture_steps=tuple(capture),
        solver_failures=tuple(failures),
        assignment=assign_info,
        info=info,
    )


def _try_repartition(
    state: MultiState,
    j: int,
    ctls: dict[int, _Ctl],
    strategy: str,
    scenario: Scenario,
    P: NDArray[np.float64],
    EV: NDArray[np.float64],
    t: int,
    speed: float,
    sectors: int,
    events: list[dict[str, Any]],
    failures: list[int],
) -> MultiState:
    """Re-partition team ``j`` on all its members if every new guardian's tube starts.

    Algorithm 1 and one tube per sector from the current state (a fresh
    :class:`~encircle.strategies.EGPTubeMPC` reset on the team): any refusal (no EGP, or
    a tube whose start is infeasible) leaves the team exactly as it was.
    """
    team = state.teams[j]
    members = list(team.members)
    old = ctls.get(j)
    if old is None or not team.guaranteed:
        return state
    try:
        strat = _start(strategy, scenario, members, P, EV[j], j, t, speed, sectors, old.rng)
    except (InfeasibleError, NoEGPError) as exc:
        events.append({"t": t, "repartition": j, "accepted": False, "reason": str(exc)})
        return state
    g = [members[int(i)] for i in getattr(strat, "guardians", [])]
    c = [i for i in members if i not in g]
    failures[j] += old.strategy.solver_failures
    ctls[j] = _Ctl(j, members, strat, old.rng, history=[*old.history, old.strategy.info()])
    events.append({"t": t, "repartition": j, "accepted": True, "guardians": g})
    return state.with_team(Team(j, tuple(g), tuple(c), getattr(strat, "partition", None)))
