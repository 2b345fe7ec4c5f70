"""Evaders beyond the core four: Voronoi-based, potential-field, max-min, zigzag, look-ahead.

The paper does not say which evader its simulations use (its guarantee holds for every
input in ``W``). These policies widen the set the library tests that guarantee against;
each docstring names its source, or says that it has none and why it is here.

Conventions (as in :mod:`encircle.evaders.basic`)
-------------------------------------------------
* Every policy returns a fresh float array of shape ``(2,)`` inside ``W``. "Full speed" is
  the boundary of ``W`` along the chosen direction (:meth:`~encircle.sets.InputSet.full_speed`);
  "toward a point" is :meth:`~encircle.sets.InputSet.toward`: full speed along the straight
  line, but no overshoot when the point is closer than one step.
* Every policy is deterministic given the generator handed to ``reset``; only
  :class:`LookAhead` draws from it (one integer at ``reset``, for its model's generator, and
  one float per step when it samples headings, whatever the positions).
* Degenerate positions never raise: a pursuer exactly at the evader's position has no
  direction and is ignored where a direction is needed; with nothing left to react to, the
  policy stands still.
* The Voronoi evaders bound their cell with the same virtual box as the ``"voronoi"``
  strategy (:mod:`encircle.voronoi_cells`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from encircle._validate import as_int, as_nonnegative, as_positive
from encircle.errors import EncircleError, ValidationError
from encircle.evaders.base import Evader
from encircle.geometry import TWO_PI, angles
from encircle.observation import Observation, checked_observation
from encircle.scenario import Limits, Scenario, check_reset
from encircle.sets import InputSet
from encircle.strategies import STRATEGIES, PursuitStrategy, make_strategy
from encircle.strategies.direct_charge import direct_charge_inputs
from encircle.voronoi_cells import DEFAULT_BOX_HALF_SIZE, evader_cell

__all__ = [
    "VoronoiCentroid",
    "VoronoiVertex",
    "Repulsion",
    "MaxMin",
    "Zigzag",
    "LookAhead",
    "MODEL_RESETS",
    "MAX_HEADINGS",
]

#: When the model of :class:`LookAhead` is reset: every step, or once per game.
MODEL_RESETS: tuple[str, ...] = ("step", "once")

#: A repulsion sum shorter than this fraction of the total weight is "no direction": the
#: pushes cancel (an equilibrium of the field), and a rounding-level residue must not pick a
#: heading. Any genuine imbalance of the unit pushes is many orders of magnitude above it.
_CANCEL_RTOL = 1e-12

#: As in :mod:`encircle.evaders.basic`: unit-heading components below this are exactly 0.
_HEADING_SNAP = 1e-15


def _unit(angle: float) -> NDArray[np.float64]:
    d = np.array([math.cos(angle), math.sin(angle)])
    d[np.abs(d) < _HEADING_SNAP] = 0.0
    return d


def _units(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    d = np.column_stack([np.cos(angle), np.sin(angle)])
    d[np.abs(d) < _HEADING_SNAP] = 0.0
    return d


def _offsets(observation: Observation) -> NDArray[np.float64]:
    """Pursuer offsets ``p^i - e`` that have a direction (exactly coincident ones dropped)."""
    d = np.asarray(observation.pursuers, dtype=float) - np.asarray(observation.evader, dtype=float)
    kept: NDArray[np.float64] = d[np.any(d != 0.0, axis=1)]
    return kept


def _widest_gap_heading(offsets: NDArray[np.float64]) -> float | None:
    """Bisector of the widest angular gap between the directions (the ``widest-gap`` rule)."""
    if offsets.shape[0] == 0:
        return None
    a = np.sort(angles(offsets))
    gaps = np.diff(np.concatenate([a, [a[0] + TWO_PI]]))
    k = int(np.argmax(gaps))
    return float(a[k] + 0.5 * gaps[k])


class VoronoiCentroid(Evader):
    """Toward the centroid of its own Voronoi cell (the evader of Zhou et al. 2016).

    Source: Z. Zhou, W. Zhang, J. Ding, H. Huang, D. M. Stipanovic and C. J. Tomlin,
    "Cooperative pursuit with Voronoi partitions", Automatica 72 (2016), the reference the
    paper gives for its Voronoi baseline. Moving toward the cell's centroid keeps the evader
    central in the region it reaches before any pursuer, the counterpart of the pursuers'
    area-minimising move.

    Parameters
    ----------
    box_half_size : float
        Half-side of the virtual box bounding the cell (see :mod:`encircle.voronoi_cells`);
        when the cell is unbounded the centroid lies toward the open side, away from the
        pursuers.

    Notes
    -----
    The input is ``toward(centroid - e)``: full speed unless the centroid is within one step.
    The box is centred on the evader, so where it is the whole cell (every bisector outside
    it, or every pursuer on the evader) the centroid is ``e`` and the evader stands still:
    choose a box larger than the distance to the nearest bisector.
    """

    name = "voronoi-centroid"

    def __init__(self, box_half_size: float = DEFAULT_BOX_HALF_SIZE) -> None:
        super().__init__()
        self.box_half_size = as_positive(box_half_size, "box_half_size")

    def __call__(self, observation: Observation) -> NDArray[np.float64]:
        """Return the move toward the cell's centroid."""
        W: InputSet = self._speed_set(observation)
        cell = evader_cell(observation.evader, observation.pursuers, self.box_half_size)
        u: NDArray[np.float64] = W.toward(cell.centroid - observation.evader)
        return u

    def __repr__(self) -> str:
        return f"VoronoiCentroid(box_half_size={self.box_half_size!r})"


