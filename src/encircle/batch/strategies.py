"""The built-in pursuit strategies for many episodes at once, bit for bit the scalar ones.

Each class plays one registered strategy (:data:`encircle.STRATEGIES`) in every episode of
a batch: :meth:`BatchStrategy.act` takes what the pursuers of the active episodes observe,
``E (n, 2)`` and ``P (n, N, 2)``, and returns their inputs ``(n, N, 2)``, each episode's
rows equal, bit for bit, to the scalar strategy's ``act`` on that episode.

``direct-charge``
    :meth:`~encircle.sets.InputSet.toward` the evader, on arrays.
``voronoi``
    The batched evader cell of :mod:`encircle.batch.cells`, then ``toward`` the targets.
``egp-tmpc``, ``egp-tmpc-paper``
    Each episode's strategy is a scalar :class:`~encircle.strategies.EGPTubeMPC`, reset by
    its own code (EGP, guardians, one :class:`~encircle.tube.SectorTube` per sector), so
    the tube state machine stays the single truth. Per step, the chasers' Direct Charge is
    evaluated on arrays; for the guardians, every tube whose *current* explicit law (the
    one :meth:`encircle.tube.explicit.LawCache.locate` tries first) certifies the state is
    answered in one vectorised pass over the stacked coefficients of those laws: the
    certificate rows ``c0 x0 + c1 x1 + c2 <= 0``, the law's head ``y[0:4] = (a x0 + b x1)
    + c`` and the input ``u = v_0 + z_0 - x`` projected onto ``U``, with the operations
    of ``SectorTube.control_xy`` in their order. Every other guardian (its current law
    does not certify, the law keeps its unpruned certificate, the state is outside the
    laws' domain, or the tube has no law) is answered by the tube's own scalar
    :meth:`~encircle.tube.SectorTube.control_xy`, which searches the other laws or calls
    the QP backend exactly as in :func:`encircle.simulate`.

What a certified hit changes in a tube (the hit counter, the pending law and state, the
plan's head) is written back to the tube before its next scalar call and at the end of
the episode, so the tube is then in the state the scalar loop leaves it in. This reads
and writes private attributes of :class:`~encircle.tube.SectorTube` and
:class:`~encircle.tube.explicit.LawCache`; :func:`_tube_protocol_ok` checks that they
exist, and a tube that lacks any of them is answered by ``control_xy`` every step.

An ``egp-tmpc`` episode whose strategy, once reset, does not play that plain team step
(a guidance law in force, as ``guidance="auto"`` gives in the disk norm:
the guided safety projection of :meth:`~encircle.tube.SectorTube.guided_xy` has no
vectorised replica; an online re-partition; or ``u_e != 1``, where the tubes work in
units of ``u_e``) is played by its own ``act``, the batch's other episodes still on
arrays. Any other strategy (a user-registered name, or a subclass registered under a
built-in name) runs per episode through its own scalar instance
(:class:`ScalarStrategies`), so it equals :func:`encircle.simulate` bit for bit.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from typing import Any

import numpy as np
from numpy.typing import NDArray

from encircle import kernels
from encircle.batch import _sets
from encircle.batch._common import EpisodeConstants, observation
from encircle.batch._memo import RESETS, offer_reset, reset_key
from encircle.batch.cells import evader_cells, voronoi_step
from encircle.errors import ValidationError
from encircle.game import numeric_array
from encircle.observation import Observation
from encircle.scenario import Limits
from encircle.strategies import (
    DirectCharge,
    EGPTubeMPC,
    PursuitStrategy,
    VoronoiPartition,
    make_strategy,
)
from encircle.strategies.voronoi import warn_box_unreached

__all__ = [
    "BatchStrategy",
    "ScalarStrategies",
    "VECTORISED_STRATEGIES",
    "make_batch_strategy",
]

F64 = NDArray[np.float64]
I64 = NDArray[np.intp]


class BatchStrategy(ABC):
    """One pursuit strategy played in every episode of a batch.

    Parameters
    ----------
    name : str
        The registered name (also the episodes' ``strategy``).
    constants : EpisodeConstants
        The episodes' input sets.
    """

    #: Whether :meth:`reset` keeps or draws from its generator. A class that sets it to
    #: False is handed a shared placeholder by the engine (its episodes' streams are then
    #: not built: a generator nobody draws from changes no result).
    uses_rng: bool = True

    #: Whether :meth:`reset` reads nothing but the episode's index (neither its observation
    #: nor its limits nor its generator) and raises nothing. The engine then starts all
    #: such episodes with one :meth:`reset_plain` call, without building an observation
    #: and limits per episode (the same state: :meth:`reset` would not read them).
    plain_reset: bool = False

    def __init__(self, name: str, constants: EpisodeConstants) -> None:
        self.name = name
        self.c = constants
        self.B = len(constants.scenarios)

    @abstractmethod
    def reset(self, b: int, obs: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Start episode ``b`` (raises what the scalar strategy's ``reset`` raises)."""

    def reset_plain(self, rows: I64) -> None:
        """:meth:`reset` of the episodes ``rows`` at once (a class with :attr:`plain_reset`)."""
        raise NotImplementedError(f"{type(self).__name__} has no plain reset")

    @abstractmethod
    def act(self, t: I64, idx: I64, E: F64, P: F64) -> tuple[F64, F64 | None]:
        """Inputs ``(n, N, 2)`` of the episodes ``idx``, and per-episode seconds or None.

        ``t`` holds each episode's step index, ``E`` and ``P`` what its pursuers observe.
        With None for the times, the engine shares the call's wall time evenly among the
        episodes.
        """

    def adopt(self, b: int, strategy: PursuitStrategy) -> None:
        """Take over episode ``b`` from a scalar strategy already reset on its start.

        The environments reset their scalar strategy (:class:`encircle.envs.GameDriver`);
        the batch then steps it. Default: a memoryless strategy keeps nothing of it.
        """
        return None

    def finish(self, b: int) -> None:
        """Episode ``b`` is over: bring its state up to date (default: nothing)."""
        return None

    def info(self, b: int) -> dict[str, Any]:
        """The scalar strategy's ``info()`` for episode ``b``."""
        return {}

    def solver_failures(self, b: int) -> int:
        """The scalar strategy's ``solver_failures`` for episode ``b``."""
        return 0


class ScalarStrategies(BatchStrategy):
    """Any strategy, played per episode by its own scalar instance (exact by construction)."""

    def __init__(
        self, name: str, constants: EpisodeConstants, spec: str, options: dict[str, Any]
    ) -> None:
        super().__init__(name, constants)
        self._spec, self._options = spec, options
        self.strategies: list[PursuitStrategy | None] = [None] * self.B

    def reset(self, b: int, obs: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Build and reset episode ``b``'s strategy."""
        strat = make_strategy(self._spec, self.c.scenarios[b], **self._options)
        strat.reset(obs, limits, rng)
        self.strategies[b] = strat

    def adopt(self, b: int, strategy: PursuitStrategy) -> None:
        """Step ``strategy`` as episode ``b``'s."""
        self.strategies[b] = strategy

    def act(self, t: I64, idx: I64, E: F64, P: F64) -> tuple[F64, F64 | None]:
        """Each episode's strategy on its own observation, timed one by one."""
        n, N = P.shape[0], P.shape[1]
        out = np.empty((n, N, 2))
        times = np.empty(n)
        clock = time.perf_counter_ns
        for r, b in enumerate(idx.tolist()):
            strat = self.strategies[b]
            assert strat is not None  # reset first
            obs = observation(int(t[r]), E[r], P[r])
            t0 = clock()
            u = strat.act(obs)
            times[r] = (clock() - t0) * 1e-9
            arr = numeric_array(u, f"strategy {self.name!r} returned")
            if arr.shape != (N, 2):
                raise ValidationError(
                    f"strategy {self.name!r} returned inputs of shape {arr.shape}, need ({N}, 2)"
                )
            out[r] = arr
        return out, times

    def info(self, b: int) -> dict[str, Any]:
        """The episode's strategy's ``info()``."""
        strat = self.strategies[b]
        return strat.info() if strat is not None else {}

    def solver_failures(self, b: int) -> int:
        """The episode's strategy's ``solver_failures``."""
        strat = self.strategies[b]
        return int(strat.solver_failures) if strat is not None else 0


class _DirectCharge(BatchStrategy):
    """``direct-charge``: every pursuer full speed at the evader, no overshoot."""

    uses_rng = False
    plain_reset = True

    def reset(self, b: int, obs: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Nothing to prepare (the input sets are the batch's constants)."""

    def reset_plain(self, rows: I64) -> None:
        """Nothing to prepare."""

    def act(self, t: I64, idx: I64, E: F64, P: F64) -> tuple[F64, F64 | None]:
        """``U.toward(e - p)`` of every pursuer."""
        ur, box = self.c.u_radius[idx][:, None], self.c.box[idx][:, None]
        return _sets.toward(E[:, None, :] - P, ur, box), None


class _Voronoi(BatchStrategy):
    """``voronoi``: neighbours to their shared-edge midpoints, the others at the evader."""

    uses_rng = False
    plain_reset = True

    def __init__(
        self,
        name: str,
        constants: EpisodeConstants,
        box_half_size: float,
        *,
        warn_box: bool = True,
    ) -> None:
        super().__init__(name, constants)
        self.box_half_size = float(box_half_size)
        self.warn_box = warn_box
        self._steps = np.zeros(self.B, dtype=np.int64)
        self._clipped = np.zeros(self.B, dtype=np.int64)

    def reset(self, b: int, obs: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Clear episode ``b``'s counters (warning as the scalar reset does)."""
        if self.warn_box:  # the scalar reset's warning
            warn_box_unreached(obs.evader[None], obs.pursuers[None], self.box_half_size)
        self._steps[b] = 0
        self._clipped[b] = 0

    def reset_plain(self, rows: I64) -> None:
        """Clear the counters of the episodes ``rows`` (warning as the scalar reset does)."""
        scs = [self.c.scenarios[int(b)] for b in rows.tolist()]
        if scs and self.warn_box:  # the scalar reset's warning, once for the rows
            E = np.array([sc.evader for sc in scs], dtype=float)
            P = np.array([sc.pursuers for sc in scs], dtype=float)
            warn_box_unreached(E, P, self.box_half_size)
        self._steps[rows] = 0
        self._clipped[rows] = 0

    def adopt(self, b: int, strategy: PursuitStrategy) -> None:
        """Start episode ``b``'s counters from the scalar strategy's (zero after reset)."""
        info = strategy.info()
        self._steps[b] = int(info.get("steps", 0))
        self._clipped[b] = int(info.get("virtual_boundary_steps", 0))

    def act(self, t: I64, idx: I64, E: F64, P: F64) -> tuple[F64, F64 | None]:
        """``U.toward(target - p)`` with the targets of the batched cells."""
        b = np.full(idx.size, self.box_half_size)
        if kernels.enabled() and E.flags.c_contiguous and P.flags.c_contiguous:
            # the same values in one compiled pass (cells.voronoi_step)
            _, u, clipped = voronoi_step(E, P, b, self.c.u_radius[idx], self.c.box[idx])
            self._steps[idx] += 1
            self._clipped[idx] += clipped
            return u, None
        cells = evader_cells(E, P, b)
        self._steps[idx] += 1
        self._clipped[idx] += cells.clipped
        targets = np.where(cells.neighbours[..., None], cells.midpoints, E[:, None, :])
        ur, box = self.c.u_radius[idx][:, None], self.c.box[idx][:, None]
        return _sets.toward(targets - P, ur, box), None

    def info(self, b: int) -> dict[str, Any]:
        """As :meth:`encircle.strategies.VoronoiPartition.info`."""
        return {
            "box_half_size": self.box_half_size,
            "steps": int(self._steps[b]),
            "virtual_boundary_steps": int(self._clipped[b]),
        }


# -- egp-tmpc ----------------------------------------------------------------------------
_TUBE_ATTRS = ("_laws", "_inject_failures", "_pending", "_plan_x", "_head", "_z_only", "_disk")
_LAWS_ATTRS = ("_last", "_laws", "heads", "hits", "domain")


def _tube_protocol_ok(tube: Any) -> bool:
    """Whether ``tube`` has the internals the vectorised hit path reads and writes."""
    if not all(hasattr(tube, a) for a in _TUBE_ATTRS) or not hasattr(tube, "control_xy"):
        return False
    laws = tube._laws
    return laws is None or all(hasattr(laws, a) for a in _LAWS_ATTRS)


def _chasers_of(n: int, guardians: I64) -> I64:
    """``numpy.setdiff1d(arange(n), guardians)``: the pursuers that guard no sector, sorted."""
    taken = set(np.asarray(guardians).tolist())
    return np.array([i for i in range(n) if i not in taken], dtype=np.intp)


def _plain_team_step(strategy: EGPTubeMPC) -> bool:
    """Whether a reset EGPTubeMPC's ``act`` is the plain team step the vectorised path plays.

    That is: the tube's own input for the guardians and Direct Charge for the chasers, in
    the tubes' frame without a change of units (no guidance law in force, no online
    re-partition, the guardians of ``t = 0`` kept, ``u_e = 1``). Anything else (or an
    attribute missing) is played by the episode's own ``act``.
    """
    try:
        return bool(
            strategy.guidance_used == "none"
            and strategy.repartition_used == "none"
            and strategy.guardian_rule == "fixed"
            and float(strategy._unit) == 1.0
        )
    except AttributeError:
        return False


class _EGPTubeMPC(BatchStrategy):
    """``egp-tmpc`` / ``egp-tmpc-paper``: scalar resets, vectorised certified law hits.

    An episode whose reset strategy does not play the plain team step
    (:func:`_plain_team_step`: a guidance law in force, e.g. ``guidance="auto"`` in the
    disk norm, an online re-partition, or ``u_e != 1``) is played by its own ``act``, the
    others of the batch still on arrays.

    With compiled kernels enabled (:func:`encircle.kernels.enabled`), the guardians'
    vectorised pass (the domain and certificate tests, the head, the input and the pending
    hits) is one loop over the live tubes, :func:`encircle._kernels.egp.guardian_hits`:
    the same operations in the same order, the same bits; the misses are answered by their
    tubes as on the reference path, in the same order.
    """

    def __init__(self, name: str, constants: EpisodeConstants, options: dict[str, Any]) -> None:
        super().__init__(name, constants)
        self._options = options
        self.strategies: list[EGPTubeMPC | None] = [None] * self.B
        #: episodes played by their own ``act`` (see the class docstring)
        self._scalar = np.zeros(self.B, dtype=bool)
        # per tube (global index g): its episode, its pursuer, the tube object
        self._tubes: list[Any] = []
        self._tube_ep: list[int] = []
        self._tube_i: list[int] = []
        self._ep_tubes: list[I64] = [np.zeros(0, dtype=np.intp)] * self.B
        self._ep_chasers: list[I64] = [np.zeros(0, dtype=np.intp)] * self.B
        self._frozen = False

    def reset(self, b: int, obs: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Episode ``b``'s scalar EGPTubeMPC, reset by its own code."""
        if self._frozen:  # a slot restarted mid-run (the vector environment): rebuild
            for g in range(len(self._tubes)):
                self._sync(g)
            self._frozen = False
        self.strategies[b] = None
        scenario = self.c.scenarios[b]
        # the reset reads the name, options, scenario, observation and limits alone, and
        # draws nothing from rng: a start met before starts from a copy (batch._memo)
        key = reset_key(self.name, self._options, scenario, obs, limits)
        strat = None if key is None else RESETS.get(key)
        if strat is None:
            strat = make_strategy(self.name, scenario, **self._options)
            if not isinstance(strat, EGPTubeMPC):  # pragma: no cover - the factories return it
                raise ValidationError(f"strategy {self.name!r} did not build an EGPTubeMPC")
            strat.reset(obs, limits, rng)
            if key is not None:
                offer_reset(key, strat)
        self.strategies[b] = strat
        self._scalar[b] = not _plain_team_step(strat)
        n = obs.pursuers.shape[0]
        self._ep_chasers[b] = _chasers_of(n, strat.guardians)

    def adopt(self, b: int, strategy: PursuitStrategy) -> None:
        """Step the reset EGPTubeMPC ``strategy`` as episode ``b``'s."""
        if not isinstance(strategy, EGPTubeMPC):
            raise ValidationError(f"egp-tmpc can adopt an EGPTubeMPC only, got {strategy!r}")
        if self._frozen:
            for g in range(len(self._tubes)):
                self._sync(g)
            self._frozen = False
        self.strategies[b] = strategy
        self._scalar[b] = not _plain_team_step(strategy)
        n = self.c.scenarios[b].n_pursuers
        self._ep_chasers[b] = _chasers_of(n, strategy.guardians)

    # the stacked law data of every episode's tubes, built when a step is played
    def _freeze(self) -> None:
        self._tubes, self._tube_ep, self._tube_i = [], [], []
        for b, strat in enumerate(self.strategies):
            if strat is None or self._scalar[b]:
                self._ep_tubes[b] = np.zeros(0, dtype=np.intp)
                continue
            first = len(self._tubes)
            for tube, i in zip(strat.tubes, strat.guardians.tolist(), strict=True):
                self._tubes.append(tube)
                self._tube_ep.append(b)
                self._tube_i.append(int(i))
            self._ep_tubes[b] = np.arange(first, len(self._tubes), dtype=np.intp)
        G = len(self._tubes)
        self._T_ep = np.array(self._tube_ep, dtype=np.intp)
        self._T_i = np.array(self._tube_i, dtype=np.intp)
        self._ok = np.array([_tube_protocol_ok(t) for t in self._tubes], dtype=bool)
        self._z_only = np.array([bool(getattr(t, "_z_only", True)) for t in self._tubes])
        self._disk = np.array([bool(getattr(t, "_disk", False)) for t in self._tubes])
        self._ur = np.array([float(t.U.radius) for t in self._tubes])
        self._R = 1
        self._rows = np.zeros((G, self._R, 3))
        self._rows[:, :, 2] = -1.0
        self._heads = np.zeros((G, 4, 3))
        self._hw = np.zeros(G, dtype=np.intp)
        self._elig = np.zeros(G, dtype=bool)
        self._domain = np.zeros(G)
        self._cur = np.full(G, -1, dtype=np.intp)
        # hits not yet written back: count, state and head of the last one
        self._pend = np.zeros(G, dtype=np.int64)
        self._px0 = np.zeros(G)
        self._px1 = np.zeros(G)
        self._ph = np.zeros((G, 4))
        # the compiled hit path's list of misses (tube, state), filled at every step
        self._miss_g = np.zeros(G, dtype=np.intp)
        self._mx0 = np.zeros(G)
        self._mx1 = np.zeros(G)
        for g in range(G):
            self._refresh(g)
        chasers = [
            (b, int(i))
            for b in range(self.B)
            if self.strategies[b] is not None and not self._scalar[b]
            for i in self._ep_chasers[b].tolist()
        ]
        self._C_ep = np.array([c[0] for c in chasers], dtype=np.intp)
        self._C_i = np.array([c[1] for c in chasers], dtype=np.intp)
        self._frozen = True

    def _refresh(self, g: int) -> None:
        """Re-read tube ``g``'s current law into the stacked arrays."""
        self._elig[g] = False
        if not self._ok[g]:
            return
        tube = self._tubes[g]
        laws = tube._laws
        if laws is None or tube._inject_failures:
            return
        last = int(laws._last)
        if last < 0:
            return
        law = laws._laws[last]
        rows = law.P
        if rows is None:
            return  # the unpruned certificate: the tube's own check (a BLAS product)
        k = rows.shape[0]
        if k > self._R:
            extra = np.zeros((self._rows.shape[0], k - self._R, 3))
            extra[:, :, 2] = -1.0
            self._rows = np.concatenate([self._rows, extra], axis=1)
            self._R = k
        self._rows[g, :k] = rows
        self._rows[g, k:] = (0.0, 0.0, -1.0)  # always satisfied
        head = law.head_rows  # laws.heads[last] as an array, the same floats
        hw = head.shape[0]
        self._heads[g, :hw] = head
        self._heads[g, hw:] = 0.0
        self._hw[g] = hw
        self._domain[g] = float(laws.domain)
        self._cur[g] = last
        self._elig[g] = True

    def _sync(self, g: int) -> None:
        """Write tube ``g``'s pending hits back (what ``control_xy`` would have stored)."""
        k = int(self._pend[g])
        if k == 0:
            return
        tube = self._tubes[g]
        x0, x1 = float(self._px0[g]), float(self._px1[g])
        tube._laws.hits += k
        tube._pending = (int(self._cur[g]), x0, x1)
        tube._plan_x = (x0, x1)
        tube._head = self._ph[g, : self._hw[g]].tolist()
        self._pend[g] = 0

    def act(self, t: I64, idx: I64, E: F64, P: F64) -> tuple[F64, F64 | None]:
        """Chasers and certified guardians on arrays, the other guardians by their tube."""
        if not self._frozen:
            self._freeze()
        n, N = P.shape[0], P.shape[1]
        u = np.empty((n, N, 2))
        row = np.full(self.B, -1, dtype=np.intp)
        row[idx] = np.arange(n)
        # episodes that do not play the plain team step: their own act
        for r in np.flatnonzero(self._scalar[idx]).tolist():
            strat = self.strategies[int(idx[r])]
            assert strat is not None  # reset first
            arr = np.asarray(strat.act(observation(int(t[r]), E[r], P[r])), dtype=float)
            if arr.shape != (N, 2):
                raise ValidationError(
                    f"strategy {self.name!r} returned inputs of shape {arr.shape}, need ({N}, 2)"
                )
            u[r] = arr
        # chasers: Direct Charge (``_toward`` on floats is the same arithmetic)
        live_c = np.flatnonzero(row[self._C_ep] >= 0)
        if live_c.size:
            cr, ci = row[self._C_ep[live_c]], self._C_i[live_c]
            eb = self._C_ep[live_c]
            u[cr, ci] = _sets.toward(E[cr] - P[cr, ci], self.c.u_radius[eb], self.c.box[eb])
        # guardians
        if kernels.enabled():
            self._guardians_compiled(row, E, P, u)
            return u, None
        live = np.flatnonzero(row[self._T_ep] >= 0)
        if live.size == 0:
            return u, None
        gr, gi = row[self._T_ep[live]], self._T_i[live]
        x0 = P[gr, gi, 0] - E[gr, 0]
        x1 = P[gr, gi, 1] - E[gr, 1]
        dom = self._domain[live]
        ok = self._elig[live] & (-dom <= x0) & (x0 <= dom) & (-dom <= x1) & (x1 <= dom)
        R = self._rows[live]
        cert = (R[:, :, 0] * x0[:, None] + R[:, :, 1] * x1[:, None]) + R[:, :, 2] <= 0.0
        hit = ok & np.all(cert, axis=1)
        h_idx = np.flatnonzero(hit)
        if h_idx.size:
            g = live[h_idx]
            hx0, hx1 = x0[h_idx], x1[h_idx]
            Hd = self._heads[g]
            head = (Hd[:, :, 0] * hx0[:, None] + Hd[:, :, 1] * hx1[:, None]) + Hd[:, :, 2]
            zo = self._z_only[g]
            u0 = np.where(zo, (0.0 + head[:, 0]) - hx0, (head[:, 2] + head[:, 0]) - hx0)
            u1 = np.where(zo, (0.0 + head[:, 1]) - hx1, (head[:, 3] + head[:, 1]) - hx1)
            r = self._ur[g]
            n2 = u0 * u0 + u1 * u1
            big = self._disk[g] & (n2 > r * r)
            f = r / np.sqrt(np.where(big, n2, 1.0))
            u0 = np.where(big, u0 * f, u0)
            u1 = np.where(big, u1 * f, u1)
            box = ~self._disk[g]
            u0 = np.where(box & (u0 > r), r, np.where(box & (u0 < -r), -r, u0))
            u1 = np.where(box & (u1 > r), r, np.where(box & (u1 < -r), -r, u1))
            u[gr[h_idx], gi[h_idx], 0] = u0
            u[gr[h_idx], gi[h_idx], 1] = u1
            self._pend[g] += 1
            self._px0[g] = hx0
            self._px1[g] = hx1
            self._ph[g] = head
        for k in np.flatnonzero(~hit).tolist():
            u[gr[k], gi[k]] = self._miss(int(live[k]), float(x0[k]), float(x1[k]))
        return u, None

    def _miss(self, g: int, x0: float, x1: float) -> tuple[float, float]:
        """Tube ``g``'s input at a state no cached law certifies: its own ``control_xy``.

        Its pending hits are written back first, and its new current law read after.
        """
        self._sync(g)
        u0, u1, _, _ = self._tubes[g].control_xy(x0, x1)
        self._refresh(g)
        return u0, u1

    def _guardians_compiled(self, row: I64, E: F64, P: F64, u: F64) -> None:
        """The guardians' part of :meth:`act`, the hit path compiled (``_kernels.egp``).

        The kernel answers every live tube whose current law certifies its state, with the
        operations of the vectorised path above in their order (the same bits), writes
        those inputs into ``u`` and the pending hits into the arrays; the misses, in
        ascending tube order as above, are answered by the tube's own ``control_xy``.
        """
        if self._T_ep.size == 0:
            return
        m = kernels.load("egp").guardian_hits(
            row,
            self._T_ep,
            self._T_i,
            np.ascontiguousarray(E, dtype=np.float64),
            np.ascontiguousarray(P, dtype=np.float64),
            self._elig,
            self._domain,
            self._rows,
            self._heads,
            self._z_only,
            self._disk,
            self._ur,
            u,
            self._pend,
            self._px0,
            self._px1,
            self._ph,
            self._miss_g,
            self._mx0,
            self._mx1,
        )
        if m == 0:
            return
        T_ep, T_i = self._T_ep, self._T_i
        for gk, x0, x1 in zip(
            self._miss_g[:m].tolist(), self._mx0[:m].tolist(), self._mx1[:m].tolist(), strict=True
        ):
            u[int(row[T_ep[gk]]), int(T_i[gk])] = self._miss(gk, x0, x1)

    def finish(self, b: int) -> None:
        """Write episode ``b``'s pending hits back to its tubes."""
        if self._frozen:
            for g in self._ep_tubes[b].tolist():
                self._sync(g)

    def info(self, b: int) -> dict[str, Any]:
        """The episode's EGPTubeMPC ``info()``."""
        strat = self.strategies[b]
        return strat.info() if strat is not None else {}

    def solver_failures(self, b: int) -> int:
        """The episode's EGPTubeMPC ``solver_failures``."""
        strat = self.strategies[b]
        return int(strat.solver_failures) if strat is not None else 0


#: The registered strategies played by a vectorised class (all others run per episode).
VECTORISED_STRATEGIES: tuple[str, ...] = ("egp-tmpc", "egp-tmpc-paper", "voronoi", "direct-charge")


def make_batch_strategy(
    spec: str, constants: EpisodeConstants, options: dict[str, Any] | None = None
) -> BatchStrategy:
    """The batched player of the registered strategy ``spec`` with ``options``.

    The options are validated by building the scalar strategy for the first scenario.

    Raises
    ------
    RegistryError
        ``spec`` is not a registered strategy name (the message lists them).
    ValidationError, TypeError
        Bad options, as the scalar strategy's factory raises them.
    """
    opts = dict(options or {})
    if not isinstance(spec, str):
        raise ValidationError(f"strategy must be a registered strategy name, got {spec!r}")
    proto = make_strategy(spec, constants.scenarios[0], **opts)
    name = proto.name
    exact = type(proto)
    if (
        spec in ("egp-tmpc", "egp-tmpc-paper")
        and exact is EGPTubeMPC
        and name == spec
        and isinstance(proto, EGPTubeMPC)
    ):
        return _EGPTubeMPC(name, constants, opts)
    if isinstance(proto, VoronoiPartition) and exact is VoronoiPartition and name == spec:
        return _Voronoi(name, constants, proto.box_half_size, warn_box=proto.warn_box)
    if spec == "direct-charge" and exact is DirectCharge and name == spec:
        return _DirectCharge(name, constants)
    return ScalarStrategies(name, constants, spec, opts)
