"""PettingZoo parallel environment: the pursuers and the evader as agents.

Agents
------
``"pursuer_0" .. "pursuer_{N-1}"`` and ``"evader"``. Any subset can instead be driven by
a built-in policy: ``strategy=`` (a registered pursuit strategy or an instance) drives the
pursuers listed in ``scripted_pursuers`` (default: all of them), ``evader=`` (a registered
evader or any callable) drives the evader. **Driven agents are not agents of the
environment**: they are absent from ``possible_agents`` and ``agents``, take no actions and
get no observations or rewards. So the parallel API holds unchanged whatever is driven, and
``parallel_api_test`` passes for every configuration. At least one agent must be left.

The strategy always computes the whole team's inputs from the state (it cannot know which
of its pursuers are overridden); only the scripted rows are used. With ``"egp-tmpc"`` the
encirclement guarantee needs the guardians (``strategy.guardians`` after reset) to be
scripted; a learned guardian voids it.

Spaces and layout
-----------------
* Action of every agent: ``Box(-1, 1, (2,), float32)``, mapped into its input set (``U``
  for a pursuer, ``W`` for the evader) by :func:`~encircle.envs.action_to_input`.
* Observation of every agent: ``Box(-M, M, (2N,), float32)`` (``M`` the largest float32):
  the pursuers in the evader-centred frame, ``(x_j, y_j) = (p^j - e) / length_scale``
  (eq. rt_system), flattened as ``[x_j0, y_j0, x_j1, y_j1, ...]``. The evader sees them in
  pursuer order ``j = 0 .. N-1``; ``pursuer_i`` sees them rolled so that its own position
  comes first: ``j = i, i+1, ..., N-1, 0, ..., i-1``.
* Double-integrator pursuers (``Scenario(dynamics="double-integrator")``): every
  observation is ``Box(-M, M, (4N,), float32)``, the ``2N`` entries above followed by the
  velocities ``v^j / length_scale`` in the same (rolled) order; a pursuer's action is an
  acceleration, mapped into the acceleration set (radius ``accel_limit``) and saturated
  so that its new velocity stays within ``pursuer_speed``
  (:func:`~encircle.envs.game.saturate_accels`); the evader's is unchanged.

Rewards, termination, truncation
--------------------------------
Zero-sum, from :class:`~encircle.envs.Rewards`: the evader gets ``+survive`` per step not
captured, ``-capture`` on the capture step and ``+escape`` once, on the step that first
breaks the encirclement; every pursuer gets the negative of the evader's reward (a shared
team reward). All agents are ``terminated`` together on capture (or on the first escape
with ``terminate_on_escape``) and ``truncated`` together after ``max_steps`` steps; ``agents``
is then empty. Every agent's ``info`` holds ``t``, ``captured``, ``encircled``, ``escaped``,
``hull_margin`` and ``nearest_distance``.

Seeding
-------
``reset(seed=k)`` seeds the environment's generator (``numpy.random.default_rng(k)``);
``reset()`` continues it. Same seed and actions, same observations, bit for bit.

Use :func:`parallel_env` for the parallel API and :func:`env` for the AEC API (PettingZoo's
``parallel_to_aec`` conversion).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
from gymnasium import logger, spaces
from numpy.typing import NDArray
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from encircle._validate import as_seed
from encircle.envs.game import (
    ACTION_BOUND,
    GameDriver,
    GameViews,
    Rewards,
    check_action,
    check_keywords,
)
from encircle.envs.gymnasium_envs import OBS_BOUND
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

__all__ = ["PursuitParallelEnv", "parallel_env", "env", "EVADER", "pursuer_name"]

#: Name of the evader agent.
EVADER = "evader"


def pursuer_name(i: int) -> str:
    """Agent name of pursuer ``i``: ``"pursuer_<i>"``."""
    return f"pursuer_{i}"


class PursuitParallelEnv(GameViews, ParallelEnv):  # type: ignore[misc]
    """N pursuers and one evader, stepping simultaneously (PettingZoo parallel API).

    Parameters
    ----------
    scenario : Scenario, str or None
        The game (default: the paper's scenario), or the base of ``family``.
    strategy : str or PursuitStrategy, optional
        Drives the pursuers of ``scripted_pursuers`` (they are then not agents).
    strategy_options : mapping, optional
        Keyword options of a registered strategy.
    scripted_pursuers : sequence of int, optional
        Indices of the pursuers ``strategy`` drives (default: all, when a strategy is given).
    evader : str or callable, optional
        Drives the evader (it is then not an agent).
    evader_options : mapping, optional
        Keyword options of a registered evader.
    family : str, optional
        Draw a scenario from this family of :mod:`encircle.experiments.families` at every
        reset (draws that start captured or that the strategy rejects are redrawn).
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

    metadata: ClassVar[dict[str, Any]] = {
        "name": "encircle_pursuit_v0",
        "render_modes": list(RENDER_MODES),
        "render_fps": RENDER_FPS,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: Scenario | str | None = None,
        *,
        strategy: str | PursuitStrategy | None = None,
        strategy_options: Mapping[str, Any] | None = None,
        scripted_pursuers: Sequence[int] | None = None,
        evader: Any = None,
        evader_options: Mapping[str, Any] | None = None,
        family: str | None = None,
        rewards: Rewards | None = None,
        max_steps: int | None = None,
        terminate_on_escape: bool = False,
        length_scale: float | None = None,
        render_mode: str | None = None,
        **unknown: Any,
    ) -> None:
        check_keywords(type(self).__name__, PursuitParallelEnv.__init__, unknown)
        self.render_mode = check_render_mode(render_mode)
        self._render_window = opens_window(self.render_mode)  # False: headless fallback
        self._driver = GameDriver(
            scenario,
            family=family,
            strategy=strategy,
            strategy_options=strategy_options,
            scripted=scripted_pursuers,
            evader=evader,
            evader_options=evader_options,
            rewards=rewards,
            max_steps=max_steps,
            terminate_on_escape=terminate_on_escape,
            length_scale=length_scale,
        )
        n = self._driver.n_pursuers
        scripted = set(self._driver.scripted)
        self._controlled = [i for i in range(n) if i not in scripted]
        self._evader_controlled = evader is None
        names = [pursuer_name(i) for i in self._controlled]
        if self._evader_controlled:
            names.append(EVADER)
        if not names:
            raise ValidationError(
                "every agent is driven by a built-in policy (all pursuers scripted and an "
                "evader given): leave at least one agent to the environment's user"
            )
        self.possible_agents: list[str] = names
        self.agents: list[str] = []
        self._index = {pursuer_name(i): i for i in self._controlled}
        self._observation_spaces = {
            a: spaces.Box(
                low=-OBS_BOUND, high=OBS_BOUND, shape=(self._driver.obs_size,), dtype=np.float32
            )
            for a in names
        }
        self._action_spaces = {
            a: spaces.Box(-ACTION_BOUND, ACTION_BOUND, shape=(2,), dtype=np.float32) for a in names
        }
        self._rng: np.random.Generator | None = None
        self._renderer: Renderer | None = None
        self._closed = False

    # -- spaces -----------------------------------------------------------------------------
    def _check_agent(self, agent: str) -> None:
        if agent not in self._action_spaces:
            driven = (
                "" if agent not in self._all_names() else " (it is driven by a built-in policy)"
            )
            raise ValidationError(
                f"agent {agent!r} is not an agent of this environment{driven}; agents are "
                f"{self.possible_agents}"
            )

    def _all_names(self) -> list[str]:
        return [pursuer_name(i) for i in range(self._driver.n_pursuers)] + [EVADER]

    def observation_space(self, agent: str) -> spaces.Box:
        """The observation space of ``agent`` (the same object on every call)."""
        self._check_agent(agent)
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        """The action space of ``agent`` (the same object on every call)."""
        self._check_agent(agent)
        return self._action_spaces[agent]

    # -- parallel API -----------------------------------------------------------------------
    def _observations(self, agents: Sequence[str]) -> dict[str, NDArray[np.float32]]:
        d = self._driver
        # a pursuer sees the positions as the pursuers sense them (position noise); the
        # evader sees them exactly
        return {
            a: d.relative(self._index[a], sensed=True) if a != EVADER else d.relative()
            for a in agents
        }

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray[np.float32]], dict[str, dict[str, Any]]]:
        """Start an episode.

        Parameters
        ----------
        seed : int, optional
            An integer ``>= 0``: seeds the environment's generator; None continues it
            (fresh entropy on the first reset).
        options : dict, optional
            ``{"scenario": Scenario | name | path}`` plays that scenario in this episode
            (same number of pursuers). Other keys are ignored.

        Returns
        -------
        observations, infos : dict
            Keyed by agent.

        Raises
        ------
        ValidationError
            If ``seed`` is not None or an integer ``>= 0`` (bools and floats included), or
            ``options`` is refused (as :meth:`encircle.envs.GameDriver.check_options`);
            raised before anything changes: the environment is left as it was.
        """
        # the arguments are checked before anything changes: a refused reset leaves the
        # environment as it was
        seed = as_seed(seed, "seed")
        override = self._driver.check_options(options)
        if seed is not None or self._rng is None:
            self._rng = np.random.default_rng(seed)
        self._driver.restart(self._rng, override)
        self._closed = False
        self.agents = list(self.possible_agents)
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
        return self._observations(self.agents), {a: self._driver.info() for a in self.agents}

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[
        dict[str, NDArray[np.float32]],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        """Move every agent by its action (and the driven ones by their policies).

        Parameters
        ----------
        actions : dict
            One action per live agent, each of shape ``(2,)``.

        Returns
        -------
        observations, rewards, terminations, truncations, infos : dict
            Keyed by the agents that were live at this step.
        """
        self._driver.check_running()
        if not isinstance(actions, Mapping):
            raise ValidationError(f"actions must be a dict keyed by agent, got {actions!r}")
        live = list(self.agents)
        unknown = sorted(set(actions) - set(live))
        if unknown:
            raise ValidationError(f"actions for unknown agents {unknown}; agents are {live}")
        missing = [a for a in live if a not in actions]
        if missing:
            raise ValidationError(f"actions missing for agents {missing}")
        n = self._driver.n_pursuers
        pursuer_actions = np.zeros((n, 2))
        for name, i in self._index.items():
            pursuer_actions[i] = _action(actions[name], name)
        evader_action = _action(actions[EVADER], EVADER) if self._evader_controlled else None
        tr = self._driver.step(pursuer_actions if self._controlled else None, evader_action)
        if self._renderer is not None:
            self._renderer.record(self._driver.pursuers, self._driver.evader)
        r_e = float(tr.evader_reward)
        rewards = {a: r_e if a == EVADER else 0.0 - r_e for a in live}
        terminations = dict.fromkeys(live, tr.terminated)
        truncations = dict.fromkeys(live, tr.truncated)
        infos = {a: tr.info() for a in live}
        observations = self._observations(live)
        if tr.terminated or tr.truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def render(self) -> NDArray[np.uint8] | None:
        """An ``(H, W, 3)`` uint8 frame (``"rgb_array"``), or draw the window (``"human"``)."""
        if self.render_mode is None:
            logger.warn(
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


def _action(value: Any, agent: str) -> NDArray[np.float64]:
    return check_action(value, f"action of {agent!r}")


def parallel_env(**kwargs: Any) -> PursuitParallelEnv:
    """The parallel environment (keywords of :class:`PursuitParallelEnv`)."""
    return PursuitParallelEnv(**kwargs)


class _CheckedAEC(parallel_to_aec_wrapper):  # type: ignore[misc]
    """PettingZoo's ``parallel_to_aec`` conversion, each action checked when it is given.

    The conversion buffers the agents' actions and steps the parallel environment at the
    last one; an invalid action would be refused only then, naming an agent that can no
    longer act again, so every later step would fail until a reset. Here an action (None
    included) of a live agent is checked first (:func:`check_action`): a refused one is a
    :class:`~encircle.errors.ValidationError` naming the agent, nothing is buffered, and
    the same agent acts again.
    """

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if not (self.terminations[agent] or self.truncations[agent]):
            _action(action, agent)
        super().step(action)


def env(**kwargs: Any) -> Any:
    """The same game through PettingZoo's AEC API (``parallel_to_aec`` of :func:`parallel_env`).

    PettingZoo's conversion (its order-enforcing wrapper included), except that each
    agent's action is checked as it is given (see ``_CheckedAEC``).
    """
    return OrderEnforcingWrapper(_CheckedAEC(PursuitParallelEnv(**kwargs)))