class VoronoiVertex(Evader):
    """Toward the vertex of its Voronoi cell farthest from itself.

    Source: none published that we rely on; a variant of :class:`VoronoiCentroid`. The cell
    is the set of points closer to the evader than to any pursuer (its dominance region when
    speeds are equal); the farthest vertex is the point of that region farthest from the
    evader, a point equidistant from two pursuers (the gap between them) or, for an unbounded
    cell, a corner of the virtual box on the open side. Unlike the centroid it jumps when the
    farthest vertex changes, so it also exercises the pursuers against abrupt heading
    changes.

    Parameters
    ----------
    box_half_size : float
        Half-side of the virtual box bounding the cell; an unbounded cell's farthest
        vertices are box corners.

    Notes
    -----
    Distances are Euclidean; ties go to the first vertex in the cell's counter-clockwise
    order starting from the smallest angle (:class:`~encircle.voronoi_cells.EvaderCell`).
    """

    name = "voronoi-vertex"

    def __init__(self, box_half_size: float = DEFAULT_BOX_HALF_SIZE) -> None:
        super().__init__()
        self.box_half_size = as_positive(box_half_size, "box_half_size")

    def __call__(self, observation: Observation) -> NDArray[np.float64]:
        """Return the move toward the farthest vertex of the cell."""
        W: InputSet = self._speed_set(observation)
        cell = evader_cell(observation.evader, observation.pursuers, self.box_half_size)
        u: NDArray[np.float64] = W.toward(cell.farthest_vertex() - observation.evader)
        return u

    def __repr__(self) -> str:
        return f"VoronoiVertex(box_half_size={self.box_half_size!r})"


