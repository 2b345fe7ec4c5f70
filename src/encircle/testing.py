"""Conformance checks for third-party strategies and evaders (Gymnasium's ``check_env``).

Run them on your own component before you trust a sweep with it::

    from encircle.testing import check_strategy, check_evader
    check_strategy(MyStrategy)           # a class, a factory or a registered name
    check_evader("widest-gap")

Each check plays a few steps of real games (the paper's scenario in both norms, unless
you pass scenarios) through the one game step of :mod:`encircle.game`, and raises
:class:`~encircle.errors.ConformanceError` naming the first contract it finds broken:

* **strategies** -- :class:`~encircle.strategies.PursuitStrategy` subclass; ``act`` returns
  ``(N, 2)`` finite inputs inside ``U`` (rounding tolerance only; on a double-integrator
  scenario: accelerations inside the acceleration set that keep every velocity inside
  ``pursuer_speed``, :meth:`encircle.game.Game.pursuer_accels`); the same seed gives the
  same inputs bit for bit (two fresh instances); ``info()`` is JSON-serialisable;
  ``solver_failures`` is an int >= 0; a copy (``copy.deepcopy`` and ``pickle``) taken
  after ``reset`` acts exactly as the original (planning and tree-search clients copy
  their environments); the observation it is given stays unchanged.
* **evaders** -- callable on an :class:`~encircle.observation.Observation`; returns two
  finite numbers (any length: the game projects onto ``W``); ``reset(observation, limits,
  rng)``, when present, is honoured, and the same seed gives the same inputs; copies act
  as the original.
"""

from __future__ import annotations

import copy
import inspect
import json
import pickle
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from encircle.errors import ConformanceError, EncircleError
from encircle.evaders import make_evader
from encircle.game import Game
from encircle.scenario import Scenario
from encircle.strategies import PursuitStrategy, make_strategy

__all__ = ["check_strategy", "check_evader", "DEFAULT_STEPS"]

#: Steps played per scenario by each check.
DEFAULT_STEPS = 12


def _scenarios(scenarios: Sequence[Scenario] | None) -> list[Scenario]:
    if scenarios is None:
        return [Scenario.paper("inf"), Scenario.paper("2")]
    out = list(scenarios)
    if not out or not all(isinstance(s, Scenario) for s in out):
        raise ConformanceError("scenarios must be a non-empty sequence of Scenario")
    return out


def _factory(spec: Any, make: Callable[..., Any]) -> Callable[[Scenario], Any]:
    if isinstance(spec, str):
        return lambda sc: make(spec, sc) if make is make_strategy else make(spec)
    if callable(spec):
        if not isinstance(spec, type) and _needs_an_argument(spec):
            return lambda sc: spec  # a policy itself (observation -> input): checked as it is
        return lambda sc: spec()
    raise ConformanceError(
        f"expected a registered name, a class, a factory or a policy, got {spec!r}"
    )


