"""Several evaders: split the pursuers into one encircling team per evader.

The problem
-----------
``N`` pursuers ``p_i`` and ``E`` evaders ``e_j``. A *split* gives each pursuer to at most one
evader's team. Team ``j`` *covers* evader ``j`` when it admits an EGP with ``M`` sectors
(:func:`encircle.partition.find_egp` on the team's positions exists), i.e. some ``M`` of its
members strictly encircle ``e_j`` with every cyclic angular gap in
``[2*margin, pi - 2*margin]`` (the closed form of :func:`encircle.partition.egp_feasible`);
those ``M`` are the team's guardians (Algorithm 1 on the team), the other members its chasers.
Adding members never uncovers a team, so guarantees are only about who is *not* shared.

Objective (a stated choice: the paper has one evader)
-----------------------------------------------------
The predicted capture time of pursuer ``i`` against evader ``j`` is

    t_ij = max(0, ||p_i - e_j||_2 - r_c) / (u_p - u_{e,j}),

the time a pursuer heading straight at an evader that runs straight away needs to close the
gap to the capture radius (:func:`predicted_capture_times`; without speeds the closing speed
is 1, so ``t_ij`` is a distance). A team's predicted capture time is that of its best member,
``T_j = min_{i in team j} t_ij``: in Algorithm 2 the capture is made by whoever gets there
first. Any other pairwise prediction can be given as ``costs`` (an ``(N, E)`` array). Among
the splits that cover **as many evaders as possible**, the one chosen minimises

* ``objective="max"``: the largest ``T_j`` over covered evaders, ties broken by the sum;
* ``objective="sum"``: the sum of ``T_j`` over covered evaders.

The team-level capture-time bound of :mod:`encircle.capture_bound` is not used: it is not
decomposable over members and costs far too much to evaluate for every candidate team.

The split returned
------------------
Every covered team holds ``M`` guardians (Algorithm 1 on the whole team) and possibly one
*closer*, the member that attains ``T_j`` when it is not a guardian. Every other pursuer is
a chaser of the **nearest covered evader** (Euclidean, ties to the lower index); this never
changes the optimum (more members can only lower ``T_j``). Evaders that cannot be covered have
empty teams, and each gets one line saying why.

Algorithms
----------
:func:`assign_exact` solves a MILP with HiGHS (:func:`scipy.optimize.milp`) whose binaries
say which pursuer guards, chases or closes for which evader, with the encirclement of each
guardian set written as linear covering constraints ("every arc of directions of width
``pi - 2*margin`` starting at a pursuer holds a guardian", ``_Milp``); no subsets are
enumerated. Among equal optima it takes the most compact teams (least total ``t_ij`` of
the guardians). It equals a brute force over all ``(E + 1)^N`` maps of pursuers to evaders
or to nobody (checked in the tests).

:func:`assign_greedy` picks guardian sets evader by evader (hardest evader first, several
orders, with and without each evader's closer reserved), from every valid subset of the
free pursuers when there are few, else from evenly spaced ones, preferring sets that leave
every later evader encircled and do not take later evaders' nearest pursuers, with a small
depth-first search when an evader is left out; closers are then exact given the guardians.
It is always valid (disjoint, every covered team checked with ``find_egp``) but may cover
fewer evaders, or reach a larger objective, than :func:`assign_exact`.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle._validate import as_int, as_nonnegative, as_positive
from encircle.errors import SolverError, ValidationError
from encircle.geometry import TWO_PI, geom_tol
from encircle.partition import ANGLE_MARGIN, AnglePartition, choose_subset, find_egp

__all__ = [
    "OBJECTIVES",
    "MAX_EXACT_SIZE",
    "Assignment",
    "predicted_capture_times",
    "assign_exact",
    "assign_greedy",
]

Objective = Literal["max", "sum"]

#: The objectives understood by :func:`assign_exact` and :func:`assign_greedy`.
OBJECTIVES: tuple[str, ...] = ("max", "sum")

#: Largest ``N * E`` :func:`assign_exact` accepts (its MILP has ``3 N E + E + 1``
#: variables; beyond this size HiGHS may take seconds or more).
MAX_EXACT_SIZE = 200

#: Largest number of ``M``-subsets of the free pursuers that :func:`assign_greedy` examines
#: all of (about 16 pursuers for ``M = 4``); beyond it, only evenly spaced candidates.
_ALL_SUBSETS = 2_000

#: Guardian sets tried per evader, and search nodes per pass, by the depth-first search of
#: :func:`assign_greedy` when its plain passes leave out an evader that admits an EGP.
_SEARCH_WIDTH = 4
_SEARCH_NODES = 60

#: Slack (relative, and absolute on costs scaled to at most 1) on the optimal largest team
#: cost when the sum is minimised next (the tie break of ``objective="max"``): far below any
#: difference between two splits that matters.
_TIE_RTOL = 1e-9


@dataclass(frozen=True)
class Assignment:
    """A split of the pursuers into one team per evader, or why there is none.

    Attributes
    ----------
    teams : tuple of tuple of int
        ``teams[j]``: the pursuers of evader ``j``'s team, sorted (empty when ``j`` is not
        covered, and for every evader when ``partial=False`` and the split is incomplete).
    guardians : tuple of tuple of int
        ``guardians[j][m]`` holds sector ``m`` of ``partitions[j]``: Algorithm 1
        (:func:`~encircle.partition.find_egp`) on team ``j``'s positions.
    chasers : tuple of tuple of int
        The other members of each team (sorted).
    partitions : tuple of AnglePartition or None
        The EGP of each covered team (``None`` when not covered).
    team_costs : tuple of float
        Predicted capture time ``T_j`` of each team (NaN when not covered).
    objective : {"max", "sum"}
        Which objective was minimised.
    value : float
        The objective over the covered teams (NaN when no team is formed).
    covered : tuple of int
        The evaders the best split guarantees (all of them when :attr:`complete`).
    uncovered : tuple of int
        The evaders it cannot guarantee.
    reasons : tuple of str
        One line per evader in ``uncovered``, in the same order.
    unassigned : tuple of int
        Pursuers in no team (all of them when no team is formed).
    method : {"exact", "greedy"}
        Which function produced it.
    seconds : float
        Wall time of the computation (not compared by ``==``).
    """

    teams: tuple[tuple[int, ...], ...]
    guardians: tuple[tuple[int, ...], ...]
    chasers: tuple[tuple[int, ...], ...]
    partitions: tuple[AnglePartition | None, ...] = field(compare=False, repr=False)
    team_costs: tuple[float, ...]
    objective: str
    value: float
    covered: tuple[int, ...]
    uncovered: tuple[int, ...]
    reasons: tuple[str, ...]
    unassigned: tuple[int, ...]
    method: str
    seconds: float = field(default=0.0, compare=False)

    @property
    def complete(self) -> bool:
        """Whether every evader is covered by its own team."""
        return not self.uncovered

    @property
    def n_evaders(self) -> int:
        """Number of evaders ``E``."""
        return len(self.teams)

    def team_of(self, pursuer: int) -> int:
        """Index of the evader whose team holds ``pursuer`` (``-1`` when in no team)."""
        for j, team in enumerate(self.teams):
            if pursuer in team:
                return j
        return -1

    def summary(self) -> str:
        """One line per evader: its team, guardians and predicted capture time, or why not."""
        lines = [f"{self.method} assignment, objective {self.objective} = {self.value:.6g}"]
        why = dict(zip(self.uncovered, self.reasons, strict=True))
        for j, team in enumerate(self.teams):
            if team:
                lines.append(
                    f"evader {j}: guardians {list(self.guardians[j])}, chasers "
                    f"{list(self.chasers[j])}, predicted capture time {self.team_costs[j]:.6g}"
                )
            else:
                lines.append(why.get(j, f"evader {j}: no team formed (the split is incomplete)"))
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form (partitions as ``start`` and ``widths``)."""
        return {
            "method": self.method,
            "objective": self.objective,
            "value": None if math.isnan(self.value) else self.value,
            "teams": [list(t) for t in self.teams],
            "guardians": [list(g) for g in self.guardians],
            "chasers": [list(c) for c in self.chasers],
            "partitions": [None if p is None else p.to_dict() for p in self.partitions],
            "team_costs": [None if math.isnan(c) else c for c in self.team_costs],
            "covered": list(self.covered),
            "uncovered": list(self.uncovered),
            "reasons": list(self.reasons),
            "unassigned": list(self.unassigned),
        }