class Repulsion(Evader):
    """Full speed along the inverse-distance weighted sum of pushes away from the pursuers.

    The heading is ``sum_i w_i (e - p^i) / ||e - p^i||`` with ``w_i = ||e - p^i||^-power``:
    every pursuer pushes, nearer ones harder. Source: the repulsive potential of artificial
    potential fields (O. Khatib, "Real-time obstacle avoidance for manipulators and mobile
    robots", IJRR 5(1), 1986), used here with the pursuers as the obstacles; the weighting
    law is our choice. Unlike :class:`~encircle.evaders.basic.FleeNearest` it reacts to the
    whole team, so it tends toward the region away from all pursuers.

    Parameters
    ----------
    power : float
        Exponent (>= 0) of the inverse-distance weight; ``1`` (default) weights each unit
        push by ``1 / distance``; ``0`` adds the unit pushes unweighted.

    Notes
    -----
    Weights are computed relative to the nearest pursuer (``(d_min / d_i)^power``, in
    ``(0, 1]``), so tiny distances cannot overflow. Pursuers exactly on the evader are
    ignored. If the pushes cancel (sum shorter than ``1e-12`` of the total weight, e.g. the
    centre of a symmetric configuration), the evader stands still: that is the field's
    equilibrium, and a rounding-level residue must not choose a direction.
    """

    name = "repulsion"

    def __init__(self, power: float = 1.0) -> None:
        super().__init__()
        self.power = as_nonnegative(power, "power")

    def __call__(self, observation: Observation) -> NDArray[np.float64]:
        """Return full speed along the weighted repulsion."""
        W: InputSet = self._speed_set(observation)
        d = _offsets(observation)
        if d.shape[0] == 0:
            return np.zeros(2)
        # unit directions without overflow: normalise by the largest coordinate first
        m = np.max(np.abs(d), axis=1)
        dn = d / m[:, None]
        dist_n = np.hypot(dn[:, 0], dn[:, 1])
        unit = dn / dist_n[:, None]
        dist = m * dist_n
        w = (float(dist.min()) / dist) ** self.power
        push = -(w[:, None] * unit).sum(axis=0)
        if math.hypot(float(push[0]), float(push[1])) <= _CANCEL_RTOL * float(w.sum()):
            return np.zeros(2)
        u: NDArray[np.float64] = W.full_speed(push)
        return u

    def __repr__(self) -> str:
        return f"Repulsion(power={self.power!r})"


#: Most headings ``max-min`` samples: each step compares every candidate with every
#: pursuer (a ``(4 + headings, N, 2)`` array, some 5 MB at 5 pursuers), so a count in
#: the millions would exhaust memory rather than refine the search.
MAX_HEADINGS = 65_536


def _candidates(W: InputSet, headings: int, offset: float = 0.0) -> NDArray[np.float64]:
    """The extreme points of ``W`` followed by ``headings`` evenly spaced full-speed moves.

    The extreme points are the box's 4 corners, or the disk's 4 axis points; heading ``k``
    is at angle ``2*pi*(k + offset)/headings``.
    """
    ext = W.extreme_points(4)
    ext[np.abs(ext) < _HEADING_SNAP * W.radius] = 0.0  # the disk's axis points, exactly
    if headings == 0:
        return ext
    ang = TWO_PI * (np.arange(headings) + offset) / headings
    return np.vstack([ext, W.full_speed(_units(ang))])