def _needs_an_argument(fn: Callable[..., Any]) -> bool:
    """Whether ``fn`` cannot be called without arguments (a policy, not a factory)."""
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):  # pragma: no cover - builtins without a signature
        return False
    return any(
        p.default is inspect.Parameter.empty
        and p.kind in (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
        for p in sig.parameters.values()
    )


def _observe(game: Game, t: int, E: Any, X: Any) -> Any:
    """The observation of state ``X`` (positions, or ``(p, v)`` rows for double integrators)."""
    if game.double_integrator:
        return game.observe(t, E, X[:, 0:2], X[:, 2:4])
    return game.observe(t, E, X)


def _inputs(game: Game, u: Any, X: Any, who: str) -> NDArray[np.float64]:
    if game.double_integrator:
        return game.pursuer_accels(u, X[:, 2:4], who)
    return game.pursuer_inputs(u, who)


def _move(game: Game, X: Any, E: Any, up: Any, ue: Any) -> tuple[Any, Any]:
    if game.double_integrator:
        return game.move_di(X, E, up, ue)
    return game.move(X, E, up, ue)


def _captured(game: Game, X: Any, E: Any) -> bool:
    return game.captured(X[:, 0:2] if game.double_integrator else X, E)


def _play(
    sc: Scenario, strategy: PursuitStrategy, evader: Any, seed: int, steps: int
) -> tuple[list[NDArray[np.float64]], list[NDArray[np.float64]], Any, Any]:
    """Inputs of both sides over ``steps`` steps; also the objects after ``steps // 2``."""
    game = Game(sc)
    rs, re = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
    P, E = game.initial_pursuer_state(), np.array(sc.evader)
    obs = _observe(game, 0, E, P)
    strategy.reset(obs, game.limits, rs)
    reset = getattr(evader, "reset", None)
    if callable(reset):
        reset(obs, game.limits, re)
    ups: list[NDArray[np.float64]] = []
    ues: list[NDArray[np.float64]] = []
    mid: Any = None
    for t in range(steps):
        if t == steps // 2:
            try:
                mid = (copy.deepcopy(strategy), copy.deepcopy(evader), P.copy(), E.copy(), t)
            except Exception as exc:  # anything deepcopy raises is the finding
                raise ConformanceError(
                    f"step {t}: cannot copy (deepcopy / pickle) after reset: {exc}"
                ) from exc
        obs = _observe(game, t, E, P)
        before = (obs.pursuers.copy(), obs.evader.copy())
        up = _inputs(game, strategy.act(obs), P, getattr(strategy, "name", "strategy"))
        ue = game.evader_input(evader(obs), getattr(evader, "name", "evader"))
        if not (np.array_equal(before[0], obs.pursuers) and np.array_equal(before[1], obs.evader)):
            raise ConformanceError(f"step {t}: the observation changed while being acted on")
        ups.append(up)
        ues.append(ue)
        P, E = _move(game, P, E, up, ue)
        if _captured(game, P, E):
            break
    return ups, ues, mid, (P, E)


def _replay(
    sc: Scenario, strategy: Any, evader: Any, P: Any, E: Any, t0: int, steps: int
) -> tuple[list[NDArray[np.float64]], list[NDArray[np.float64]]]:
    game = Game(sc)
    ups, ues = [], []
    for t in range(t0, steps):
        obs = _observe(game, t, E, P)
        up = _inputs(game, strategy.act(obs), P, "copy")
        ue = game.evader_input(evader(obs), "copy")
        ups.append(up)
        ues.append(ue)
        P, E = _move(game, P, E, up, ue)
        if _captured(game, P, E):
            break
    return ups, ues


def _same(a: list[NDArray[np.float64]], b: list[NDArray[np.float64]]) -> bool:
    return len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def check_strategy(
    strategy: str | Callable[[], PursuitStrategy],
    *,
    scenarios: Sequence[Scenario] | None = None,
    evader: str = "widest-gap",
    steps: int = DEFAULT_STEPS,
    seed: int = 0,
) -> None:
    """Check that a pursuit strategy keeps the contract (module docstring).

    Parameters
    ----------
    strategy : str or callable
        A registered name, or a class / zero-argument factory of fresh instances.
    scenarios : sequence of Scenario, optional
        Games to play (default: the paper's scenario in both norms).
    evader : str
        The registered evader to play against.
    steps : int
        Steps per game (the copy check starts halfway).
    seed : int
        Seed of the games.

    Raises
    ------
    ConformanceError
        The first broken contract, with the scenario and step.
    """
    make = _factory(strategy, make_strategy)
    for sc in _scenarios(scenarios):
        where = f"scenario {sc.name!r}"
        first = make(sc)
        if not isinstance(first, PursuitStrategy):
            raise ConformanceError(
                f"{where}: {type(first).__name__} is not a PursuitStrategy subclass"
            )
        try:
            ups, _ues, mid, _ = _play(sc, first, make_evader(evader), seed, steps)
            again = _play(sc, make(sc), make_evader(evader), seed, steps)
        except EncircleError as exc:
            raise ConformanceError(f"{where}: {exc}") from exc
        if not _same(ups, again[0]):
            raise ConformanceError(f"{where}: the same seed gave different inputs")
        try:
            json.dumps(first.info())
        except (TypeError, ValueError) as exc:
            raise ConformanceError(f"{where}: info() is not JSON-serialisable: {exc}") from exc
        fails = first.solver_failures
        if isinstance(fails, bool) or not isinstance(fails, int) or fails < 0:
            raise ConformanceError(f"{where}: solver_failures must be an int >= 0, got {fails!r}")
        if mid is not None:
            s_copy, e_copy, P, E, t0 = mid
            try:
                pickled = pickle.loads(pickle.dumps(s_copy))
            except Exception as exc:  # anything pickle raises is the finding
                raise ConformanceError(f"{where}: cannot pickle after reset: {exc}") from exc
            for label, clone in (("deepcopy", s_copy), ("pickle", pickled)):
                ev = copy.deepcopy(e_copy)
                rest, _ = _replay(sc, clone, ev, P, E, t0, steps)
                if not _same(rest, ups[t0 : t0 + len(rest)]):
                    raise ConformanceError(f"{where}: a {label} made at step {t0} acts differently")


def check_evader(
    evader: str | Callable[[], Any],
    *,
    scenarios: Sequence[Scenario] | None = None,
    strategy: str = "direct-charge",
    steps: int = DEFAULT_STEPS,
    seed: int = 0,
) -> None:
    """Check that an evader keeps the contract (module docstring).

    Parameters
    ----------
    evader : str or callable
        A registered name, a class / zero-argument factory of fresh evaders, or an evader
        itself (a callable ``observation -> (2,) input``, as :func:`encircle.simulate`
        takes it; one that needs an argument is taken to be the policy, not a factory).
    scenarios : sequence of Scenario, optional
        Games to play (default: the paper's scenario in both norms).
    strategy : str
        The registered pursuit strategy to play against.
    steps, seed : int
        Steps per game and seed.

    Raises
    ------
    ConformanceError
        The first broken contract, with the scenario and step.
    """
    make = _factory(evader, make_evader)
    for sc in _scenarios(scenarios):
        where = f"scenario {sc.name!r}"
        first = make(sc)
        if not callable(first):
            raise ConformanceError(f"{where}: {type(first).__name__} is not callable")
        try:
            _ups, ues, mid, _ = _play(sc, make_strategy(strategy, sc), first, seed, steps)
            again = _play(sc, make_strategy(strategy, sc), make(sc), seed, steps)
        except EncircleError as exc:
            raise ConformanceError(f"{where}: {exc}") from exc
        if not _same(ues, again[1]):
            raise ConformanceError(f"{where}: the same seed gave different inputs")
        if mid is not None:
            s_copy, e_copy, P, E, t0 = mid
            _, rest = _replay(sc, s_copy, e_copy, P, E, t0, steps)
            if not _same(rest, ues[t0 : t0 + len(rest)]):
                raise ConformanceError(f"{where}: a deepcopy made at step {t0} acts differently")
