"""Simulation: ``simulate(scenario, strategy, evader, seed) -> Episode``.

Moves are simultaneous: at step ``t`` the pursuers' strategy and the evader both see the
state at ``t`` (an :class:`~encircle.observation.Observation`); neither sees the other's
input of that step (the information structure of Problem 1). Both then move by eq. (1).
The game ends at the first step whose state satisfies the capture condition
(Definition 2) or at ``scenario.max_steps``.

Inputs are checked: a strategy must return ``(N, 2)`` finite inputs inside ``U`` (inputs
outside by more than the rounding tolerance are an error naming the strategy; within it
they are projected); whatever the evader returns is projected onto ``W`` (so a user
callable may return a direction of any length), after a shape and finiteness check.

With double-integrator pursuers (``scenario.dynamics = "double-integrator"``) the strategy
sees the velocities too and returns accelerations, checked against the acceleration and
velocity bounds (:meth:`encircle.game.Game.pursuer_accels`); the episode records the
velocities (:attr:`~encircle.episode.Episode.pursuer_velocities`).

The rules of a step live in :mod:`encircle.game` (shared with the environments); the
record is an :class:`~encircle.episode.Episode`, its per-step metrics are computed by
:mod:`encircle.metrics`.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from encircle._validate import as_int
from encircle.episode import Episode, load_episode
from encircle.errors import ValidationError
from encircle.evaders import make_evader
from encircle.game import Game, Noise
from encircle.metrics import step_metrics
from encircle.scenario import Scenario
from encircle.strategies import PursuitStrategy, make_strategy

__all__ = ["Episode", "simulate", "load_episode"]


def _policy_name(policy: Any) -> str:
    name = getattr(policy, "name", None)
    if isinstance(name, str):
        return name
    return str(getattr(policy, "__name__", type(policy).__name__))


def simulate(
    scenario: Scenario,
    strategy: str | PursuitStrategy = "egp-tmpc",
    evader: Any = "widest-gap",
    seed: int | None = None,
    *,
    max_steps: int | None = None,
) -> Episode:
    """Play one game and record it.

    Parameters
    ----------
    scenario : Scenario
        Initial state, limits and settings.
    strategy : str or PursuitStrategy
        A registered name (built for ``scenario``) or a strategy object.
    evader : str or callable
        A registered evader name or any callable ``observation -> (2,)``.
    seed : int, optional
        Seeds the generators handed to the strategy and the evader (independent streams
        spawned from one :class:`numpy.random.SeedSequence`). Same seed, same trajectories,
        bit for bit. ``None`` draws fresh entropy.
    max_steps : int, optional
        Overrides ``scenario.max_steps``: an integer in ``[0, 10_000_000]``. Unlike
        ``Scenario.max_steps`` (>= 1), 0 is allowed here and plays no step: the episode
        holds the initial state only (``steps == 0``; captured at step 0 if the start
        already satisfies the capture condition), and the strategy and evader are built
        and checked but never reset or asked for an input.

    Returns
    -------
    Episode

    Raises
    ------
    ValidationError
        ``scenario`` not a :class:`Scenario`, ``max_steps`` not an integer in
        ``[0, 10_000_000]``, ``seed`` not None or an integer >= 0, or a strategy's input of
        the wrong shape, not finite, or outside ``U``.
    RegistryError
        An unknown strategy or evader name.
    """
    if not isinstance(scenario, Scenario):
        raise ValidationError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    if max_steps is None:
        T_max = scenario.max_steps
    else:
        T_max = as_int(max_steps, "max_steps", minimum=0, maximum=10_000_000)
    if seed is not None:
        seed = as_int(seed, "seed", minimum=0)
    strat = make_strategy(strategy, scenario)
    pol = make_evader(evader)
    game = Game(scenario)
    limits = game.limits
    ss = np.random.SeedSequence(seed)
    noise = Noise(scenario)
    # the first two streams are the same whether or not a third is spawned (SeedSequence):
    # the third, the noise's, is spawned and seeded only when there is noise to draw
    streams = ss.spawn(3 if noise.active else 2)
    rng_strategy, rng_evader = np.random.default_rng(streams[0]), np.random.default_rng(streams[1])
    if noise.active:
        noise.rng = np.random.default_rng(streams[2])
    if game.double_integrator:
        return _simulate_di(scenario, strat, pol, game, T_max, seed, rng_strategy, rng_evader)

    N = scenario.n_pursuers
    P = np.empty((T_max + 1, N, 2))
    E = np.empty((T_max + 1, 2))
    UP = np.empty((T_max, N, 2))
    UE = np.empty((T_max, 2))
    ct = np.empty(T_max)
    P[0], E[0] = scenario.pursuers, scenario.evader

    T = 0
    capture_step: int | None = 0 if game.captured(P[0], E[0]) else None
    if capture_step is None and T_max > 0:
        obs = game.observe(0, E[0], P[0])
        if noise.active:
            strat.reset(game.observe(0, *noise.observe(E[0], P[0])), limits, rng_strategy)
        else:
            strat.reset(obs, limits, rng_strategy)
        reset = getattr(pol, "reset", None)
        if callable(reset):
            reset(obs, limits, rng_evader)
        who, name = _policy_name(pol), strat.name
        clock = time.perf_counter_ns
        observe, pursuer_inputs, evader_input = game.observe, game.pursuer_inputs, game.evader_input
        move, captured = game.move, game.captured
        noisy = noise.active
        pt, et = P[0], E[0]
        for t in range(T_max):
            obs = observe(t, et, pt)
            seen = observe(t, *noise.observe(et, pt)) if noisy else obs
            t0 = clock()
            u = strat.act(seen)
            ct[t] = (clock() - t0) * 1e-9
            up = pursuer_inputs(u, name)
            if noisy:
                up = noise.apply(up)
            UP[t] = up
            ue = UE[t] = evader_input(pol(obs), who)
            T = t + 1
            pn, en = P[T], E[T]
            move(pt, et, up, ue, pn, en)
            if captured(pn, en):
                capture_step = T
                break
            pt, et = pn, en
    P, E, UP, UE, ct = P[: T + 1], E[: T + 1], UP[:T], UE[:T], ct[:T]
    margins, encircled, nearest = step_metrics(P, E)
    return Episode(
        scenario=scenario,
        strategy=strat.name,
        evader_policy=_policy_name(pol),
        seed=seed,
        pursuers=P,
        evader=E,
        pursuer_inputs=UP,
        evader_inputs=UE,
        encircled=encircled,
        hull_margin=margins,
        nearest_distance=nearest,
        compute_time=ct,
        captured=capture_step is not None,
        capture_step=capture_step,
        solver_failures=strat.solver_failures,
        info=strat.info(),
    )


def _simulate_di(
    scenario: Scenario,
    strat: PursuitStrategy,
    pol: Any,
    game: Game,
    T_max: int,
    seed: int | None,
    rng_strategy: np.random.Generator,
    rng_evader: np.random.Generator,
) -> Episode:
    """The loop of :func:`simulate` with double-integrator pursuers (state ``(N, 4)``).

    The same information structure and capture rule; the strategy sees positions and
    velocities and returns accelerations (:meth:`Game.pursuer_accels`); the evader sees
    the same observation (velocities included) and moves as a single integrator.
    """
    N = scenario.n_pursuers
    X = np.empty((T_max + 1, N, 4))
    E = np.empty((T_max + 1, 2))
    UP = np.empty((T_max, N, 2))
    UE = np.empty((T_max, 2))
    ct = np.empty(T_max)
    X[0], E[0] = game.initial_pursuer_state(), scenario.evader
    limits = game.limits
    T = 0
    capture_step: int | None = 0 if game.captured(X[0, :, 0:2], E[0]) else None
    if capture_step is None and T_max > 0:
        obs = game.observe(0, E[0], X[0, :, 0:2], X[0, :, 2:4])
        strat.reset(obs, limits, rng_strategy)
        reset = getattr(pol, "reset", None)
        if callable(reset):
            reset(obs, limits, rng_evader)
        who, name = _policy_name(pol), strat.name
        clock = time.perf_counter_ns
        for t in range(T_max):
            obs = game.observe(t, E[t], X[t, :, 0:2], X[t, :, 2:4])
            t0 = clock()
            a = strat.act(obs)
            ct[t] = (clock() - t0) * 1e-9
            UP[t] = game.pursuer_accels(a, X[t, :, 2:4], name)
            ue = UE[t] = game.evader_input(pol(obs), who)
            T = t + 1
            game.move_di(X[t], E[t], UP[t], ue, X[T], E[T])
            if game.captured(X[T, :, 0:2], E[T]):
                capture_step = T
                break
    X, E, UP, UE, ct = X[: T + 1], E[: T + 1], UP[:T], UE[:T], ct[:T]
    P = np.ascontiguousarray(X[:, :, 0:2])
    margins, encircled, nearest = step_metrics(P, E)
    return Episode(
        scenario=scenario,
        strategy=strat.name,
        evader_policy=_policy_name(pol),
        seed=seed,
        pursuers=P,
        evader=E,
        pursuer_inputs=UP,
        evader_inputs=UE,
        encircled=encircled,
        hull_margin=margins,
        nearest_distance=nearest,
        compute_time=ct,
        captured=capture_step is not None,
        capture_step=capture_step,
        solver_failures=strat.solver_failures,
        info=strat.info(),
        pursuer_velocities=np.ascontiguousarray(X[:, :, 2:4]),
    )