class MaxMin(Evader):
    """One-step max-min: the move maximising the distance to the nearest charging pursuer.

    Each step, over the candidate moves (the extreme points of ``W`` and ``headings``
    evenly spaced full-speed headings), pick the one that maximises
    ``min_i ||e + u - p^i(t+1)||``, assuming the pursuers charge: ``p^i(t+1) = p^i +
    toward_U(e - p^i)`` (Direct Charge, which sees ``e(t)`` as in the simultaneous-move game).
    Source: the one-step security (max-min) strategy of dynamic games (T. Basar and G. J.
    Olsder, *Dynamic Noncooperative Game Theory*, SIAM 1998, cited by the paper), with the
    pursuers' reply fixed to Direct Charge so the inner minimum is over pursuers only.

    Parameters
    ----------
    headings : int
        Number of sampled headings, at angles ``2*pi*k/headings`` (default 16; 1 to
        :data:`MAX_HEADINGS`).

    Notes
    -----
    Candidates are tried in order (the 4 extreme points first, then the headings by angle)
    and ties go to the first. The extreme points of the disk are its 4 axis points (every
    boundary point is extreme; the headings sample the rest).
    """

    name = "max-min"

    def __init__(self, headings: int = 16) -> None:
        super().__init__()
        self.headings = as_int(headings, "headings", minimum=1, maximum=MAX_HEADINGS)
        self._cand: NDArray[np.float64] | None = None

    def reset(self, observation: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Store the limits and precompute the candidate moves."""
        super().reset(observation, limits, rng)
        self._cand = _candidates(limits.evader, self.headings)

    def __call__(self, observation: Observation) -> NDArray[np.float64]:
        """Return the max-min candidate."""
        self._speed_set(observation)
        assert self.limits is not None and self._cand is not None  # checked by _speed_set
        e, P = observation.evader, observation.pursuers
        nxt = P + direct_charge_inputs(P, e, self.limits.pursuer)
        pos = e + self._cand  # (C, 2)
        gap = pos[:, None, :] - nxt[None, :, :]
        nearest = np.hypot(gap[..., 0], gap[..., 1]).min(axis=1)
        u: NDArray[np.float64] = self._cand[int(np.argmax(nearest))].copy()
        return u

    def __repr__(self) -> str:
        return f"MaxMin(headings={self.headings!r})"


class Zigzag(Evader):
    """Weave around an escape direction: ``heading = escape +/- amplitude``, square wave.

    The escape direction is recomputed every step as the bisector of the widest angular gap
    between the pursuers (the :class:`~encircle.evaders.basic.WidestGap` rule); the offset
    is ``+amplitude`` while ``t mod period < period / 2`` and ``-amplitude`` otherwise, with
    ``t`` the observation's step index. Source: the weaving (zigzag) manoeuvre of classical
    evasion, no single reference; it is here because it makes the disturbance of the tube
    MPC (``w = -u_e``) switch between two directions, unlike a steady evader.

    Parameters
    ----------
    period : int
        Steps per full zigzag (>= 2; default 10: 5 steps to each side).
    amplitude : float
        Offset from the escape direction in radians, in ``[0, pi]`` (default ``pi/4``).
    """

    name = "zigzag"

    def __init__(self, period: int = 10, amplitude: float = math.pi / 4) -> None:
        super().__init__()
        self.period = as_int(period, "period", minimum=2)
        amp = as_nonnegative(amplitude, "amplitude")
        if amp > math.pi:
            raise ValidationError(f"amplitude must be in [0, pi], got {amplitude!r}")
        self.amplitude = amp

    def __call__(self, observation: Observation) -> NDArray[np.float64]:
        """Return full speed along this step's zigzag heading."""
        W: InputSet = self._speed_set(observation)
        escape = _widest_gap_heading(_offsets(observation))
        if escape is None:
            return np.zeros(2)
        sign = 1.0 if (observation.t % self.period) < self.period / 2 else -1.0
        u: NDArray[np.float64] = W.full_speed(_unit(escape + sign * self.amplitude))
        return u

    def __repr__(self) -> str:
        return f"Zigzag(period={self.period!r}, amplitude={self.amplitude!r})"


#: Largest number of (pursuer pair, state) values :func:`_hull_margins` holds at once (about
#: 32 MB per array): its pairs are taken in blocks beyond it.
PAIR_BLOCK = 1 << 22

#: Largest work of one :class:`LookAhead` step, ``N (N - 1) / 2 * N * states`` products
#: (every pair's normal against every pursuer, in every rolled-out state): about 10 to 30 s
#: of CPU. With the default search (1,152 states) that is up to 259 pursuers.
LOOKAHEAD_MAX_WORK = 1e10


def _hull_margins(P: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`~encircle.geometry.hull_margin` for many states at once.

    Parameters
    ----------
    P : ndarray, shape (S, N, 2)
        Pursuer positions of ``S`` states.
    q : ndarray, shape (S, 2)
        Evader positions.

    Returns
    -------
    ndarray, shape (S,)
        Signed distance to the hull boundary (positive inside, negative outside).

    Notes
    -----
    For a compact convex set ``K`` with support function ``h``, the signed distance of
    ``q`` to its boundary is ``min over unit n of h(n) - n.q`` (inside: the thinnest
    supporting slab; outside: minus the distance, by the separating hyperplane theorem).
    Every unit ``n`` gives an upper bound, and the minimiser is either a normal of a hull
    edge (inside, or outside nearest to an edge) or the direction from the nearest vertex
    to ``q``. So the minimum over the normals of all pursuer pairs (both orientations) and
    the directions from every pursuer to ``q`` is exact, with no hull construction and no
    special case for coincident or collinear pursuers (a segment or a point has margin
    ``<= 0`` this way too). Zero-length normals are skipped; if none is left (``q`` on
    every pursuer) the margin is 0.
    """
    N = P.shape[1]
    # layout (pursuer or pair, state): reductions run over the first axis, vectorised along
    # the contiguous state axis (a reduction along a short last axis is much slower)
    X = np.ascontiguousarray(P[:, :, 0].T)  # (N, S)
    Y = np.ascontiguousarray(P[:, :, 1].T)
    qx, qy = q[:, 0], q[:, 1]

    def extremes(
        nx: NDArray[np.float64], ny: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Max and min over the pursuers of ``n . p^k`` for rows of normals ``(R, S)``."""
        hi = nx * X[0] + ny * Y[0]
        lo = hi.copy()
        for k in range(1, N):
            d = nx * X[k] + ny * Y[k]
            np.maximum(hi, d, out=hi)
            np.minimum(lo, d, out=lo)
        return hi, lo

    # directions from each pursuer to the evader (the nearest point may be a vertex)
    gx, gy = qx - X, qy - Y  # (N, S)
    dist = np.sqrt(gx * gx + gy * gy)  # hypot is several times slower here
    ok = dist > 0.0
    safe = np.where(ok, dist, 1.0)
    ux, uy = gx / safe, gy / safe
    hi, _ = extremes(ux, uy)
    best = np.where(ok, hi - (ux * qx + uy * qy), np.inf).min(axis=0)
    if N > 1:  # normals of every pair of pursuers, both orientations
        first_all, second_all = np.triu_indices(N, 1)
        # in blocks of pairs, so that the (pairs, states) arrays stay within PAIR_BLOCK
        # values (a minimum is exact in any grouping: the same result as one block)
        step = max(1, PAIR_BLOCK // max(1, X.shape[1]))
        for lo_k in range(0, first_all.size, step):
            first, second = first_all[lo_k : lo_k + step], second_all[lo_k : lo_k + step]
            ex, ey = X[second] - X[first], Y[second] - Y[first]  # (M, S)
            length = np.sqrt(ex * ex + ey * ey)
            ok = length > 0.0
            safe = np.where(ok, length, 1.0)
            nx, ny = -ey / safe, ex / safe
            hi, lo = extremes(nx, ny)
            nq = nx * qx + ny * qy
            best = np.minimum(best, np.where(ok, hi - nq, np.inf).min(axis=0))
            best = np.minimum(best, np.where(ok, nq - lo, np.inf).min(axis=0))
    out: NDArray[np.float64] = np.where(np.isfinite(best), best, 0.0)
    return out


class LookAhead(Evader):
    """Adversarial look-ahead: search short move sequences against a model of the pursuers.

    Each step the evader enumerates candidate moves ``C``: the extreme points of ``W`` (the
    box's corners, or the disk's 4 axis points) and ``headings`` full-speed headings evenly
    spaced at a random rotation (one uniform draw per step from the generator given to
    ``reset``, so a seed fixes the whole game). It tries every sequence of ``depth`` moves
    from ``C`` (``|C|^depth`` sequences), each continued by repeating its last move up to
    ``horizon`` steps, and rolls the game forward against a **model** of the pursuers. A
    sequence is scored by

    1. the minimum hull margin (:func:`~encircle.geometry.hull_margin`) it reaches over
       steps ``1..horizon``, counted up to the step of a predicted capture (primary: lower
       is better, negative is an escape);
    2. whether it is captured (secondary: uncaptured first), then by how late;

    ties go to the first sequence in enumeration order. The first move of the best sequence
    is played. Source: none; a receding-horizon (rollout) search written for this library as
    the strongest evader it ships, aimed at the encirclement, which is what the paper's
    guarantee is about.

    Parameters
    ----------
    model : str
        Registered strategy name used as the pursuers' model (default ``"direct-charge"``).
        It is built from a :class:`~encircle.scenario.Scenario` made of the observation
        and the limits (default tube settings), and reset on the current observation
        (see ``model_reset``).
    depth : int
        Branching depth ``d`` (>= 1; default 2).
    horizon : int
        Rollout length in steps (>= ``depth``; default 8).
    headings : int
        Sampled headings besides the 4 extreme points (>= 0; default 8, so ``|C| = 12``).
    model_reset : {"step", "once"}
        ``"step"`` (default): the model is reset on the current observation every step, as
        if the pursuers' strategy started now (for ``"egp-tmpc"`` that recomputes the EGP).
        ``"once"``: it is reset at the start of the game only, which models a strategy that,
        like Algorithm 2, fixes its structure at ``t = 0``; it is cheaper.

    Notes
    -----
    *The model is used as a state-feedback law.* Within a step the same model object is
    queried at every predicted state of every sequence (never copied: a strategy holding a
    solver workspace cannot be). That is exact for memoryless strategies (``direct-charge``,
    ``voronoi``), and for ``egp-tmpc`` while its tube QPs are feasible (they are solved
    afresh at each state, with a unique optimum); only warm starts and the fallback plan
    carry over between queries. The model's inputs are projected onto ``U``, as the
    simulator does. With ``"direct-charge"`` no model object is built: the rollouts of all
    sequences are computed at once with the (vectorised) Direct Charge law, bit for bit the
    same as querying a :class:`~encircle.strategies.DirectCharge`. Any other model costs
    ``sum_{k<depth} |C|^k + |C|^depth * (horizon - depth)`` calls of its ``act`` per step
    (877 with the defaults), plus one ``reset`` with ``"step"``: choose ``depth`` and
    ``horizon`` accordingly. If the model cannot start
    (e.g. ``egp-tmpc`` once the evader is outside the hull: no EGP exists), Direct Charge is
    used for that step (or, with ``"once"``, for the game) and counted in
    :attr:`model_fallbacks`.

    *Cost in the team size.* Each rolled-out state's hull margin tests the normal of every
    pair of pursuers against every pursuer: ``N (N - 1) / 2 * N`` products a state, in
    blocks of bounded memory (:data:`PAIR_BLOCK`). A search whose step would cost more than
    :data:`LOOKAHEAD_MAX_WORK` products is refused at :meth:`reset` with the numbers (with
    the defaults, from 260 pursuers on).
    """

    name = "lookahead"

    def __init__(
        self,
        model: str = "direct-charge",
        depth: int = 2,
        horizon: int = 8,
        headings: int = 8,
        model_reset: str = "step",
    ) -> None:
        super().__init__()
        if not isinstance(model, str):
            raise ValidationError(f"model must be a registered strategy name, got {model!r}")
        STRATEGIES.get(model)  # RegistryError listing the names
        self.model = model
        self.depth = as_int(depth, "depth", minimum=1)
        self.horizon = as_int(horizon, "horizon", minimum=1)
        if self.horizon < self.depth:
            raise ValidationError(f"horizon must be >= depth ({self.depth}), got {horizon!r}")
        self.headings = as_int(headings, "headings", minimum=0)
        if not isinstance(model_reset, str) or model_reset not in MODEL_RESETS:
            raise ValidationError(f"model_reset must be one of {MODEL_RESETS}, got {model_reset!r}")
        self.model_reset = model_reset
        #: Number of model resets so far this game (failed ones included).
        self.model_resets = 0
        #: Steps on which the model could not start and Direct Charge was used instead.
        self.model_fallbacks = 0
        self._strategy: PursuitStrategy | None = None
        self._started = False
        self._model_rng = np.random.default_rng(0)

    # -- model ----------------------------------------------------------------------------
    def _model_scenario(self, observation: Observation, limits: Limits) -> Scenario:
        return Scenario(
            pursuers=observation.pursuers,
            evader=observation.evader,
            pursuer_speed=limits.pursuer.radius,
            evader_speed=limits.evader.radius,
            capture_radius=limits.capture_radius,
            norm=limits.norm,
            name="lookahead-model",
        )

    def _start_model(self, observation: Observation) -> bool:
        """Build (once) and reset the model on ``observation``; False if it cannot start."""
        assert self.limits is not None
        try:
            if self._strategy is None:
                # the registered factories read only the tube settings of the scenario, so
                # one object is built and re-reset rather than rebuilt every step
                scenario = self._model_scenario(observation, self.limits)
                self._strategy = make_strategy(self.model, scenario)
            self.model_resets += 1
            self._strategy.reset(observation, self.limits, self._model_rng)
        except EncircleError:
            return False
        return True

    def reset(self, observation: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Store the limits and generator; with ``model_reset="once"`` start the model.

        Raises
        ------
        ValidationError
            The search would cost more than :data:`LOOKAHEAD_MAX_WORK` products a step at
            this team size (the message gives the numbers); limits or an observation it
            cannot act on (:meth:`Evader.reset`).
        """
        check_reset(observation, limits, self.name)
        n = int(observation.pursuers.shape[0])
        B = 4 + self.headings
        states = B**self.depth * self.horizon
        work = n * (n - 1) / 2 * n * states
        if work > LOOKAHEAD_MAX_WORK:
            raise ValidationError(
                f"lookahead with {n} pursuers would test every pair of pursuers against every "
                f"pursuer in each of its {states} rolled-out states: {work:.3g} products a step "
                f"(at most {LOOKAHEAD_MAX_WORK:.0e}, some 10 to 30 s); use fewer pursuers, a "
                "smaller depth, horizon or headings, or another evader"
            )
        super().reset(observation, limits, rng)
        self.model_resets = 0
        self.model_fallbacks = 0
        self._strategy = None
        self._model_rng = np.random.default_rng(int(rng.integers(2**63 - 1)))
        self._started = False
        if not self._vectorised() and self.model_reset == "once":
            self._started = self._start_model(observation)

    def _vectorised(self) -> bool:
        """Whether the rollouts use the vectorised Direct Charge law (no model object)."""
        return self.model == "direct-charge"

    # -- search ---------------------------------------------------------------------------
    def _moves(self, C: NDArray[np.float64]) -> NDArray[np.intp]:
        """Candidate index of every sequence at every step, shape ``(|C|^depth, horizon)``."""
        B, d = C.shape[0], self.depth
        leaves = np.arange(B**d)
        digits = np.empty((B**d, self.horizon), dtype=np.intp)
        for k in range(d):
            digits[:, k] = (leaves // B ** (d - 1 - k)) % B
        digits[:, d:] = digits[:, d - 1 : d]
        return digits

    def _rollout_direct(
        self, observation: Observation, C: NDArray[np.float64], idx: NDArray[np.intp]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """States of all sequences against Direct Charge, vectorised."""
        assert self.limits is not None
        U = self.limits.pursuer
        L, H = idx.shape
        e = np.broadcast_to(observation.evader, (L, 2)).copy()
        P = np.broadcast_to(observation.pursuers, (L, *observation.pursuers.shape)).copy()
        Es = np.empty((L, H, 2))
        Ps = np.empty((L, H, *observation.pursuers.shape))
        for k in range(H):
            up = U.project(direct_charge_inputs(P, e[:, None, :], U))  # as the simulator
            e = e + C[idx[:, k]]
            P = P + up
            Es[:, k], Ps[:, k] = e, P
        return Es, Ps

    def _rollout_model(
        self, observation: Observation, C: NDArray[np.float64], idx: NDArray[np.intp]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """States of all sequences against the model, sharing the common prefixes."""
        assert self.limits is not None and self._strategy is not None
        model, U = self._strategy, self.limits.pursuer
        L, H = idx.shape
        B, d = C.shape[0], self.depth
        Es = np.empty((L, H, 2))
        Ps = np.empty((L, H, *observation.pursuers.shape))

        def act(t: int, e: NDArray[np.float64], P: NDArray[np.float64]) -> NDArray[np.float64]:
            for a in (e, P):
                a.setflags(write=False)
            u = np.asarray(model.act(checked_observation(t, e, P)), dtype=float)
            out: NDArray[np.float64] = U.project(u)
            return out

        def expand(k: int, first: int, e: NDArray[np.float64], P: NDArray[np.float64]) -> None:
            # state e, P after k steps, shared by the leaves first .. first + B**(d-k) - 1
            up = act(observation.t + k, e, P)
            if k < d:
                block = B ** (d - 1 - k)
                for j in range(B):
                    e2, P2 = e + C[j], P + up
                    lo = first + j * block
                    Es[lo : lo + block, k], Ps[lo : lo + block, k] = e2, P2
                    if k + 1 < H:
                        expand(k + 1, lo, e2, P2)
                return
            # past the branching depth: one leaf, repeating its last move
            e2, P2 = e + C[idx[first, k]], P + up
            Es[first, k], Ps[first, k] = e2, P2
            if k + 1 < H:
                expand(k + 1, first, e2, P2)

        expand(0, 0, observation.evader.copy(), observation.pursuers.copy())
        return Es, Ps

    def __call__(self, observation: Observation) -> NDArray[np.float64]:
        """Return the first move of the best-scoring sequence."""
        W: InputSet = self._speed_set(observation)
        assert self.limits is not None
        offset = float(self.rng.random()) if self.headings else 0.0
        C = _candidates(W, self.headings, offset)
        idx = self._moves(C)
        use_model = not self._vectorised()
        if use_model and self.model_reset == "step":
            self._started = self._start_model(observation)
        if use_model and not self._started:
            self.model_fallbacks += 1
            use_model = False
        if use_model:
            Es, Ps = self._rollout_model(observation, C, idx)
        else:
            Es, Ps = self._rollout_direct(observation, C, idx)
        L, H = idx.shape
        N = observation.pursuers.shape[0]
        margins = _hull_margins(Ps.reshape(L * H, N, 2), Es.reshape(L * H, 2)).reshape(L, H)
        r2 = self.limits.capture_radius**2
        caught = np.zeros((L, H), dtype=bool)
        for i in range(N):  # capture: some ||p^i - e|| <= r_c
            gx, gy = Ps[:, :, i, 0] - Es[:, :, 0], Ps[:, :, i, 1] - Es[:, :, 1]
            caught |= gx * gx + gy * gy <= r2
        captured = caught.any(axis=1)
        first = np.where(captured, np.argmax(caught, axis=1), H)
        counted = np.arange(H)[None, :] <= first[:, None]
        worst = np.where(counted, margins, np.inf).min(axis=1)
        # np.lexsort: last key first, stable, so ties keep the enumeration order
        best = int(np.lexsort((-first, captured, worst))[0])
        u: NDArray[np.float64] = C[idx[best, 0]].copy()
        return u

    def info(self) -> dict[str, Any]:
        """Counters of the model (resets, fallbacks to Direct Charge)."""
        return {"model_resets": self.model_resets, "model_fallbacks": self.model_fallbacks}

    def __repr__(self) -> str:
        return (
            f"LookAhead(model={self.model!r}, depth={self.depth!r}, horizon={self.horizon!r}, "
            f"headings={self.headings!r}, model_reset={self.model_reset!r})"
        )
