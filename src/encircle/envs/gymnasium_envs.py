"""Gymnasium single-agent environments: the evader, or the pursuer team, against a built-in side.

Registered ids (at import of :mod:`encircle.envs`)
--------------------------------------------------
``"encircle/Evader-v0"`` -> :class:`EvaderEnv`
    The agent is the evader; the pursuers follow a built-in strategy (default
    ``"egp-tmpc"``, Algorithm 2, whose encirclement guarantee an agent can test).
``"encircle/PursuerTeam-v0"`` -> :class:`PursuerTeamEnv`
    The agent moves all ``N`` pursuers; the evader follows a built-in policy (default
    ``"widest-gap"``).

Both take the same keywords for the game: ``scenario`` (default the paper's, Sec. V-B),
``family`` (draw a new scenario at every reset), ``rewards``, ``max_steps``,
``terminate_on_escape``, ``length_scale`` and ``render_mode``. See the environment
reference (``docs/environments.md``) for the full semantics; in short:

Spaces
------
* Action of one agent: ``Box(-1, 1, (2,), float32)``, mapped into the agent's input set by
  :func:`~encircle.envs.action_to_input` (``u = r a`` for the box norm; the
  direction-preserving square-to-disk map ``u = r a ||a||_inf / ||a||_2`` for the
  Euclidean norm). The team's action is ``Box(-1, 1, (2N,), float32)``, entries
  ``2i, 2i+1`` for pursuer ``i`` (an ``(N, 2)`` array is accepted too). Out-of-range
  components are clipped, non-finite ones are an error.
* Observation: ``Box(-M, M, (2N,), float32)`` with ``M`` the largest float32:
  ``[x_0, y_0, x_1, y_1, ..., x_{N-1}, y_{N-1}]`` with ``(x_i, y_i) = (p^i - e) /
  length_scale``, the pursuers in the evader-centred frame of eq. (rt_system), in pursuer
  order (``obs.reshape(N, 2)`` gives one row per pursuer). Positions are unbounded in
  principle; in an episode ``|(x_i, y_i)|_inf <= (|p_0^i - e_0|_inf + t (u_p + u_e)) /
  length_scale``.
* Double-integrator pursuers (``Scenario(dynamics="double-integrator")``): the
  observation is ``Box(-M, M, (4N,), float32)``, the ``2N`` entries above followed by the
  pursuers' velocities in the same order and scale, ``v^i / length_scale``; the team's
  action is an **acceleration**, mapped into the acceleration set (radius
  ``accel_limit``, the scenario's norm) and saturated so that the new velocity stays
  within ``pursuer_speed`` (:func:`~encircle.envs.game.saturate_accels`). The step is
  :meth:`encircle.game.Game.move_di`, as in :func:`encircle.simulate`.

Episode
-------
Moves are simultaneous (as in :func:`encircle.simulate`). ``terminated`` on capture
(Definition 2: some ``||p^i - e||_2 <= r_c``), or when the encirclement is first broken if
``terminate_on_escape``; ``truncated`` when ``max_steps`` steps have been played.
Rewards (:class:`~encircle.envs.Rewards`, evader's side; the pursuers get the negative):
``+survive`` per step not captured, ``-capture`` on the capture step, ``+escape`` once,
on the step that first breaks the encirclement. ``info`` holds ``t``, ``captured``,
``encircled``, ``escaped`` (broken at some step so far), ``hull_margin`` and
``nearest_distance`` (plain Python scalars).

Seeding
-------
``reset(seed=k)`` seeds the environment's generator (Gymnasium's ``np_random``); from it
the reset draws the family scenario (if any) and the seeds of the built-in side's
generator. Same seed and same actions, same observations, bit for bit; ``reset()`` without
a seed continues the stream.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, SupportsFloat

import gymnasium
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from encircle._validate import as_seed
from encircle.envs.game import (
    ACTION_BOUND,
    GameDriver,
    GameViews,
    Rewards,
    check_keywords,
    real_array,
)
from encircle.envs.render import (
    RENDER_FPS,
    RENDER_MODES,
    Renderer,
    check_render_mode,
    opens_window,
)
from encircle.errors import UsageError, ValidationError
from encircle.scenario import Scenario
from encircle.strategies import PursuitStrategy

__all__ = ["EvaderEnv", "PursuerTeamEnv", "OBS_BOUND"]

#: Bound of the observation boxes: the largest float32 (the usual stand-in for
#: "unbounded" that keeps Box bounds finite).
OBS_BOUND = float(np.finfo(np.float32).max)

ObsT = NDArray[Any]
ActT = NDArray[Any]


def _obs_space(size: int) -> spaces.Box:
    return spaces.Box(low=-OBS_BOUND, high=OBS_BOUND, shape=(size,), dtype=np.float32)


class _PursuitEnv(GameViews, gymnasium.Env[ObsT, ActT]):
    """What the two single-agent environments share: reset, rendering, state access."""

    metadata: dict[str, Any] = {  # noqa: RUF012 (Gymnasium declares it so)
        "render_modes": list(RENDER_MODES),
        "render_fps": RENDER_FPS,
    }

    def __init__(self, driver: GameDriver, render_mode: str | None) -> None:
        self.render_mode = check_render_mode(render_mode)
        self._render_window = opens_window(self.render_mode)  # False: headless fallback
        self._driver = driver
        self._renderer: Renderer | None = None
        self._closed = False
        self.observation_space = _obs_space(driver.obs_size)

    # -- Gymnasium API --------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[ObsT, dict[str, Any]]:
        """Start an episode.

        Parameters
        ----------
        seed : int, optional
            An integer ``>= 0`` (else a ValidationError naming ``seed``): seeds the
            environment's generator; None continues its stream (or draws fresh entropy on
            the first reset).
        options : dict, optional
            ``{"scenario": Scenario | name | path}`` plays that scenario in this episode
            (same number of pursuers). Other keys are ignored.

        Returns
        -------
        observation : ndarray, shape (2N,) (or (4N,) with double-integrator pursuers)
        info : dict

        Raises
        ------
        ValidationError
            A bad ``seed`` or ``options`` (an ``options["scenario"]`` that cannot be played
            here), before anything changes: the environment is left as it was.
        """
        # the arguments are checked before anything changes: a refused reset leaves the
        # environment as it was (see docs/environments.md for Gymnasium's env checker)
        seed = as_seed(seed, "seed")
        override = self._driver.check_options(options)
        super().reset(seed=seed)
        self._driver.restart(self.np_random, override)
        self._closed = False
        if self.render_mode is not None and self._renderer is None:
            self._renderer = Renderer(
                self.render_mode, self._driver.n_pursuers, window=self._render_window
            )
        if self._renderer is not None:
            self._renderer.reset(
                self._driver.pursuers, self._driver.evader, self.scenario.capture_radius
            )
        if self.render_mode == "human":
            self.render()
        return self._observe(), self._driver.info()

    def _observe(self) -> ObsT:
        return self._driver.relative()

    def _after_step(self) -> None:
        if self._renderer is not None:
            self._renderer.record(self._driver.pursuers, self._driver.evader)
        if self.render_mode == "human":
            self.render()

    def render(self) -> NDArray[np.uint8] | None:
        """An ``(H, W, 3)`` uint8 frame (``"rgb_array"``), or draw the window (``"human"``).

        With ``render_mode=None`` nothing is drawn and None is returned (with Gymnasium's
        warning).
        """
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() called without a render_mode; pass render_mode='rgb_array' "
                "(or 'human') to the environment"
            )
            return None
        if self._renderer is None:
            if self._closed:
                raise UsageError(
                    "render() called after close(); reset() the environment to render again"
                )
            raise UsageError("render() called before reset()")
        return self._renderer.render(self._driver.status())

    def close(self) -> None:
        """Release the renderer (idempotent); a later :meth:`reset` opens a new one."""
        self._closed = True
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class EvaderEnv(_PursuitEnv):
    """The evader as the agent, against a built-in pursuit strategy.

    Parameters
    ----------
    scenario : Scenario, str or None
        The game (default: the paper's scenario), or the base of ``family``.
    strategy : str or PursuitStrategy
        The pursuers' strategy: a registered name (``encircle.STRATEGIES.names()``) or an
        instance (reset at every episode; shared with another environment, only the one
        reset last may step: :meth:`encircle.envs.GameDriver.check_owner`). Default
        ``"egp-tmpc"``.
    strategy_options : mapping, optional
        Keyword options of a registered strategy (e.g. ``{"sectors": 5}``).
    family : str, optional
        Draw a scenario from this family of :mod:`encircle.experiments.families` at every
        reset (with the base scenario's number of pursuers, speed ratio and norm); draws
        that start captured or that the strategy rejects (no EGP) are redrawn.
    rewards : Rewards, optional
        Reward weights (default :class:`~encircle.envs.Rewards`).
    max_steps : int, optional
        Step limit (default: the scenario's ``max_steps``).
    terminate_on_escape : bool
        Also terminate when the encirclement is first broken.
    length_scale : float, optional
        Divides the positions in observations (default: the base scenario's largest
        initial evader-pursuer distance).
    render_mode : {None, "rgb_array", "human"}
        See :mod:`encircle.envs.render`.
    """

    def __init__(
        self,
        scenario: Scenario | str | None = None,
        *,
        strategy: str | PursuitStrategy = "egp-tmpc",
        strategy_options: Mapping[str, Any] | None = None,
        family: str | None = None,
        rewards: Rewards | None = None,
        max_steps: int | None = None,
        terminate_on_escape: bool = False,
        length_scale: float | None = None,
        render_mode: str | None = None,
        **unknown: Any,
    ) -> None:
        check_keywords(type(self).__name__, EvaderEnv.__init__, unknown)
        driver = GameDriver(
            scenario,
            family=family,
            strategy=strategy,
            strategy_options=strategy_options,
            scripted=None,
            evader=None,
            evader_options=None,
            rewards=rewards,
            max_steps=max_steps,
            terminate_on_escape=terminate_on_escape,
            length_scale=length_scale,
        )
        super().__init__(driver, render_mode)
        self.action_space = spaces.Box(-ACTION_BOUND, ACTION_BOUND, shape=(2,), dtype=np.float32)

    def step(self, action: ActT) -> tuple[ObsT, SupportsFloat, bool, bool, dict[str, Any]]:
        """Move the evader by ``action`` while the strategy moves the pursuers.

        Returns
        -------
        observation, reward, terminated, truncated, info
            ``reward`` is the evader's (see :class:`~encircle.envs.Rewards`).
        """
        tr = self._driver.step(None, action)
        self._after_step()
        return self._observe(), float(tr.evader_reward), tr.terminated, tr.truncated, tr.info()


class PursuerTeamEnv(_PursuitEnv):
    """The whole pursuer team as one agent, against a built-in evader.

    Parameters
    ----------
    scenario : Scenario, str or None
        The game (default: the paper's scenario), or the base of ``family``.
    evader : str or callable
        The evader: a registered name (``encircle.EVADERS.names()``) or any callable
        ``observation -> (2,)`` (projected onto ``W``). Default ``"widest-gap"``.
    evader_options : mapping, optional
        Keyword options of a registered evader (e.g. ``{"heading": 0.0}``).
    family, rewards, max_steps, terminate_on_escape, length_scale, render_mode
        As for :class:`EvaderEnv`.
    """

    def __init__(
        self,
        scenario: Scenario | str | None = None,
        *,
        evader: Any = "widest-gap",
        evader_options: Mapping[str, Any] | None = None,
        family: str | None = None,
        rewards: Rewards | None = None,
        max_steps: int | None = None,
        terminate_on_escape: bool = False,
        length_scale: float | None = None,
        render_mode: str | None = None,
        **unknown: Any,
    ) -> None:
        check_keywords(type(self).__name__, PursuerTeamEnv.__init__, unknown)
        driver = GameDriver(
            scenario,
            family=family,
            strategy=None,
            strategy_options=None,
            scripted=None,
            evader=evader,
            evader_options=evader_options,
            rewards=rewards,
            max_steps=max_steps,
            terminate_on_escape=terminate_on_escape,
            length_scale=length_scale,
        )
        super().__init__(driver, render_mode)
        n = driver.n_pursuers
        self.action_space = spaces.Box(
            -ACTION_BOUND, ACTION_BOUND, shape=(2 * n,), dtype=np.float32
        )

    def _observe(self) -> ObsT:
        # the pursuers' view: the positions as they sense them (position noise)
        return self._driver.relative(sensed=True)

    def step(self, action: ActT) -> tuple[ObsT, SupportsFloat, bool, bool, dict[str, Any]]:
        """Move the pursuers by ``action`` (entries ``2i, 2i+1`` for pursuer ``i``).

        Returns
        -------
        observation, reward, terminated, truncated, info
            ``reward`` is the team's: minus the evader's (see :class:`~encircle.envs.Rewards`).
        """
        a = real_array(action, "action")
        n = self._driver.n_pursuers
        if a.shape not in ((2 * n,), (n, 2)):
            raise ValidationError(
                f"action must have shape ({2 * n},) (or ({n}, 2)), got shape {a.shape}"
            )
        a = a.reshape(n, 2)
        tr = self._driver.step(a, None)
        self._after_step()
        return (
            self._observe(),
            0.0 - float(tr.evader_reward),
            tr.terminated,
            tr.truncated,
            tr.info(),
        )
