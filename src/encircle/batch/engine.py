"""The batched game engine: many episodes in lock-step, equal to :func:`encircle.simulate`.

``simulate_batch(scenarios, strategy, evader, seeds)`` plays ``B`` independent episodes of
the same number of pursuers, strategy and evader kind (starts, seeds, speeds, norms,
capture radii, noise bounds and step limits may all differ) as arrays of shape
``(B, N, 2)``, one step of all running episodes at a time; an episode that ends (capture
or its step limit) drops out. Each episode is the one :func:`encircle.simulate` plays
with the same scenario, names and seed: the same capture step and outcome and the same
positions and inputs, bit for bit (the tests check every built-in strategy against every
built-in evader). What makes that hold:

* the same generators: ``numpy.random.SeedSequence(seed).spawn(3)`` gives the strategy's,
  the evader's and the noise's streams, as in ``simulate`` (each child built directly,
  and only the streams something draws from: a batched policy that draws nothing says so
  with ``uses_rng = False``, and an episode without noise needs no noise stream);
* the same rules, vectorised with the same operations: the strategy's inputs are checked
  (shape, finiteness, inside ``U`` up to :data:`~encircle.sets.CONTAINS_RTOL`, else an error
  naming the strategy and the episode) and projected onto ``U`` when outside by rounding;
  the evader's input is checked and projected onto ``W``; both move by eq. (1)
  (``p + u``); capture is the nearest pursuer within ``r_c`` (``numpy.hypot``'s decision,
  :func:`nearest_within`);
* noise (:class:`encircle.game.Noise`) drawn by each episode's own object, in the order
  of ``simulate`` (the observation at ``reset``, then per step the observation and the
  applied inputs);
* the strategies and evaders of :mod:`encircle.batch.strategies` and
  :mod:`encircle.batch.evaders`, equal to the scalar ones row by row;
* the per-step metrics of :mod:`encircle.batch.metrics`, equal to
  :func:`encircle.metrics.step_metrics`.

**Double-integrator pursuers** (``Scenario(dynamics="double-integrator")``) are not
vectorised: each such episode of a batch is played by :func:`encircle.simulate` itself (a
per-episode scalar fallback, so its :class:`~encircle.episode.Episode` is ``simulate``'s,
``pursuer_velocities`` included, and its speed is ``simulate``'s); the single-integrator
episodes of the same batch are still played in lock-step, and the results come back in
the order of ``scenarios``.

The one field that differs is ``compute_time``: the wall time of a batched strategy call
is shared evenly among the episodes it served (a per-episode scalar strategy is timed
episode by episode); it is not part of the reproducible output in ``simulate`` either.

:func:`simulate_batch_table` plays the same games without recording trajectories and
returns one row of outcomes per episode (:class:`BatchTable`), the cheap form for sweeps:
its margins are computed step by step on the fly, and an episode whose strategy cannot
start (no EGP, an infeasible tube) is a row with that status, as the experiments record
it, instead of an error.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from encircle import kernels
from encircle._validate import as_seed
from encircle.batch import _sets
from encircle.batch._collector import SettledCollector
from encircle.batch._common import EpisodeConstants, observation
from encircle.batch.evaders import BatchEvader, make_batch_evader
from encircle.batch.metrics import fold_inside, hull_margins, step_metrics
from encircle.batch.strategies import BatchStrategy, make_batch_strategy
from encircle.episode import Episode
from encircle.errors import (
    EncircleError,
    InfeasibleError,
    NoEGPError,
    ScenarioError,
    SolverError,
    ValidationError,
)
from encircle.evaders import EVADERS, make_evader
from encircle.game import _FAR_RTOL, Noise, check_single_evader_game, numeric_array
from encircle.geometry import geom_tols
from encircle.registry import as_options
from encircle.scenario import Scenario
from encircle.sets import CONTAINS_RTOL
from encircle.simulate import simulate
from encircle.strategies import STRATEGIES, make_strategy

__all__ = [
    "BatchTable",
    "STATUSES",
    "check_evader_inputs",
    "check_pursuer_inputs",
    "nearest_within",
    "simulate_batch",
    "simulate_batch_table",
]

F64 = NDArray[np.float64]
I64 = NDArray[np.intp]

#: Outcomes of :func:`simulate_batch_table` rows, as :mod:`encircle.experiments` names them:
#: ``"no-egp"`` (the strategy's reset found no EGP), ``"infeasible"`` (a guardian's tube
#: cannot start), ``"solver-error"`` (a QP failure without fallback at reset).
STATUSES: tuple[str, ...] = ("played", "no-egp", "infeasible", "solver-error")

_MAX_STEPS = 10_000_000


def _status_of(exc: BaseException) -> str | None:
    if isinstance(exc, NoEGPError):
        return "no-egp"
    if isinstance(exc, InfeasibleError):
        return "infeasible"
    if isinstance(exc, SolverError):
        return "solver-error"
    return None


def _as_max_steps(value: Any) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValidationError(f"max_steps must be an integer, got {value!r}")
    if not 0 <= int(value) <= _MAX_STEPS:
        raise ValidationError(f"max_steps must be in [0, {_MAX_STEPS}], got {value!r}")
    return int(value)


def _check_names(strategy: Any, evader: Any) -> None:
    """An unknown strategy or evader name is a :class:`~encircle.errors.RegistryError`.

    Checked before anything is played, so an empty batch refuses a misspelt name (or
    anything but a name) too, with the messages the policies' builders give.
    """
    if not isinstance(strategy, str):
        raise ValidationError(f"strategy must be a registered strategy name, got {strategy!r:.80}")
    if not isinstance(evader, str):
        raise ValidationError(f"evader must be a registered evader name, got {evader!r:.80}")
    STRATEGIES.get(strategy)
    EVADERS.get(evader)


def _check_seeds(seeds: Any) -> None:
    """Refuse seeds that are not a sequence: a dict or a set would give keys, in no order."""
    if seeds is None:
        return
    if isinstance(seeds, np.ndarray):
        ok = seeds.ndim == 1 and (seeds.dtype.kind in "iu" or seeds.size == 0)
    else:
        ok = isinstance(seeds, Sequence) and not isinstance(seeds, (str, bytes, bytearray))
    if not ok:
        raise ValidationError(
            f"seeds must be a sequence (list, tuple, range or 1-D integer ndarray) of ints "
            f"(or None entries), got {seeds!r:.80} ({type(seeds).__name__})"
        )


def _prepare(
    scenarios: Scenario | Sequence[Scenario],
    seeds: Sequence[int | None] | None,
    strategy_options: Any = None,
    evader_options: Any = None,
) -> tuple[list[Scenario], list[int | None]]:
    as_options(strategy_options, "strategy_options")  # (a mapping of names, or None)
    as_options(evader_options, "evader_options")
    _check_seeds(seeds)
    if isinstance(scenarios, Scenario):
        if seeds is None:
            raise ValidationError("seeds are needed with a single scenario (one per episode)")
        scs = [scenarios] * len(seeds)
    elif isinstance(scenarios, (Mapping, str, bytes, bytearray)) or not isinstance(
        scenarios, Iterable
    ):
        shown = " ".join(repr(scenarios).split())  # (one line: a Scenario's repr has several)
        raise ValidationError(
            f"scenarios must be a Scenario or a sequence of Scenario (list, tuple), got "
            f"{shown:.80} ({type(scenarios).__name__})"
        )
    else:
        scs = list(scenarios)
    for k, sc in enumerate(scs):
        if not isinstance(sc, Scenario):
            raise ValidationError(f"scenarios[{k}] must be a Scenario, got {type(sc).__name__}")
    checked: set[int] = set()
    for k, sc in enumerate(scs):
        if id(sc) in checked:  # (a scenario given for many seeds: checked once)
            continue
        checked.add(id(sc))
        try:
            check_single_evader_game(sc)  # what simulate()'s Game refuses
        except ScenarioError as exc:
            raise ScenarioError(f"scenarios[{k}]: {exc}") from None
    seed_list: list[int | None] = [None] * len(scs)
    if seeds is not None:
        seed_list = [as_seed(s, f"seeds[{k}]") for k, s in enumerate(seeds)]
    if len(seed_list) != len(scs):
        raise ValidationError(
            f"seeds must have one entry per scenario: {len(seed_list)} seeds for "
            f"{len(scs)} scenarios"
        )
    if scs:
        n = scs[0].n_pursuers
        for k, sc in enumerate(scs):
            if sc.n_pursuers != n:
                raise ValidationError(
                    f"every scenario of a batch needs the same number of pursuers: "
                    f"scenarios[0] has {n}, scenarios[{k}] has {sc.n_pursuers}"
                )
    return scs, seed_list


def _scalar_episode(
    k: int,
    scenario: Scenario,
    strategy: str,
    evader: str,
    seed: int | None,
    max_steps: int | None,
    strategy_options: Mapping[str, Any] | None,
    evader_options: Mapping[str, Any] | None,
    *,
    prefix: bool = True,
) -> Episode:
    """Episode ``k`` played by :func:`encircle.simulate` (the double-integrator fallback).

    The strategy and the evader are built as ``simulate`` builds them from the names (with
    the options); an error at their start is re-raised with the episode's index and seed
    (``prefix``), as the batched loop raises it, or as it is (for a table row, whose
    message is the error's own, as the batched loop records it).
    """
    try:
        strat = make_strategy(strategy, scenario, **dict(strategy_options or {}))
        pol = make_evader(evader, **dict(evader_options or {}))
        return simulate(scenario, strat, pol, seed, max_steps=max_steps)
    except EncircleError as exc:
        if not prefix:
            raise
        raise type(exc)(f"episode {k} (seed {seed}): {exc}") from exc


#: The generator handed to a batched policy that declares it draws nothing
#: (``uses_rng = False``): never drawn from, so one shared instance serves every episode.
_UNUSED_RNG = np.random.default_rng(0)


def _episode_generators(
    seed: int | None, strategy: bool, evader: bool, noise: bool
) -> tuple[np.random.Generator, np.random.Generator, np.random.Generator]:
    """The strategy's, the evader's and the noise's generators of ``simulate``.

    ``simulate`` draws them from ``numpy.random.SeedSequence(seed).spawn(3)``. Child ``i``
    of a seed sequence is ``SeedSequence(entropy, spawn_key=(i,))`` (what ``spawn`` builds,
    with the default pool size), so each is built directly, and only the streams that are
    drawn from (the flags); the others are :data:`_UNUSED_RNG`. The streams built are the
    ones ``simulate`` uses, state for state.
    """
    if not (strategy or evader or noise):
        return _UNUSED_RNG, _UNUSED_RNG, _UNUSED_RNG
    # the root's entropy: the seed itself (SeedSequence keeps an integer as it is), or
    # fresh entropy for None
    entropy = seed if seed is not None else np.random.SeedSequence().entropy
    out = [
        np.random.default_rng(np.random.SeedSequence(entropy, spawn_key=(i,)))
        if wanted
        else _UNUSED_RNG
        for i, wanted in enumerate((strategy, evader, noise))
    ]
    return out[0], out[1], out[2]


def _split(scenarios: list[Scenario]) -> tuple[list[int], list[int]]:
    """Indices of the single-integrator and of the double-integrator episodes."""
    di = [k for k, sc in enumerate(scenarios) if sc.double_integrator]
    di_set = set(di)
    return [k for k in range(len(scenarios)) if k not in di_set], di


#: Relative band around ``r^2`` inside which the squared distances do not decide a capture
#: (:func:`nearest_within`): the scalar game's own margin (:meth:`encircle.game.Game.captured`),
#: far above the squares' rounding (a few ``1e-16``).
_CAPTURE_BAND = _FAR_RTOL


def nearest_within(d: F64, r: F64) -> NDArray[np.bool_]:
    """Whether the nearest of the offsets ``d[s]`` is within ``r[s]``, for each state.

    The values of ``numpy.hypot(d[..., 0], d[..., 1]).min(axis=1) <= r`` (``simulate``'s
    capture test), without a ``hypot`` for most states: the squared distance
    ``d_0^2 + d_1^2`` of a pursuer is within a few ``1e-16`` of ``|d|^2`` and ``hypot``
    within one rounding of ``|d|``, so a squared distance below ``r^2 (1 - 1e-9)`` means
    a ``hypot`` below ``r`` and one above ``r^2 (1 + 1e-9)`` a ``hypot`` above it. States
    in the band between, or where a square may have overflowed or ``r^2`` underflowed, are
    decided by ``hypot`` itself.

    Parameters
    ----------
    d : ndarray, shape (S, N, 2)
        Offsets of the pursuers from the evader.
    r : ndarray, shape (S,)
        Capture radii.

    Returns
    -------
    ndarray of bool, shape (S,)
    """
    d0, d1 = d[..., 0], d[..., 1]
    with np.errstate(over="ignore"):  # an infinite square is decided by hypot below
        q = (d0 * d0 + d1 * d1).min(axis=1)
    r2 = r * r
    inside: NDArray[np.bool_] = q <= r2 * (1.0 - _CAPTURE_BAND)
    decided = (inside | (q >= r2 * (1.0 + _CAPTURE_BAND))) & (
        np.isfinite(q) & (r2 >= 1e-280) & (r2 <= 1e280)
    )
    if decided.all():
        return inside
    rows = np.flatnonzero(~decided)
    inside[rows] = np.hypot(d0[rows], d1[rows]).min(axis=1) <= r[rows]
    return inside


def _plain_float(a: Any, shape: tuple[int, ...]) -> bool:
    """Whether ``a`` is a C-contiguous float64 array of ``shape`` (what the kernels take)."""
    return (
        type(a) is np.ndarray
        and a.dtype == np.float64
        and a.shape == shape
        and a.flags.c_contiguous
    )


def _label(labels: I64 | None, b: int) -> int:
    """The number a message gives episode ``b`` of a batch (see :func:`check_pursuer_inputs`)."""
    return b if labels is None else int(labels[b])


def check_pursuer_inputs(
    inputs: Any,
    idx: I64,
    c: EpisodeConstants,
    n_pursuers: int,
    who: str,
    labels: I64 | None = None,
) -> F64:
    """:func:`encircle.game.check_pursuer_inputs` for the episodes ``idx`` at once.

    ``labels[b]`` is the number a message gives episode ``b`` (default ``b``: its index in
    the batch; the caller's index when the batch is part of the caller's list).

    Raises
    ------
    ValidationError
        Non-numeric values (:func:`encircle.game.numeric_array`), wrong shape, non-finite
        values, or an input outside ``U`` by more than rounding; the message names the
        strategy ``who`` and the episode.
    """
    u: F64 = numeric_array(inputs, f"strategy {who!r} returned")
    if u.shape != (idx.size, n_pursuers, 2):
        raise ValidationError(
            f"strategy {who!r} returned inputs of shape {u.shape[1:]}, need ({n_pursuers}, 2)"
        )
    finite = np.isfinite(u).all(axis=(1, 2))
    if not finite.all():
        r = int(np.flatnonzero(~finite)[0])
        raise ValidationError(
            f"strategy {who!r} returned non-finite inputs {u[r].tolist()} in episode "
            f"{_label(labels, int(idx[r]))}"
        )
    ur, box = c.u_radius[idx], c.box[idx]
    norms = _sets.norm_of(u, box[:, None])
    outside = np.flatnonzero(~(norms.max(axis=1) <= ur))
    if outside.size == 0:
        return u
    for r in outside.tolist():
        ok = _sets.contains(u[r], ur[r : r + 1], box[r : r + 1], CONTAINS_RTOL)
        if not np.all(ok):
            bad = int(np.argmax(norms[r]))
            norm = "inf" if box[r] else "2"
            raise ValidationError(
                f"strategy {who!r} returned input {u[r, bad].tolist()} for pursuer {bad} in "
                f"episode {_label(labels, int(idx[r]))}, outside U (speed bound {float(ur[r])}, "
                f"norm {norm})"
            )
    u = u.copy()
    u[outside] = _sets.project(u[outside], ur[outside][:, None], box[outside][:, None])
    return u


def check_evader_inputs(
    inputs: Any, idx: I64, c: EpisodeConstants, who: str, labels: I64 | None = None
) -> F64:
    """:func:`encircle.game.project_input` after the evader input checks, all at once.

    ``labels`` as in :func:`check_pursuer_inputs`.

    Raises
    ------
    ValidationError
        Non-numeric values, wrong shape or non-finite values; the message names the evader
        ``who``.
    """
    ue: F64 = numeric_array(inputs, f"evader {who!r} returned")
    if ue.shape != (idx.size, 2):
        raise ValidationError(f"evader {who!r} returned inputs of shape {ue.shape}, need (2,)")
    finite = np.isfinite(ue).all(axis=1)
    if not finite.all():
        r = int(np.flatnonzero(~finite)[0])
        raise ValidationError(
            f"evader {who!r} returned a non-finite input {ue[r].tolist()} in episode "
            f"{_label(labels, int(idx[r]))}"
        )
    wr, box = c.w_radius[idx], c.box[idx]
    out = np.flatnonzero(~(_sets.norm_of(ue, box) <= wr))
    if out.size == 0:
        return ue
    ue = ue.copy()
    ue[out] = _sets.project(ue[out], wr[out], box[out])
    return ue


@dataclass
class _History:
    """Growing per-episode records ``(B, capacity, ...)``."""

    B: int
    N: int
    cap: int
    P: F64 = field(init=False)
    E: F64 = field(init=False)
    UP: F64 = field(init=False)
    UE: F64 = field(init=False)
    CT: F64 = field(init=False)

    def __post_init__(self) -> None:
        self.P = np.empty((self.B, self.cap + 1, self.N, 2))
        self.E = np.empty((self.B, self.cap + 1, 2))
        self.UP = np.empty((self.B, self.cap, self.N, 2))
        self.UE = np.empty((self.B, self.cap, 2))
        self.CT = np.empty((self.B, self.cap))

    def ensure(self, t: int, limit: int) -> None:
        """Room for step index ``t`` (inputs) and state index ``t + 1``."""
        if t < self.cap:
            return
        new = min(max(2 * self.cap, t + 1), limit)
        for name in ("P", "E", "UP", "UE", "CT"):
            old = getattr(self, name)
            extra = new - self.cap
            pad = np.empty((self.B, extra, *old.shape[2:]))
            setattr(self, name, np.concatenate([old, pad], axis=1))
        self.cap = new


def _nothing() -> None:
    """The default ``settle`` of :meth:`_Run.start` and :meth:`_Run.play`."""


class _Run:
    """One batch of games played to the end (the shared loop of both entry points)."""

    def __init__(
        self,
        scenarios: list[Scenario],
        strategy: str,
        evader: str,
        seeds: list[int | None],
        max_steps: int | None,
        strategy_options: Mapping[str, Any] | None,
        evader_options: Mapping[str, Any] | None,
        record: bool,
        record_errors: bool,
        labels: Sequence[int] | None = None,
    ) -> None:
        self.scenarios = scenarios
        self.seeds = seeds
        self.B = B = len(scenarios)
        #: each episode's number in the caller's list (its messages name it)
        self.labels = np.asarray(range(B) if labels is None else labels, dtype=np.intp)
        self.N = N = scenarios[0].n_pursuers
        self.c = c = EpisodeConstants.of(scenarios)
        self._strategy_spec = strategy
        self._strategy_options = dict(strategy_options or {})
        self.strategy: BatchStrategy = make_batch_strategy(strategy, c, self._strategy_options)
        self.evader: BatchEvader = make_batch_evader(evader, c, dict(evader_options or {}))
        self.T_max = np.array(
            [sc.max_steps if max_steps is None else max_steps for sc in scenarios], dtype=np.intp
        )
        self.P = np.array([sc.pursuers for sc in scenarios], dtype=float).reshape(B, N, 2)
        self.E = np.array([sc.evader for sc in scenarios], dtype=float).reshape(B, 2)
        self.T = np.zeros(B, dtype=np.intp)
        self.capture_step = np.full(B, -1, dtype=np.intp)
        self.started = np.zeros(B, dtype=bool)
        self.status = ["played"] * B
        self.messages = [""] * B
        self.record = record
        self.record_errors = record_errors
        self.noise: list[Noise | None] = [None] * B
        cap = int(min(int(self.T_max.max()) if B else 0, 64))
        self.hist = _History(B, N, cap) if record else None
        # on-the-fly outcomes (table mode)
        self.min_margin = np.full(B, np.inf)
        self.first_violation = np.full(B, -1, dtype=np.intp)

    # -- start ----------------------------------------------------------------------------
    def start(self, settle: Callable[[], None] = _nothing) -> None:
        """Capture at t = 0, then reset every strategy and evader (``simulate``'s order).

        A policy whose reset reads nothing of the episode's start (``plain_reset``: the
        Voronoi and Direct Charge strategies, most built-in evaders) resets all episodes
        in one call; only what reads the start (and the noise's first observation, which
        draws from the noise stream) is done episode by episode. ``settle`` is called
        after each episode's reset (:class:`~encircle.batch._collector.SettledCollector`).
        """
        with kernels.batch():
            self._start(settle)

    def _start(self, settle: Callable[[], None]) -> None:
        d = self.P - self.E[:, None, :]
        cap0 = nearest_within(d, self.c.capture_radius)
        self.capture_step[cap0] = 0
        if self.hist is not None:
            self.hist.P[:, 0] = self.P
            self.hist.E[:, 0] = self.E
        if not self.record:
            self._margins(np.arange(self.B), self.P, self.E, 0)
        live = np.flatnonzero(~cap0 & (self.T_max > 0))
        strategy, evader = self.strategy, self.evader
        plain_s, plain_e = strategy.plain_reset, evader.plain_reset
        noisy = np.array(
            [sc.position_noise > 0 or sc.input_noise > 0 for sc in self.scenarios], dtype=bool
        )
        if plain_s:
            # reads nothing of the episode's start and raises nothing: every episode at once
            strategy.reset_plain(live)
            self.started[live] = True
        # per episode: what reads the start, and the noise (its observation at reset is
        # drawn even when the strategy does not read it: the noise stream's next draws)
        each = live[noisy[live]] if plain_s and plain_e else live
        for b in each.tolist():
            sc = self.scenarios[b]
            rng_strategy, rng_evader, rng_noise = _episode_generators(
                self.seeds[b],
                strategy.uses_rng and not plain_s,
                evader.uses_rng and not plain_e,
                bool(noisy[b]),
            )
            e0, p0 = self.E[b], self.P[b]
            limits = sc.limits if not (plain_s and plain_e) else None
            obs = observation(0, e0, p0)
            seen = obs
            if noisy[b]:
                noise = Noise(sc, rng_noise)
                seen = observation(0, *noise.observe(e0.copy(), p0.copy()))
                self.noise[b] = noise
            if not plain_s:
                assert limits is not None
                try:
                    strategy.reset(b, seen, limits, rng_strategy)
                except EncircleError as exc:
                    self.noise[b] = None
                    status = _status_of(exc)
                    if not self.record_errors or status is None:
                        raise type(exc)(
                            f"episode {int(self.labels[b])} (seed {self.seeds[b]}): {exc}"
                        ) from exc
                    self.status[b], self.messages[b] = status, str(exc)
                    continue
            if not plain_e:
                assert limits is not None
                evader.reset(b, obs, limits, rng_evader)
            self.started[b] = True
            settle()
        if plain_e:
            evader.reset_plain(np.flatnonzero(self.started))

    # -- the loop -------------------------------------------------------------------------
    def _margins(self, idx: I64, P: F64, E: F64, t: int) -> None:
        """Fold the margins of the states ``(P, E)`` at index ``t`` into the outcomes."""
        if idx.size == 0:
            return
        rest = fold_inside(P, E, idx, self.min_margin)
        if rest is not None:
            if rest.size == 0:
                return
            idx, P, E = idx[rest], P[rest], E[rest]
        m = hull_margins(P, E)
        self.min_margin[idx] = np.minimum(self.min_margin[idx], m)
        # a violation is a margin below -geom_tol < 0: only the states with a negative
        # margin can have one
        neg = (m < 0.0).nonzero()[0]
        if neg.size == 0:
            return
        bad = m[neg] < -geom_tols(P[neg], E[neg])
        rows = idx[neg[bad]]
        first = rows[self.first_violation[rows] < 0]
        self.first_violation[first] = t

    def play(self, settle: Callable[[], None] = _nothing) -> None:
        """Step every running episode until all have ended (compiled kernels, see below).

        Both :meth:`start` and this run inside :func:`encircle.kernels.batch`: under the
        default backend ``"auto"`` the compiled kernels run here (the same bits).
        ``settle`` is called after each step (as in :meth:`start`).
        """
        with kernels.batch():
            self._play(settle)

    def _play(self, settle: Callable[[], None]) -> None:
        running = self.started.copy()
        if not running.any():
            return
        clock = time.perf_counter_ns
        hist = self.hist
        limit = int(self.T_max[running].max())
        has_noise = np.array([nz is not None for nz in self.noise], dtype=bool)
        # the running episodes and their states, kept compact: rows leave when their
        # episode ends (its last state, step count and capture written back then)
        idx = np.flatnonzero(running)
        step = kernels.load("step") if kernels.enabled() else None
        Et, Pt = self.E[idx], self.P[idx]
        t_max, radius = self.T_max[idx], self.c.capture_radius[idx]
        for t in range(limit):
            if idx.size == 0:
                break
            Es, Ps = Et, Pt
            noisy = [
                (int(r), self.noise[int(idx[r])]) for r in np.flatnonzero(has_noise[idx]).tolist()
            ]
            if noisy:
                Es, Ps = Et.copy(), Pt.copy()
                for r, nz in noisy:
                    assert nz is not None
                    Es[r], Ps[r] = nz.observe(Et[r], Pt[r])
            tt = np.full(idx.size, t, dtype=np.intp)
            t0 = clock()
            u, times = self.strategy.act(tt, idx, Es, Ps)
            dt = (clock() - t0) * 1e-9
            # the common case in compiled passes (the same values; anything else, and every
            # error, by the reference code below)
            fast = step is not None and not noisy and _plain_float(u, (idx.size, self.N, 2))
            if fast:
                assert step is not None
                box = self.c.box[idx]
                fast = step.pursuer_inputs_ok(u, self.c.u_radius[idx], box)
            up = (
                u
                if fast
                else check_pursuer_inputs(u, idx, self.c, self.N, self.strategy.name, self.labels)
            )
            if noisy:
                up = up.copy()
                for r, nz in noisy:
                    assert nz is not None
                    up[r] = nz.apply(up[r])
            ue_raw = self.evader.act(tt, idx, Et, Pt)
            caught = None
            if fast and _plain_float(ue_raw, (idx.size, 2)):
                assert step is not None
                ok, Pn, En, caught = step.advance(
                    Pt, Et, up, ue_raw, self.c.w_radius[idx], box, radius, _CAPTURE_BAND
                )
                if ok:
                    ue = ue_raw
                else:
                    caught = None
            if caught is None:
                ue = check_evader_inputs(ue_raw, idx, self.c, self.evader.name, self.labels)
                Pn = Pt + up
                En = Et + ue
            if hist is not None:
                hist.ensure(t, limit)
                hist.UP[idx, t] = up
                hist.UE[idx, t] = ue
                hist.CT[idx, t] = times if times is not None else dt / idx.size
                hist.P[idx, t + 1] = Pn
                hist.E[idx, t + 1] = En
            else:
                self._margins(idx, Pn, En, t + 1)
            if caught is None:
                caught = nearest_within(Pn - En[:, None, :], radius)
            ended = caught | (t + 1 >= t_max)
            settle()
            if not ended.any():
                Et, Pt = En, Pn
                continue
            done = idx[ended]
            self.capture_step[idx[caught]] = t + 1
            self.P[done], self.E[done] = Pn[ended], En[ended]
            self.T[done] = t + 1
            running[done] = False
            for b in done.tolist():
                self.strategy.finish(b)
            keep = ~ended
            idx = idx[keep]
            Et, Pt = En[keep], Pn[keep]
            t_max, radius = t_max[keep], radius[keep]

    # -- results --------------------------------------------------------------------------
    def _facts(self, b: int) -> tuple[int, dict[str, Any]]:
        """``(solver_failures, info)`` of episode ``b``'s strategy.

        An episode that never started (captured at ``t = 0``, or no steps allowed) reports
        what ``simulate`` reports for it: the facts of a strategy that was built but never
        reset.
        """
        if self.started[b]:
            return self.strategy.solver_failures(b), self.strategy.info(b)
        if self.status[b] != "played":
            return 0, {}
        fresh = make_strategy(self._strategy_spec, self.scenarios[b], **self._strategy_options)
        return int(fresh.solver_failures), fresh.info()

    def episodes(self) -> list[Episode]:
        """One :class:`~encircle.episode.Episode` per game."""
        hist = self.hist
        assert hist is not None
        T = self.T
        offsets = np.concatenate([[0], np.cumsum(T + 1)])
        allP = np.concatenate([hist.P[b, : T[b] + 1] for b in range(self.B)]) if self.B else None
        allE = np.concatenate([hist.E[b, : T[b] + 1] for b in range(self.B)]) if self.B else None
        if allP is not None and allE is not None:
            margins, encircled, nearest = step_metrics(allP, allE)
        out = []
        for b in range(self.B):
            lo, hi = int(offsets[b]), int(offsets[b + 1])
            Tb = int(T[b])
            cs = int(self.capture_step[b])
            failures, info = self._facts(b)
            out.append(
                Episode(
                    scenario=self.scenarios[b],
                    strategy=self.strategy.name,
                    evader_policy=self.evader.name,
                    seed=self.seeds[b],
                    pursuers=hist.P[b, : Tb + 1].copy(),
                    evader=hist.E[b, : Tb + 1].copy(),
                    pursuer_inputs=hist.UP[b, :Tb].copy(),
                    evader_inputs=hist.UE[b, :Tb].copy(),
                    encircled=encircled[lo:hi].copy(),
                    hull_margin=margins[lo:hi].copy(),
                    nearest_distance=nearest[lo:hi].copy(),
                    compute_time=hist.CT[b, :Tb].copy(),
                    captured=cs >= 0,
                    capture_step=cs if cs >= 0 else None,
                    solver_failures=failures,
                    info=info,
                )
            )
        return out

    def table(self, wall: float) -> BatchTable:
        """The outcome rows."""
        played = np.array([s == "played" for s in self.status], dtype=bool)
        cs = self.capture_step
        margin_req = np.array([sc.encirclement_margin for sc in self.scenarios], dtype=float)
        facts = [self._facts(b) for b in range(self.B)]
        return BatchTable(
            strategy=self.strategy.name,
            evader=self.evader.name,
            seeds=list(self.seeds),
            status=list(self.status),
            message=list(self.messages),
            captured=played & (cs >= 0),
            capture_step=np.where(played, cs, -1),
            steps=np.where(played, self.T, 0),
            encirclement_kept=played & (self.first_violation < 0),
            first_violation=np.where(played, self.first_violation, -1),
            min_hull_margin=np.where(played, self.min_margin, np.nan),
            margin_kept=played & (self.min_margin >= margin_req),
            solver_failures=np.array([f[0] for f in facts], dtype=np.int64),
            info=[f[1] for f in facts],
            wall_time_s=wall,
        )


@dataclass(frozen=True, eq=False)
class BatchTable:
    """Per-episode outcomes of :func:`simulate_batch_table`, as arrays of length ``B``.

    Every field of a played episode equals the :class:`~encircle.episode.Episode`
    property of the same name (``capture_step`` and ``first_violation`` use -1 for None).
    Rows whose strategy could not start have their ``status`` (:data:`STATUSES`) and
    ``message``, ``captured = False``, ``steps = 0`` and a NaN margin.

    Attributes
    ----------
    strategy, evader : str
        Names of the strategy and the evader.
    seeds : list of int or None
    status, message : list of str
    captured : ndarray of bool
    capture_step : ndarray of int
    steps : ndarray of int
    encirclement_kept : ndarray of bool
    first_violation : ndarray of int
    min_hull_margin : ndarray of float
    margin_kept : ndarray of bool
        ``min_hull_margin >= scenario.encirclement_margin``.
    solver_failures : ndarray of int
    info : list of dict
        The strategy's ``info()`` per episode.
    wall_time_s : float
        Wall time of the whole batch.
    """

    strategy: str
    evader: str
    seeds: list[int | None]
    status: list[str]
    message: list[str]
    captured: NDArray[np.bool_]
    capture_step: NDArray[np.intp]
    steps: NDArray[np.intp]
    encirclement_kept: NDArray[np.bool_]
    first_violation: NDArray[np.intp]
    min_hull_margin: F64
    margin_kept: NDArray[np.bool_]
    solver_failures: NDArray[np.int64]
    info: list[dict[str, Any]]
    wall_time_s: float

    def __len__(self) -> int:
        return len(self.status)

    @property
    def episodes_per_second(self) -> float:
        """Episodes of the batch per second of its wall time."""
        return len(self) / self.wall_time_s if self.wall_time_s > 0 else float("inf")

    def rows(self) -> Iterator[dict[str, Any]]:
        """One plain-Python dictionary per episode (None for missing steps and margins)."""
        for k in range(len(self)):
            played = self.status[k] == "played"
            cs, fv = int(self.capture_step[k]), int(self.first_violation[k])
            yield {
                "strategy": self.strategy,
                "evader": self.evader,
                "seed": self.seeds[k],
                "status": self.status[k],
                "message": self.message[k],
                "captured": bool(self.captured[k]),
                "capture_step": cs if cs >= 0 else None,
                "steps": int(self.steps[k]),
                "encirclement_kept": bool(self.encirclement_kept[k]) if played else None,
                "first_violation": fv if fv >= 0 else None,
                "min_hull_margin": float(self.min_hull_margin[k]) if played else None,
                "margin_kept": bool(self.margin_kept[k]) if played else None,
                "solver_failures": int(self.solver_failures[k]),
            }


def _played(
    scenarios: Sequence[Scenario],
    strategy: str,
    evader: str,
    seeds: Sequence[int | None],
    max_steps: int | None,
    strategy_options: Mapping[str, Any] | None,
    evader_options: Mapping[str, Any] | None,
    *,
    record: bool,
    labels: Sequence[int] | None = None,
) -> _Run:
    """These games as one batch, played (again on the reference code if a kernel fails).

    ``record``: keep every step (:func:`simulate_batch`; a strategy that cannot start is
    an error) or only the outcomes (:func:`simulate_batch_table`; it is a row with its
    status). ``labels``: the episodes' indices in the caller's list, for messages.

    A compiled kernel that cannot be compiled or run by the installed Numba (an error of
    Numba's own, e.g. a typing error at its first call under a newer Numba) must not stop
    the batch: the kernels are switched off for the process (with one warning, see
    :func:`encircle.kernels.disable`) and the batch is built and played again from its
    start on the reference code. Results are the same bits on both backends, and the
    batch is a pure function of its scenarios and seeds, so the replay is the answer the
    kernels would have given. Any other error propagates as before.
    """

    def make() -> _Run:
        return _Run(
            list(scenarios),
            strategy,
            evader,
            list(seeds),
            max_steps,
            strategy_options,
            evader_options,
            record=record,
            record_errors=not record,
            labels=labels,
        )

    with SettledCollector() as collector:
        run = make()
        try:
            run.start(collector.settle)
            run.play(collector.settle)
        except Exception as exc:
            if not kernels.is_kernel_error(exc):  # (only kernels raise Numba's errors)
                raise
            kernels.disable(exc)
            run = make()
            run.start(collector.settle)
            run.play(collector.settle)
    return run


def simulate_batch(
    scenarios: Scenario | Sequence[Scenario],
    strategy: str,
    evader: str,
    seeds: Sequence[int | None] | None,
    *,
    max_steps: int | None = None,
    strategy_options: Mapping[str, Any] | None = None,
    evader_options: Mapping[str, Any] | None = None,
) -> list[Episode]:
    """Play ``B`` games in lock-step; each equals ``simulate(scenario, strategy, evader, seed)``.

    Parameters
    ----------
    scenarios : Scenario or sequence of Scenario
        One per episode, all with the same number of pursuers, or one scenario for every
        seed.
    strategy : str
        A registered strategy name (``encircle.STRATEGIES.names()``), built per episode
        for its scenario as :func:`encircle.simulate` builds it.
    evader : str
        A registered evader name (``encircle.EVADERS.names()``).
    seeds : sequence of int or None
        One seed per episode (None: fresh entropy, as in ``simulate``): a list, tuple,
        range or 1-D integer ndarray.
    max_steps : int, optional
        Overrides every scenario's ``max_steps``.
    strategy_options, evader_options : mapping, optional
        Keyword options of the strategy's factory and the evader's class (as
        :func:`encircle.make_strategy` and :func:`encircle.make_evader` take them).

    Returns
    -------
    list of Episode
        In the order of ``scenarios``; every field but ``compute_time`` is the one
        ``simulate`` records (see the module docstring).

    Raises
    ------
    ValidationError
        Mismatched lengths, scenarios of different team sizes, bad seeds (not a list,
        tuple, range or 1-D integer ndarray of ints, e.g. a dict or a set) or
        ``max_steps``, options that are not a mapping, or inputs a policy returns that the
        game rejects (non-numeric, wrong shape, non-finite, outside ``U``).
    RegistryError
        An unknown strategy or evader name.
    EncircleError
        Whatever an episode's strategy raises at its start (for egp-tmpc:
        ``NotEncircledError``, ``InfeasibleError``), of the same type, its message
        prefixed with the episode's index and seed.
    """
    scs, seed_list = _prepare(scenarios, seeds, strategy_options, evader_options)
    _check_names(strategy, evader)
    if not scs:
        return []
    T = _as_max_steps(max_steps)
    si, di = _split(scs)
    out: list[Episode | None] = [None] * len(scs)
    if si:
        run = _played(
            [scs[k] for k in si],
            strategy,
            evader,
            [seed_list[k] for k in si],
            T,
            strategy_options,
            evader_options,
            record=True,
            labels=si,
        )
        for k, ep in zip(si, run.episodes(), strict=True):
            out[k] = ep
    for k in di:  # double integrators: simulate() itself, episode by episode
        out[k] = _scalar_episode(
            k, scs[k], strategy, evader, seed_list[k], T, strategy_options, evader_options
        )
    return [ep for ep in out if ep is not None]


def simulate_batch_table(
    scenarios: Scenario | Sequence[Scenario],
    strategy: str,
    evader: str,
    seeds: Sequence[int | None] | None,
    *,
    max_steps: int | None = None,
    strategy_options: Mapping[str, Any] | None = None,
    evader_options: Mapping[str, Any] | None = None,
) -> BatchTable:
    """Play the games of :func:`simulate_batch` and keep only their outcomes.

    Nothing per step is stored: the hull margins are folded into the outcomes as the
    games go. An episode whose strategy cannot start (no EGP, an infeasible tube, a
    solver error at reset) is a row with that status rather than an error. Invalid input
    still raises, as :func:`simulate_batch` and ``simulate()`` do: a scenario the
    single-evader game refuses, an unknown option, pursuers not faster than the evader
    for a tube strategy, and an empty list of scenarios (a table is named after its
    episodes' strategy and evader).

    Parameters
    ----------
    scenarios, strategy, evader, seeds, max_steps, strategy_options, evader_options
        As for :func:`simulate_batch`.

    Returns
    -------
    BatchTable
    """
    t0 = time.perf_counter()
    scs, seed_list = _prepare(scenarios, seeds, strategy_options, evader_options)
    _check_names(strategy, evader)
    if not scs:
        raise ValidationError("simulate_batch_table needs at least one scenario")
    T = _as_max_steps(max_steps)
    si, di = _split(scs)
    if not di:
        run = _played(
            scs,
            strategy,
            evader,
            seed_list,
            T,
            strategy_options,
            evader_options,
            record=False,
        )
        return run.table(time.perf_counter() - t0)
    rows: list[dict[str, Any] | None] = [None] * len(scs)
    names: tuple[str, str] | None = None
    if si:
        run = _played(
            [scs[k] for k in si],
            strategy,
            evader,
            [seed_list[k] for k in si],
            T,
            strategy_options,
            evader_options,
            record=False,
            labels=si,
        )
        part = run.table(0.0)
        names = (part.strategy, part.evader)
        for r, k in enumerate(si):
            rows[k] = {f: getattr(part, f)[r] for f in _ROW_FIELDS}
    for k in di:  # double integrators: simulate() itself, episode by episode
        try:
            ep = _scalar_episode(
                k,
                scs[k],
                strategy,
                evader,
                seed_list[k],
                T,
                strategy_options,
                evader_options,
                prefix=False,
            )
        except EncircleError as exc:
            status = _status_of(exc)
            if status is None:
                raise type(exc)(f"episode {k} (seed {seed_list[k]}): {exc}") from exc
            rows[k] = _failed_row(status, exc)
            continue
        names = names or (ep.strategy, ep.evader_policy)
        rows[k] = _episode_row(ep)
    if names is None:  # every episode failed at its start: name them as simulate would
        names = (
            make_strategy(strategy, scs[0], **dict(strategy_options or {})).name,
            make_batch_evader(
                evader, EpisodeConstants.of(scs[:1]), dict(evader_options or {})
            ).name,
        )
    full = [r for r in rows if r is not None]
    return BatchTable(
        strategy=names[0],
        evader=names[1],
        seeds=list(seed_list),
        status=[str(r["status"]) for r in full],
        message=[str(r["message"]) for r in full],
        captured=np.array([r["captured"] for r in full], dtype=bool),
        capture_step=np.array([r["capture_step"] for r in full], dtype=np.intp),
        steps=np.array([r["steps"] for r in full], dtype=np.intp),
        encirclement_kept=np.array([r["encirclement_kept"] for r in full], dtype=bool),
        first_violation=np.array([r["first_violation"] for r in full], dtype=np.intp),
        min_hull_margin=np.array([r["min_hull_margin"] for r in full], dtype=float),
        margin_kept=np.array([r["margin_kept"] for r in full], dtype=bool),
        solver_failures=np.array([r["solver_failures"] for r in full], dtype=np.int64),
        info=[r["info"] for r in full],
        wall_time_s=time.perf_counter() - t0,
    )


#: The per-episode fields of a :class:`BatchTable`.
_ROW_FIELDS: tuple[str, ...] = (
    "status",
    "message",
    "captured",
    "capture_step",
    "steps",
    "encirclement_kept",
    "first_violation",
    "min_hull_margin",
    "margin_kept",
    "solver_failures",
    "info",
)


def _episode_row(ep: Episode) -> dict[str, Any]:
    """A played episode's table row: the :class:`~encircle.episode.Episode` properties."""
    fv = ep.first_violation
    return {
        "status": "played",
        "message": "",
        "captured": ep.captured,
        "capture_step": -1 if ep.capture_step is None else ep.capture_step,
        "steps": ep.steps,
        "encirclement_kept": ep.encirclement_kept,
        "first_violation": -1 if fv is None else fv,
        "min_hull_margin": ep.min_hull_margin,
        "margin_kept": ep.margin_kept,
        "solver_failures": ep.solver_failures,
        "info": ep.info,
    }


def _failed_row(status: str, exc: BaseException) -> dict[str, Any]:
    """The row of an episode whose strategy could not start (as the batched loop writes it)."""
    return {
        "status": status,
        "message": str(exc),
        "captured": False,
        "capture_step": -1,
        "steps": 0,
        "encirclement_kept": False,
        "first_violation": -1,
        "min_hull_margin": np.nan,
        "margin_kept": False,
        "solver_failures": 0,
        "info": {},
    }