# -- inputs -------------------------------------------------------------------------------


def _as_positions(value: ArrayLike, name: str) -> NDArray[np.float64]:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValidationError(f"{name} must be (K, 2) coordinates, got {value!r:.80}") from exc
    if name == "evaders" and arr.shape == (2,):
        arr = arr[None, :]  # the single-evader form
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 1:
        raise ValidationError(f"{name} must have shape (K, 2) with K >= 1, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValidationError(f"{name} must be finite, got {arr.tolist()!r:.80}")
    return arr


def predicted_capture_times(
    pursuers: ArrayLike,
    evaders: ArrayLike,
    *,
    capture_radius: float = 0.0,
    pursuer_speed: float | None = None,
    evader_speeds: float | ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Pairwise predicted capture times ``t_ij`` (see the module docstring).

    Parameters
    ----------
    pursuers : array_like, shape (N, 2)
    evaders : array_like, shape (E, 2) or (2,)
    capture_radius : float
        ``r_c`` (Euclidean), ``>= 0``.
    pursuer_speed, evader_speeds : float, optional
        ``u_p`` and ``u_{e,j}`` (one for all evaders, or one each); give both or neither.
        Each closing speed ``u_p - u_{e,j}`` must be positive. Without them the closing
        speed is 1 and ``t_ij = max(0, ||p_i - e_j||_2 - r_c)``.

    Returns
    -------
    ndarray, shape (N, E)
    """
    p = _as_positions(pursuers, "pursuers")
    e = _as_positions(evaders, "evaders")
    r_c = as_nonnegative(capture_radius, "capture_radius")
    d = p[:, None, :] - e[None, :, :]
    gap = np.maximum(0.0, np.hypot(d[..., 0], d[..., 1]) - r_c)
    if pursuer_speed is None and evader_speeds is None:
        return np.asarray(gap, dtype=float)
    if pursuer_speed is None or evader_speeds is None:
        raise ValidationError(
            f"give both pursuer_speed and evader_speeds or neither, got "
            f"pursuer_speed={pursuer_speed!r}, evader_speeds={evader_speeds!r}"
        )
    u_p = as_positive(pursuer_speed, "pursuer_speed")
    try:
        u_e = np.broadcast_to(np.asarray(evader_speeds, dtype=float), (e.shape[0],))
    except (TypeError, ValueError) as exc:
        raise ValidationError(
            f"evader_speeds must be one number or one per evader ({e.shape[0]}), "
            f"got {evader_speeds!r:.80}"
        ) from exc
    if not np.all(np.isfinite(u_e)) or np.any(u_e < 0):
        raise ValidationError(f"evader_speeds must be finite and >= 0, got {u_e.tolist()}")
    if np.any(u_e >= u_p):
        raise ValidationError(
            f"evader_speeds must be < pursuer_speed={u_p!r} (positive closing speed), "
            f"got {u_e.tolist()}"
        )
    return np.asarray(gap / (u_p - u_e)[None, :], dtype=float)


@dataclass(frozen=True)
class _Problem:
    p: NDArray[np.float64]
    e: NDArray[np.float64]
    sectors: int
    margin: float
    objective: str
    cost: NDArray[np.float64]  # (N, E)
    alpha: NDArray[np.float64]  # (N, E) angle of p_i around e_j in [0, 2 pi)
    usable: NDArray[np.bool_]  # (N, E) p_i away from e_j

    @property
    def n(self) -> int:
        return int(self.p.shape[0])

    @property
    def m(self) -> int:
        return int(self.e.shape[0])


def _problem(
    pursuers: ArrayLike,
    evaders: ArrayLike,
    sectors: int,
    objective: str,
    costs: ArrayLike | None,
    capture_radius: float,
    pursuer_speed: float | None,
    evader_speeds: float | ArrayLike | None,
    margin: float,
) -> _Problem:
    p = _as_positions(pursuers, "pursuers")
    e = _as_positions(evaders, "evaders")
    M = as_int(sectors, "sectors", minimum=4)
    if objective not in OBJECTIVES:
        raise ValidationError(f"objective must be one of {list(OBJECTIVES)}, got {objective!r}")
    if not (isinstance(margin, (int, float)) and 0 < margin < math.pi / 8):
        raise ValidationError(f"margin must be in (0, pi/8), got {margin!r}")
    if costs is None:
        cost = predicted_capture_times(
            p,
            e,
            capture_radius=capture_radius,
            pursuer_speed=pursuer_speed,
            evader_speeds=evader_speeds,
        )
    else:
        try:
            cost = np.array(costs, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValidationError(f"costs must be an (N, E) array, got {costs!r:.80}") from exc
        want = (p.shape[0], e.shape[0])
        if cost.shape != want:
            raise ValidationError(f"costs must have shape {want}, got {cost.shape}")
        if not np.all(np.isfinite(cost)) or np.any(cost < 0):
            raise ValidationError("costs must be finite and >= 0")
    d = p[:, None, :] - e[None, :, :]
    alpha = np.mod(np.arctan2(d[..., 1], d[..., 0]), TWO_PI)
    alpha = np.where(alpha >= TWO_PI, 0.0, alpha)
    # find_egp drops pursuers within geom_tol(team, e_j) of the evader; the tolerance of all
    # pursuers is at least the team's, so a pursuer usable here is usable there
    tol = np.array([geom_tol(p, e[j]) for j in range(e.shape[0])])
    usable = np.hypot(d[..., 0], d[..., 1]) > tol[None, :]
    return _Problem(p, e, M, float(margin), objective, cost, alpha, usable)


# -- shared helpers -----------------------------------------------------------------------


def _rows_valid(ang: NDArray[np.float64], margin: float) -> NDArray[np.bool_]:
    """Rows of angles (any order) whose cyclic gaps all lie in ``[2 margin, pi - 2 margin]``."""
    a = np.sort(ang, axis=1)
    gaps = np.diff(np.concatenate([a, a[:, :1] + TWO_PI], axis=1), axis=1)
    return np.asarray(np.all((gaps >= 2 * margin) & (gaps <= math.pi - 2 * margin), axis=1))


def _solo_reason(prob: _Problem, j: int) -> str:
    """Why evader ``j`` admits no EGP even with every pursuer ('' if it does)."""
    if prob.n < prob.sectors:
        return (
            f"evader {j}: an EGP with sectors={prob.sectors} needs {prob.sectors} "
            f"pursuers, there are {prob.n}"
        )
    egp = find_egp(prob.p, prob.e[j], prob.sectors, margin=prob.margin)
    return "" if egp.exists else f"evader {j}: no EGP even with all {prob.n} pursuers: {egp.reason}"


def _closer_of(prob: _Problem, team: list[int], j: int) -> int:
    """The member attaining ``T_j`` (ties to the lower index)."""
    c = prob.cost[team, j]
    return team[int(np.argmin(c))]


def _finish(
    prob: _Problem,
    members: dict[int, list[int]],
    reasons: dict[int, str],
    *,
    partial: bool,
    method: str,
    t0: float,
) -> Assignment:
    """Build the :class:`Assignment` from guardian sets plus closers of covered evaders.

    ``members[j]`` must already admit an EGP for ``e_j``; the remaining pursuers are given
    to the nearest covered evader, then Algorithm 1 picks each team's guardians.
    """
    E = prob.m
    covered = sorted(members)
    uncovered = [j for j in range(E) if j not in members]
    form = bool(covered) and (partial or not uncovered)
    teams: list[list[int]] = [[] for _ in range(E)]
    unassigned: list[int] = []
    if form:
        for j in covered:
            teams[j] = sorted(members[j])
        taken = {i for j in covered for i in members[j]}
        cov = np.array(covered)
        d = prob.p[:, None, :] - prob.e[None, cov, :]
        dist = np.hypot(d[..., 0], d[..., 1])
        for i in range(prob.n):
            if i not in taken:
                teams[int(cov[int(np.argmin(dist[i]))])].append(i)
        teams = [sorted(t) for t in teams]
    else:
        unassigned = list(range(prob.n))
    guardians: list[tuple[int, ...]] = [() for _ in range(E)]
    chasers: list[tuple[int, ...]] = [() for _ in range(E)]
    parts: list[AnglePartition | None] = [None] * E
    costs = [math.nan] * E
    for j in range(E):
        if not teams[j]:
            continue
        team = teams[j]
        egp = find_egp(prob.p[team], prob.e[j], prob.sectors, margin=prob.margin)
        if not egp.exists or egp.partition is None:
            raise SolverError(
                f"team {team} of evader {j} was chosen as encircling but find_egp found "
                f"no EGP: {egp.reason}"
            )
        g = tuple(team[int(k)] for k in egp.pursuers)
        guardians[j] = g
        chasers[j] = tuple(i for i in team if i not in g)
        parts[j] = egp.partition
        costs[j] = float(prob.cost[_closer_of(prob, team, j), j])
    live = [costs[j] for j in range(E) if teams[j]]
    if not live:
        value = math.nan
    elif prob.objective == "max":
        value = max(live)
    else:
        value = math.fsum(live)
    return Assignment(
        teams=tuple(tuple(t) for t in teams),
        guardians=tuple(guardians),
        chasers=tuple(chasers),
        partitions=tuple(parts),
        team_costs=tuple(costs),
        objective=prob.objective,
        value=value,
        covered=tuple(covered),
        uncovered=tuple(uncovered),
        reasons=tuple(reasons[j] for j in uncovered),
        unassigned=tuple(unassigned),
        method=method,
        seconds=time.perf_counter() - t0,
    )


def _joint_reason(prob: _Problem, j: int, covered: list[int], exact: bool) -> str:
    others = ", ".join(str(k) for k in covered) or "none"
    if exact:
        text = (
            f"evader {j}: admits an EGP on its own, but no split into disjoint teams covers "
            f"it as well: at most {len(covered)} of the {prob.m} evaders can be guaranteed at "
            f"once (covered: {others})"
        )
    else:
        text = (
            f"evader {j}: admits an EGP on its own, but the greedy split found no team for it "
            f"besides those of evaders {others} (assign_exact may find one)"
        )
    if prob.n < prob.sectors * prob.m:
        text += f"; each team needs {prob.sectors} guardians and there are {prob.n} pursuers"
    return text


# -- exact: MILP over guardian, chaser and closer roles ------------------------------------


def _cyclic_ahead(prob: _Problem, j: int) -> NDArray[np.float64]:
    """``ahead[i, k]``: counter-clockwise angle from ``p_i`` to ``p_k`` around ``e_j``.

    Computed as ``alpha_k - alpha_i`` or ``(alpha_k + 2*pi) - alpha_i``, the same
    arithmetic as the cyclic gaps of :func:`~encircle.partition.egp_feasible`, so the MILP
    decides boundary cases exactly as the closed form does.
    """
    a = prob.alpha[:, j]
    diff = a[None, :] - a[:, None]
    wrapped = (a[None, :] + TWO_PI) - a[:, None]
    return np.asarray(np.where(a[None, :] > a[:, None], diff, wrapped), dtype=float)


class _Milp:
    """The assignment MILP: who guards, who chases, who is the closer of each evader.

    Variables: ``g_ij`` (pursuer ``i`` a guardian of ``j``, binary), ``y_ij`` (``i`` is a
    chaser of ``j`` that closes for it, binary), ``z_ij`` (``i`` is the closer of ``j``,
    continuous in [0, 1]), ``u_j`` (evader ``j`` covered, binary) and ``T`` (largest team
    cost, on costs scaled to at most 1). Constraints:

    * ``sum_i g_ij = M u_j``, and ``g_ij = 0`` for a pursuer at the evader;
    * each pursuer has at most one role: ``sum_j (g_ij + y_ij) <= 1``;
    * encirclement of the guardians (all cyclic gaps of the chosen angles in
      ``[2 margin, pi - 2 margin]``): for every usable pursuer ``k``, the arc of directions
      ``(alpha_k, alpha_k + pi - 2 margin]`` holds a guardian, ``sum_i g_ij >= u_j`` over
      the ``i`` in it; ``g_ij <= u_j``; ``g_ij + g_kj <= 1`` for pursuers less than
      ``2 margin`` apart;
    * at most one closing chaser per team, ``sum_i y_ij <= u_j`` (other chasers cannot
      lower ``T_j``, and leaving them out removes equivalent solutions);
    * ``z_ij <= g_ij + y_ij``, ``sum_i z_ij = u_j`` and
      ``sum_i t_ij z_ij <= T``: minimising puts ``z`` on the best member, so
      ``sum_i t_ij z_ij = T_j``.

    The arcs are exact: the guardians' largest gap exceeds ``pi - 2 margin`` iff some
    half-open arc of that length holds none of them, and an arc turning counter-clockwise
    loses a pursuer only when its open start passes one, so the arcs starting at pursuers
    hold the fewest. Hence a feasible ``g`` is exactly a guardian set that
    :func:`~encircle.partition.egp_feasible` accepts; and this covering form has a much
    tighter LP relaxation than "each guardian has a guardian successor".
    """

    def __init__(self, prob: _Problem) -> None:
        N, E, M = prob.n, prob.m, prob.sectors
        self.N, self.E = N, E
        # costs scaled to [0, 1]: the same optimum, and objective coefficients of one scale
        # (HiGHS repairs presolved incumbents less often)
        top = float(prob.cost.max())
        self.cost = prob.cost / top if top > 0 else prob.cost
        self.og, self.oy, self.oz = 0, N * E, 2 * N * E
        self.ou = 3 * N * E
        self.oT = self.ou + E
        self.nv = self.oT + 1
        rows: list[int] = []
        cols: list[int] = []
        vals: list[float] = []
        lo: list[float] = []
        hi: list[float] = []

        def add(entries: list[tuple[int, float]], low: float, high: float) -> None:
            r = len(lo)
            for col, v in entries:
                rows.append(r)
                cols.append(col)
                vals.append(v)
            lo.append(low)
            hi.append(high)

        upper = np.ones(self.nv)
        upper[self.oT] = np.inf
        reach = math.pi - 2 * prob.margin
        for j in range(E):
            ok = prob.usable[:, j]
            for bad in np.flatnonzero(~ok).tolist():
                upper[self.g(bad, j)] = 0.0
            add([(self.g(i, j), 1.0) for i in range(N)] + [(self.ou + j, -float(M))], 0.0, 0.0)
            ahead = _cyclic_ahead(prob, j)
            a = prob.alpha[:, j]
            same = (a[:, None] == a[None, :]) & ~np.eye(N, dtype=bool)
            close = 2 * prob.margin
            behind = ahead.T
            near = (ahead < close) | (behind < close) | same
            succ = (ahead > 0) & (ahead <= reach) & ok[None, :]
            for k in np.flatnonzero(ok).tolist():
                arc = np.flatnonzero(succ[k]).tolist()
                add([(self.g(i, j), 1.0) for i in arc] + [(self.ou + j, -1.0)], 0.0, np.inf)
                add([(self.g(k, j), 1.0), (self.ou + j, -1.0)], -np.inf, 0.0)
                for i in np.flatnonzero(near[k] & ok).tolist():
                    if i > k:
                        add([(self.g(k, j), 1.0), (self.g(i, j), 1.0)], -np.inf, 1.0)
        for i in range(N):
            entries = [(self.g(i, j), 1.0) for j in range(E)]
            add(entries + [(self.y(i, j), 1.0) for j in range(E)], -np.inf, 1.0)
        for i in range(N):
            for j in range(E):
                add([(self.z(i, j), 1.0), (self.y(i, j), -1.0), (self.g(i, j), -1.0)], -np.inf, 0.0)
        for j in range(E):
            add([(self.y(i, j), 1.0) for i in range(N)] + [(self.ou + j, -1.0)], -np.inf, 0.0)
        for j in range(E):
            add([(self.z(i, j), 1.0) for i in range(N)] + [(self.ou + j, -1.0)], 0.0, 0.0)
            entries = [(self.z(i, j), float(self.cost[i, j])) for i in range(N)]
            add([*entries, (self.oT, -1.0)], -np.inf, 0.0)
        # scipy.optimize and scipy.sparse are imported where used: importing them costs more
        # than the rest of a worker's start-up
        from scipy.optimize import LinearConstraint
        from scipy.sparse import coo_matrix, csr_matrix

        A = csr_matrix(coo_matrix((vals, (rows, cols)), shape=(len(lo), self.nv)))
        self.base = LinearConstraint(A, np.array(lo), np.array(hi))
        self.upper = upper
        self.integrality = np.zeros(self.nv)
        self.integrality[: self.oz] = 1
        self.integrality[self.ou : self.oT] = 1

    def g(self, i: int, j: int) -> int:
        return self.og + i * self.E + j

    def members(self, prob: _Problem, x: NDArray[np.float64]) -> dict[int, list[int]]:
        """Guardians plus closing chaser of each covered evader, from a solution."""
        out: dict[int, list[int]] = {}
        for j in range(self.E):
            if x[self.ou + j] > 0.5:
                team = [i for i in range(self.N) if x[self.g(i, j)] > 0.5]
                extra = [i for i in range(self.N) if x[self.y(i, j)] > 0.5]
                best = _closer_of(prob, team + extra, j)
                out[j] = team if best in team else [*team, best]
        return out

    def y(self, i: int, j: int) -> int:
        return self.oy + i * self.E + j

    def z(self, i: int, j: int) -> int:
        return self.oz + i * self.E + j

    def solve(
        self,
        c: NDArray[np.float64],
        *,
        covered: int | None = None,
        t_max: float = np.inf,
        s_max: float = np.inf,
    ) -> NDArray[np.float64]:
        """Minimise ``c @ x``; optionally fix the coverage and cap ``T`` and ``sum_j T_j``."""
        from scipy.optimize import Bounds, LinearConstraint, milp

        upper = self.upper.copy()
        upper[self.oT] = t_max
        cons = [self.base]
        if covered is not None:
            row = np.zeros((1, self.nv))
            row[0, self.ou : self.oT] = 1.0
            cons.append(LinearConstraint(row, covered, covered))
        if s_max < np.inf:
            row = np.zeros((1, self.nv))
            for i in range(self.N):
                for j in range(self.E):
                    row[0, self.z(i, j)] = self.cost[i, j]
            cons.append(LinearConstraint(row, -np.inf, s_max))
        res = milp(
            c,
            constraints=cons,
            integrality=self.integrality,
            bounds=Bounds(np.zeros(self.nv), upper),
            options={"mip_rel_gap": 0.0},
        )
        if res.status != 0 or res.x is None:
            raise SolverError(f"HiGHS could not solve the assignment MILP: {res.message}")
        return np.asarray(res.x, dtype=float)

    def values(self, members: dict[int, list[int]]) -> tuple[float, float]:
        """Largest and total (scaled) team cost of a solution, recomputed exactly."""
        costs = [float(self.cost[m, j].min()) for j, m in members.items()]
        return (max(costs), math.fsum(costs)) if costs else (0.0, 0.0)


def assign_exact(
    pursuers: ArrayLike,
    evaders: ArrayLike,
    *,
    sectors: int = 4,
    objective: Objective = "max",
    costs: ArrayLike | None = None,
    capture_radius: float = 0.0,
    pursuer_speed: float | None = None,
    evader_speeds: float | ArrayLike | None = None,
    partial: bool = False,
    margin: float = ANGLE_MARGIN,
) -> Assignment:
    """The optimal split of the pursuers into one encircling team per evader.

    Parameters
    ----------
    pursuers : array_like, shape (N, 2)
        Pursuer positions.
    evaders : array_like, shape (E, 2) or (2,)
        Evader positions.
    sectors : int
        ``M >= 4``: guardians per team (the EGP's sectors).
    objective : {"max", "sum"}
        Minimise the largest (ties: the sum) or the sum of the teams' predicted capture
        times ``T_j`` (module docstring).
    costs : array_like, shape (N, E), optional
        Pairwise predictions ``t_ij`` to use instead of :func:`predicted_capture_times`.
    capture_radius, pursuer_speed, evader_speeds : float, optional
        Passed to :func:`predicted_capture_times` when ``costs`` is not given.
    partial : bool
        When no split covers every evader: return the best split covering as many as
        possible (True) or form no team at all (False). Either way ``uncovered`` and
        ``reasons`` name the evaders left out.
    margin : float
        Angular margin of eq. (ERPQP) (see :mod:`encircle.partition`).

    Returns
    -------
    Assignment
        ``method="exact"``. Optimal up to HiGHS's absolute MIP gap (1e-6 on the objective).

    Raises
    ------
    ValidationError
        Bad shapes or values, or ``N * E`` above :data:`MAX_EXACT_SIZE`.
    SolverError
        HiGHS fails (it does not on valid input: covering nobody is always feasible).

    Notes
    -----
    A MILP solved by HiGHS (``_Milp``), lexicographically: the number of covered
    evaders, weighted above any change of the objective, with the objective in one solve;
    for ``"max"`` a second solve minimises the sum of ``T_j``; a last one, among those
    optima, the guardians' total ``t_ij`` (compact teams: with ties, which are common, the
    guardians are the nearest that work). Each stage fixes the coverage and holds the
    earlier values within ``1e-9`` (relative) of their optima.
    """
    t0 = time.perf_counter()
    prob = _problem(
        pursuers,
        evaders,
        sectors,
        objective,
        costs,
        capture_radius,
        pursuer_speed,
        evader_speeds,
        margin,
    )
    if prob.n * prob.m > MAX_EXACT_SIZE:
        raise ValidationError(
            f"assign_exact takes N * E <= MAX_EXACT_SIZE={MAX_EXACT_SIZE}, got N={prob.n}, "
            f"E={prob.m}; use assign_greedy"
        )
    E = prob.m
    lp = _Milp(prob)
    c = np.zeros(lp.nv)
    for i in range(prob.n):
        for j in range(E):
            c[lp.z(i, j)] = lp.cost[i, j]
    # one more covered evader outweighs any change of the objective (all T_j <= max t_ij)
    big = 1.0 + float(lp.cost.max(axis=0).sum())
    first = np.zeros(lp.nv)
    first[lp.ou : lp.oT] = -big
    if objective == "max":
        first[lp.oT] = 1.0
    else:
        first += c
    members = lp.members(prob, lp.solve(first))
    # later stages cap what earlier ones achieved, recomputed exactly from the integral
    # solution (HiGHS's own values may be off by its feasibility tolerance), so each is
    # feasible by construction; should HiGHS still fail, the previous solution stands
    compact = np.zeros(lp.nv)
    for i in range(prob.n):
        for j in range(E):
            compact[lp.g(i, j)] = lp.cost[i, j]
    stages = [c, compact] if objective == "max" else [compact]
    for cost_vector in stages:
        t_star, s_star = lp.values(members)
        caps = {"t_max": t_star * (1 + _TIE_RTOL) + _TIE_RTOL} if objective == "max" else {}
        if cost_vector is compact:
            caps["s_max"] = s_star * (1 + _TIE_RTOL) + _TIE_RTOL
        try:
            x = lp.solve(cost_vector, covered=len(members), **caps)
        except SolverError:
            break
        members = lp.members(prob, x)
    covered = sorted(members)
    reasons = {
        j: _solo_reason(prob, j) or _joint_reason(prob, j, covered, exact=True)
        for j in range(E)
        if j not in members
    }
    return _finish(prob, members, reasons, partial=partial, method="exact", t0=t0)


# -- greedy -------------------------------------------------------------------------------


def _greedy_candidates(prob: _Problem, pool: NDArray[np.intp], j: int) -> NDArray[np.intp]:
    """Guardian sets for evader ``j`` from ``pool``: rows of ``M`` global indices.

    Every valid ``M``-subset of the usable pool members when there are at most
    ``_ALL_SUBSETS`` subsets. Otherwise, from every pool member as anchor, the members
    nearest (on either side) to the ideal directions ``anchor + 2*pi*m/M`` (``2^(M-1)``
    variants for ``M <= 5``, the nearest only beyond), keeping the distinct, valid ones; if
    none, the constructive choice of
    :func:`~encircle.partition.choose_subset`.
    """
    M = prob.sectors
    cand = pool[prob.usable[pool, j]]
    n = cand.size
    if n < M:
        return np.zeros((0, M), dtype=np.intp)
    if math.comb(n, M) <= _ALL_SUBSETS:
        rows = np.array(list(itertools.combinations(range(n), M)), dtype=np.intp)
        rows = rows[_rows_valid(prob.alpha[cand[rows], j], prob.margin)]
        return np.asarray(cand[rows], dtype=np.intp)
    a_all = prob.alpha[cand, j]
    order = np.argsort(a_all, kind="stable")
    a = a_all[order]
    ext = np.concatenate([a - TWO_PI, a, a + TWO_PI])
    ext_idx = np.concatenate([np.arange(n)] * 3)
    targets = a[:, None] + (TWO_PI / M) * np.arange(1, M)[None, :]
    right = np.clip(np.searchsorted(ext, targets), 1, ext.size - 1)
    left = right - 1
    nearest = np.where(targets - ext[left] <= ext[right] - targets, left, right)
    if M <= 5:
        variants = np.array(list(itertools.product((0, 1), repeat=M - 1)), dtype=bool)
        picks = np.where(variants[None, :, :], right[:, None, :], left[:, None, :])
        picks = np.concatenate([nearest[:, None, :], picks], axis=1)
    else:
        picks = nearest[:, None, :]
    anchors = np.broadcast_to((n + np.arange(n))[:, None, None], (n, picks.shape[1], 1))
    rows = ext_idx[np.concatenate([anchors, picks], axis=2).reshape(-1, M)]
    rows = np.sort(rows, axis=1)
    rows = rows[np.all(np.diff(rows, axis=1) > 0, axis=1)]
    rows = rows[_rows_valid(a[rows], prob.margin)] if rows.size else rows
    if rows.shape[0] == 0:
        sub = choose_subset(a, M, prob.margin)
        if sub is None:
            return np.zeros((0, M), dtype=np.intp)
        rows = np.sort(np.asarray(sub, dtype=np.intp))[None, :]
    if M * math.log2(max(n, 2)) < 62:
        keys = rows @ (n ** np.arange(M, dtype=np.int64))  # rows are sorted: keys distinct
        rows = rows[np.sort(np.unique(keys, return_index=True)[1])]
    else:
        rows = np.unique(rows, axis=0)
    return np.asarray(cand[order[rows]], dtype=np.intp)


def _slack_after(
    prob: _Problem, pool: NDArray[np.intp], taken: NDArray[np.bool_], k: int
) -> NDArray[np.float64]:
    """``pi - 2 margin`` minus the largest angular gap around ``e_k`` of what each row leaves.

    ``taken`` is ``(R, N)``: row ``r`` removes the pursuers ``taken[r]`` from ``pool``.
    ``-inf`` where fewer than ``M`` usable pursuers would remain.
    """
    R = taken.shape[0]
    ids = pool[prob.usable[pool, k]]
    if ids.size == 0:
        return np.full(R, -np.inf)
    order = np.argsort(prob.alpha[ids, k], kind="stable")
    ids = ids[order]
    a = prob.alpha[ids, k]
    n = ids.size
    keep = ~taken[:, ids]  # (R, n)
    count = keep.sum(axis=1)
    pos = np.where(keep, np.arange(n)[None, :], -1)
    last_le = np.maximum.accumulate(pos, axis=1)
    prev = np.concatenate([np.full((R, 1), -1), last_le[:, :-1]], axis=1)
    inner = np.where(keep & (prev >= 0), a[None, :] - a[np.maximum(prev, 0)], -np.inf)
    first = np.argmax(keep, axis=1)
    wrap = a[first] + TWO_PI - a[np.maximum(last_le[:, -1], 0)]
    gap = np.maximum(inner.max(axis=1), wrap)
    slack = (math.pi - 2 * prob.margin) - gap
    return np.where(count >= prob.sectors, slack, -np.inf)


def _team_value(values: list[float], objective: str) -> tuple[float, float]:
    if not values:
        return (0.0, 0.0)
    s = math.fsum(values)
    return (max(values), s) if objective == "max" else (s, 0.0)


def _greedy_pass(
    prob: _Problem, order: list[int], reserve: bool, width: int = 1
) -> tuple[dict[int, list[int]], tuple[float, float]]:
    """Guardian sets evader by evader in ``order``; then the closers, exact given them.

    With ``reserve``, each evader's closer is matched first (``_match`` over all
    pursuers) and kept out of the other evaders' guardian sets. With ``width > 1``, a
    depth-first search that tries up to ``width`` ranked guardian sets per evader (at most
    ``_SEARCH_NODES`` in all) while some later evader is left out; ``width=1`` is the
    plain greedy pass.
    """
    held: dict[int, int] = {}
    if reserve and order:
        js = np.array(order)
        t = prob.cost[:, js]
        for r, col in _match(t, np.full(js.size, float(t.max()) + 1.0), prob.objective):
            held[int(js[col])] = r

    def free_for(k: int, base: NDArray[np.intp]) -> NDArray[np.intp]:
        others = [i for e, i in held.items() if e != k]
        return base[~np.isin(base, others)] if others else base

    def ranked(pos: int, pool: NDArray[np.intp], chosen: dict[int, list[int]]) -> list[list[int]]:
        j = order[pos]
        rows = _greedy_candidates(prob, free_for(j, pool), j)
        if rows.shape[0] == 0:
            return []
        later = order[pos + 1 :]
        taken = np.zeros((rows.shape[0], prob.n), dtype=bool)
        taken[np.arange(rows.shape[0])[:, None], rows] = True
        slack = np.full(rows.shape[0], np.inf)
        for k in later:
            slack = np.minimum(slack, _slack_after(prob, free_for(k, pool), taken, k))
        ok = slack >= 0
        # proxy of the objective: fixed teams keep their guardians' best cost, the others
        # the best of the pool that this choice leaves them
        rest = ~taken[:, pool]  # (R, |pool|)
        parts = [np.full(rows.shape[0], float(prob.cost[g, k].min())) for k, g in chosen.items()]
        own = prob.cost[rows, j].min(axis=1)
        left_j = np.where(rest, prob.cost[pool, j][None, :], np.inf).min(axis=1)
        parts.append(np.minimum(own, left_j))
        for k in later:
            parts.append(np.where(rest, prob.cost[pool, k][None, :], np.inf).min(axis=1))
        stack = np.vstack(parts)
        proxy = stack.max(axis=0) if prob.objective == "max" else stack.sum(axis=0)
        best = np.lexsort((-slack, proxy, ~ok))[:width]
        return [[int(i) for i in rows[r]] for r in best.tolist()]

    nodes = 0

    def search(
        pos: int, pool: NDArray[np.intp], chosen: dict[int, list[int]]
    ) -> tuple[dict[int, list[int]], NDArray[np.intp]]:
        nonlocal nodes
        if pos == len(order):
            return chosen, pool
        full = len(chosen) + len(order) - pos
        found: tuple[dict[int, list[int]], NDArray[np.intp]] | None = None
        for k, row in enumerate(ranked(pos, pool, chosen)):
            if k and nodes >= _SEARCH_NODES:
                break
            nodes += 1
            res = search(pos + 1, pool[~np.isin(pool, row)], {**chosen, order[pos]: row})
            if found is None or len(res[0]) > len(found[0]):
                found = res
            if len(found[0]) == full:
                return found
        if found is None or (len(found[0]) < full - 1 and nodes < _SEARCH_NODES):
            res = search(pos + 1, pool, chosen)  # leave this evader out
            if found is None or len(res[0]) > len(found[0]):
                found = res
        return found

    chosen, pool = search(0, np.arange(prob.n, dtype=np.intp), {})
    teams = _add_closers(prob, chosen, pool)
    vals = [float(prob.cost[t, j].min()) for j, t in teams.items()]
    return teams, _team_value(vals, prob.objective)


def _add_closers(
    prob: _Problem, chosen: dict[int, list[int]], pool: NDArray[np.intp]
) -> dict[int, list[int]]:
    """Give each team at most one leftover pursuer to minimise the objective (exact)."""
    teams = {j: list(g) for j, g in chosen.items()}
    if not teams or pool.size == 0:
        return teams
    js = np.array(sorted(teams))
    g = np.array([prob.cost[teams[j], j].min() for j in js])
    for r, col in _match(prob.cost[np.ix_(pool, js)], g, prob.objective):
        teams[int(js[col])].append(int(pool[r]))
    return teams


def _match(t: NDArray[np.float64], g: NDArray[np.float64], objective: str) -> list[tuple[int, int]]:
    """Pairs (row, team) giving each team at most one row, optimal for the objective.

    Team ``k`` costs ``min(g_k, t_rk)`` with its row ``r`` (``g_k`` without one). ``"sum"``:
    an assignment problem on the gains ``min(t, g) - g``. ``"max"``: the smallest level
    ``tau`` such that every team above it gets its own row at most ``tau`` (bisection on
    the levels with a bipartite matching), then the sum under that level. Only pairs that
    lower a team's cost are returned.
    """
    gain = np.minimum(t, g[None, :]) - g[None, :]  # <= 0
    if objective == "max":
        levels = np.unique(np.concatenate([g, t[t < g[None, :]]]))
        # no level below every team's own best is reachable, and that one often is
        floor = float(np.max(np.minimum(g, t.min(axis=0)))) if t.shape[0] else float(g.max())
        lo, hi = int(np.searchsorted(levels, floor)), levels.size - 1  # max(g) is reachable
        while lo < hi:
            mid = (lo + hi) // 2
            if _reachable(t, g, float(levels[mid])):
                hi = mid
            else:
                lo = mid + 1
        tau = float(levels[lo])
        need = g > tau
        fits = t <= tau
        big = 4.0 * (float(np.abs(gain).sum()) + 1.0)
        gain = np.where(need[None, :] & ~fits, big, gain)
        gain = np.where(need[None, :] & fits, gain - big, gain)
    from scipy.optimize import linear_sum_assignment

    rows, cols = linear_sum_assignment(gain)
    return [(r, c) for r, c in zip(rows.tolist(), cols.tolist(), strict=True) if gain[r, c] < 0]


def _reachable(t: NDArray[np.float64], g: NDArray[np.float64], tau: float) -> bool:
    """Whether every team with cost above ``tau`` can get its own leftover at most ``tau``."""
    need = np.flatnonzero(g > tau)
    if need.size == 0:
        return True
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import maximum_bipartite_matching

    graph = csr_matrix((t[:, need] <= tau).T.astype(np.int8))
    match = maximum_bipartite_matching(graph, perm_type="column")
    return bool(np.all(match >= 0))


def assign_greedy(
    pursuers: ArrayLike,
    evaders: ArrayLike,
    *,
    sectors: int = 4,
    objective: Objective = "max",
    costs: ArrayLike | None = None,
    capture_radius: float = 0.0,
    pursuer_speed: float | None = None,
    evader_speeds: float | ArrayLike | None = None,
    partial: bool = False,
    margin: float = ANGLE_MARGIN,
) -> Assignment:
    """A fast split into encircling teams (same arguments as :func:`assign_exact`).

    Evaders are taken hardest first (the smallest slack ``pi - 2*margin`` minus the largest
    angular gap of all pursuers around them) and, for ``E <= 3``, in every other order too,
    else in the rotations of the first; each order is run twice, with each evader's closer
    reserved first (matched over all pursuers) and without. The best of these ``2 E!`` or
    ``2 E`` passes wins (most evaders covered, then the objective). In a pass each evader
    takes, from the pursuers still free, the candidate
    guardian set (``_greedy_candidates``) that (1) leaves every later evader encircled
    by the free pursuers, (2) minimises the objective estimated with every later evader's
    nearest free pursuer, (3) leaves the largest angular slack. Closers are then chosen
    exactly for those guardians (bottleneck matching, then an assignment problem).

    Returns
    -------
    Assignment
        ``method="greedy"``: always valid, not always optimal, and it may leave out evaders
        that :func:`assign_exact` covers (its reasons say so).
    """
    t0 = time.perf_counter()
    prob = _problem(
        pursuers,
        evaders,
        sectors,
        objective,
        costs,
        capture_radius,
        pursuer_speed,
        evader_speeds,
        margin,
    )
    E = prob.m
    reasons = {j: r for j in range(E) if (r := _solo_reason(prob, j))}
    live = [j for j in range(E) if j not in reasons]
    every = np.arange(prob.n, dtype=np.intp)
    probe = np.zeros((1, prob.n), dtype=bool)
    slack = {j: float(_slack_after(prob, every, probe, j)[0]) for j in live}
    first = sorted(live, key=lambda j: (slack[j], j))
    if len(first) <= 3:
        others = [list(o) for o in itertools.permutations(first)][1:]
    else:
        others = [first[r:] + first[:r] for r in range(1, len(first))]
    best: tuple[int, float, float] | None = None
    best_teams: dict[int, list[int]] = {}
    for width in (1, _SEARCH_WIDTH):
        if width > 1 and best is not None and -best[0] == len(live):
            break  # the search only runs while some evader that admits an EGP is left out
        for order in [first, *others]:
            for reserve in (True, False):
                teams, (v1, v2) = _greedy_pass(prob, order, reserve, width)
                key = (-len(teams), v1, v2)
                if best is None or key < best:
                    best, best_teams = key, teams
            if width > 1 and -best[0] == len(live):  # type: ignore[index]
                break
    covered = sorted(best_teams)
    for j in range(E):
        if j not in best_teams:
            reasons.setdefault(j, _joint_reason(prob, j, covered, exact=False))
    return _finish(prob, best_teams, reasons, partial=partial, method="greedy", t0=t0)
