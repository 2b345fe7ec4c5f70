"""A Gymnasium vector environment of ``encircle/Evader-v0`` on the batched engine.

:class:`EvaderVectorEnv` runs ``num_envs`` copies of :class:`~encircle.envs.EvaderEnv` (the
evader is the learner, the pursuers follow a built-in strategy) and steps the pursuit
strategy of all of them at once with :mod:`encircle.batch` (for egp-tmpc: the certified
explicit laws of all guardians in one vectorised pass). It is what
``gymnasium.make_vec("encircle/Evader-v0", num_envs=8, vectorization_mode=
"vector_entry_point")`` returns once the id is registered with
``vector_entry_point="encircle.envs.vector:EvaderVectorEnv"``.

It is the same environment as Gymnasium's ``SyncVectorEnv`` of ``EvaderEnv`` s, bit for
bit: the same observations, rewards, terminations, truncations and infos for the same
seeds and actions (tested), with

* the same seeding: ``reset(seed=k)`` seeds sub-environment ``i`` with ``k + i`` (a list
  gives one seed each, None continues each stream), each through its own
  :class:`~encircle.envs.GameDriver`, which draws the family scenario and the strategy's
  generator from it exactly as the scalar environment does;
* the same autoreset (``AutoresetMode.NEXT_STEP``): the step after an episode ends resets
  that sub-environment (its action is ignored) and returns its first observation with
  reward 0, ``terminated`` and ``truncated`` False;
* ``options={"reset_mask": mask}`` resets only the masked sub-environments, as in
  ``SyncVectorEnv``; other options go to every reset sub-environment.

Each sub-environment's scalar strategy is reset by its driver (so the start rules,
redraws and errors are the scalar environment's) and then stepped by the batch.
``render_mode`` must be None (render a single :class:`~encircle.envs.EvaderEnv` to watch).

Episodes of a scenario with sensing or actuation noise (``position_noise``,
``input_noise``) are not batched either: each steps by its own driver, whose noise draws
in :func:`encircle.simulate`'s order (see :mod:`encircle.envs.game`).

Double-integrator scenarios (``Scenario(dynamics="double-integrator")``) are not batched:
each sub-environment is stepped by its own driver (:meth:`~encircle.envs.GameDriver.step`,
the scalar environment's step through :meth:`encircle.game.Game.move_di`), so the vector
environment stays equal to ``SyncVectorEnv``; the observations are ``(4N,)`` as in
:class:`~encircle.envs.EvaderEnv`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector.utils import batch_space
from gymnasium.vector.vector_env import AutoresetMode
from numpy.typing import NDArray

from encircle._validate import as_seed
from encircle.batch._common import EpisodeConstants
from encircle.batch.engine import check_pursuer_inputs
from encircle.batch.metrics import hull_margins
from encircle.batch.strategies import BatchStrategy, make_batch_strategy
from encircle.envs.game import (
    ACTION_BOUND,
    GameDriver,
    Rewards,
    Transition,
    action_to_input,
    check_action,
    check_keywords,
    holds_bool,
)
from encircle.envs.gymnasium_envs import OBS_BOUND
from encircle.errors import ValidationError
from encircle.geometry import geom_tols
from encircle.scenario import Scenario

__all__ = ["EvaderVectorEnv", "VECTOR_ENTRY_POINT"]

#: The ``vector_entry_point`` of ``encircle/Evader-v0``.
VECTOR_ENTRY_POINT = "encircle.envs.vector:EvaderVectorEnv"

F64 = NDArray[np.float64]


class EvaderVectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` evader environments whose pursuers are stepped as one batch.

    Parameters
    ----------
    num_envs : int
        Number of sub-environments (>= 1).
    scenario, strategy_options, family, rewards, max_steps, terminate_on_escape, length_scale
        As for :class:`~encircle.envs.EvaderEnv`, shared by every sub-environment.
    strategy : str
        A registered strategy name (an instance cannot be shared by the sub-environments).
    render_mode : None
        Only None is supported.

    Raises
    ------
    ValidationError
        A bad ``num_envs``, a strategy that is not a name, a ``render_mode``, or what
        :class:`~encircle.envs.EvaderEnv` rejects.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (Gymnasium declares it so)
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": [],
    }

    def __init__(
        self,
        num_envs: int = 1,
        scenario: Scenario | str | None = None,
        *,
        strategy: str = "egp-tmpc",
        strategy_options: Mapping[str, Any] | None = None,
        family: str | None = None,
        rewards: Rewards | None = None,
        max_steps: int | None = None,
        terminate_on_escape: bool = False,
        length_scale: float | None = None,
        render_mode: str | None = None,
        **unknown: Any,
    ) -> None:
        check_keywords(type(self).__name__, EvaderVectorEnv.__init__, unknown)
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise ValidationError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if num_envs < 1:
            raise ValidationError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if not isinstance(strategy, str):
            raise ValidationError(
                f"strategy must be a registered strategy name for a vector environment, "
                f"got {strategy!r}"
            )
        if render_mode is not None:
            raise ValidationError(
                f"render_mode must be None for EvaderVectorEnv, got {render_mode!r}"
            )
        self.render_mode = None
        self.num_envs = int(num_envs)
        self._drivers = [
            GameDriver(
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
            for _ in range(self.num_envs)
        ]
        first = self._drivers[0]
        self.n_pursuers = first.n_pursuers
        self._constants = EpisodeConstants.of([d.base for d in self._drivers])
        #: None with double-integrator pursuers: every sub-environment steps by itself.
        self._batch: BatchStrategy | None = None
        if not first.double_integrator:
            self._batch = make_batch_strategy(
                strategy, self._constants, dict(strategy_options or {})
            )
        self.single_observation_space = spaces.Box(
            low=-OBS_BOUND, high=OBS_BOUND, shape=(first.obs_size,), dtype=np.float32
        )
        self.single_action_space = spaces.Box(
            -ACTION_BOUND, ACTION_BOUND, shape=(2,), dtype=np.float32
        )
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._obs = np.zeros((self.num_envs, first.obs_size), dtype=np.float32)

    # -- state ----------------------------------------------------------------------------
    @property
    def drivers(self) -> Sequence[GameDriver]:
        """The sub-environments' games (read them; stepping them directly desynchronises)."""
        return tuple(self._drivers)

    def _reset_one(self, i: int, seed: int | None, override: Scenario | None) -> dict:
        """Sub-environment ``i``'s ``EvaderEnv.reset(seed=seed, options=options)``.

        ``override`` is ``options["scenario"]`` as checked by ``GameDriver.check_options``.
        """
        if seed is not None:
            self._rngs[i] = seeding.np_random(seed)[0]
        elif self._rngs[i] is None:
            self._rngs[i] = seeding.np_random()[0]
        rng = self._rngs[i]
        assert rng is not None
        driver = self._drivers[i]
        driver.restart(rng, override)
        assert driver.strategy is not None  # every pursuer is scripted
        if self._batch is not None and not driver.noise.active:
            self._constants.set(i, driver.scenario)
            self._batch.adopt(i, driver.strategy)
        self._obs[i] = driver.relative()
        self._autoreset[i] = False
        return driver.info()

    # -- Gymnasium API --------------------------------------------------------------------
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset every sub-environment (or those of ``options["reset_mask"]``).

        Parameters
        ----------
        seed : int, list of int or None, optional
            ``k`` seeds sub-environment ``i`` with ``k + i``; a list gives each its seed;
            None continues each stream.
        options : dict, optional
            ``{"scenario": ...}`` as for :class:`~encircle.envs.EvaderEnv`, and
            ``"reset_mask"``, a boolean array of shape ``(num_envs,)``.

        Returns
        -------
        observations : ndarray, shape (num_envs, 2N), float32
        infos : dict
            Gymnasium's vector form: one array per key, with a ``"_key"`` mask.
        """
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, (list, tuple, np.ndarray)):
            seeds = [as_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]
        else:
            first = as_seed(seed, "seed")
            assert first is not None
            seeds = [first + i for i in range(self.num_envs)]
        if len(seeds) != self.num_envs:
            raise ValidationError(
                f"seed must be an int, None or {self.num_envs} seeds, got {len(seeds)} seeds"
            )
        if options is not None and not isinstance(options, Mapping):
            raise ValidationError(f"options must be a dict or None, got {options!r:.80}")
        opts = dict(options) if options is not None else None
        mask = np.ones(self.num_envs, dtype=bool)
        if opts is not None and "reset_mask" in opts:
            mask = np.asarray(opts.pop("reset_mask"))
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ValidationError(
                    f"options['reset_mask'] must be a boolean array of shape "
                    f"({self.num_envs},) with a True entry, got {mask!r}"
                )
        # every argument is checked before any sub-environment changes (the drivers share
        # their settings, so the first one checks the scenario for all)
        override = self._drivers[0].check_options(opts)
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(mask).tolist():
            info = self._reset_one(i, seeds[i], override)
            infos = self._add_info(infos, info, i)
        return self._obs.copy(), infos

    def step(
        self, actions: Any
    ) -> tuple[NDArray[np.float32], F64, NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        """Move every evader by its action while the batch moves all the pursuers.

        Parameters
        ----------
        actions : array_like, shape (num_envs, 2)
            Each sub-environment's evader action (ignored for a sub-environment being
            reset by the autoreset).

        Returns
        -------
        observations, rewards, terminations, truncations, infos
        """
        try:
            a = np.asarray(actions)
        except (TypeError, ValueError) as exc:  # ragged nesting
            raise ValidationError(
                f"actions must be numeric (real numbers) of shape ({self.num_envs}, 2), got "
                f"{actions!r:.80}"
            ) from exc
        if a.dtype.kind not in "iufO":
            raise ValidationError(
                f"actions must be numeric (real numbers), got dtype {a.dtype}: {a.tolist()!r:.80}"
            )
        if a.dtype.kind in "iuf" and holds_bool(actions):
            raise ValidationError(
                f"actions must be numeric (real numbers), got {actions!r:.80} (booleans)"
            )
        if a.shape != (self.num_envs, 2):
            raise ValidationError(
                f"actions must have shape ({self.num_envs}, 2), got shape {a.shape}"
            )
        stepping = np.flatnonzero(~self._autoreset)
        for i in stepping.tolist():
            # before anything moves: a refused step leaves every sub-environment as it was
            check_action(a[i], f"evader action of sub-environment {i}")
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        infos: dict[str, Any] = {}
        env_infos: dict[int, dict[str, Any]] = {}
        if stepping.size:
            for i, info in self._step_batch(stepping, a, rewards, terminated, truncated).items():
                env_infos[i] = info
        for i in np.flatnonzero(self._autoreset).tolist():
            env_infos[i] = self._reset_one(i, None, None)
        for i in range(self.num_envs):
            infos = self._add_info(infos, env_infos[i], i)
        self._autoreset = terminated | truncated
        return self._obs.copy(), rewards, terminated, truncated, infos

    def _step_batch(
        self,
        idx: NDArray[np.intp],
        actions: NDArray[Any],
        rewards: F64,
        terminated: NDArray[np.bool_],
        truncated: NDArray[np.bool_],
    ) -> dict[int, dict[str, Any]]:
        """``GameDriver.step(None, action)`` of the sub-environments ``idx``, batched."""
        drivers = [self._drivers[i] for i in idx.tolist()]
        for d in drivers:
            d.check_running()
        if self._batch is None:
            return self._step_each(idx, actions, rewards, terminated, truncated)
        noisy = np.array([d.noise.active for d in drivers], dtype=bool)
        if noisy.any():
            # a noisy episode steps by its own driver (the noise's draws, in simulate's order)
            each = self._step_each(idx[noisy], actions, rewards, terminated, truncated)
            if not noisy.all():
                each.update(self._step_batch(idx[~noisy], actions, rewards, terminated, truncated))
            return each
        E = np.array([d.evader for d in drivers], dtype=float)
        P = np.array([d.pursuers for d in drivers], dtype=float)
        t = np.array([d.t for d in drivers], dtype=np.intp)
        u, _ = self._batch.act(t, idx, E, P)
        up = check_pursuer_inputs(u, idx, self._constants, self.n_pursuers, self._batch.name)
        ue = np.empty((idx.size, 2))
        for r, d in enumerate(drivers):
            ai = np.asarray(actions[idx[r]])
            if ai.shape != (2,):
                raise ValidationError(f"evader action must have shape (2,), got {ai.shape}")
            ue[r] = action_to_input(ai, d.game.limits.evader)
        Pn = P + up
        En = E + ue
        diff = Pn - En[:, None, :]
        near = np.hypot(diff[..., 0], diff[..., 1]).min(axis=1)
        margins = hull_margins(Pn, En, per_state=True)
        # Game.encirclement's test, state by state (geom_tols: geom_tol's bits)
        encircled = margins >= -geom_tols(Pn, En)
        out: dict[int, dict[str, Any]] = {}
        for r, d in enumerate(drivers):
            i = int(idx[r])
            d.pursuers, d.evader = Pn[r].copy(), En[r].copy()
            d.t += 1
            captured = bool(near[r] <= d.game.capture_radius)
            enc = bool(encircled[r])
            escaped_now = d.encircled and not enc and not d.escaped
            d.escaped = d.escaped or escaped_now
            d.encircled = enc
            term = bool(captured or (escaped_now and d.terminate_on_escape))
            trunc = (not term) and d.t >= d.limit
            d.done = term or trunc
            tr = Transition(
                t=d.t,
                captured=captured,
                encircled=enc,
                escaped_now=escaped_now,
                escaped=d.escaped,
                hull_margin=float(margins[r]),
                nearest_distance=float(near[r]),
                evader_reward=d.rewards.evader_reward(captured=captured, escaped_now=escaped_now),
                terminated=term,
                truncated=trunc,
            )
            d.last = tr
            self._obs[i] = d.relative()
            rewards[i] = float(tr.evader_reward)
            terminated[i], truncated[i] = term, trunc
            out[i] = tr.info()
            if d.done:
                self._batch.finish(i)
        return out

    def _step_each(
        self,
        idx: NDArray[np.intp],
        actions: NDArray[Any],
        rewards: F64,
        terminated: NDArray[np.bool_],
        truncated: NDArray[np.bool_],
    ) -> dict[int, dict[str, Any]]:
        """``GameDriver.step(None, action)`` of the sub-environments ``idx``, one by one."""
        out: dict[int, dict[str, Any]] = {}
        for i in idx.tolist():
            d = self._drivers[i]
            ai = np.asarray(actions[i])
            if ai.shape != (2,):
                raise ValidationError(f"evader action must have shape (2,), got {ai.shape}")
            tr = d.step(None, ai)
            self._obs[i] = d.relative()
            rewards[i] = float(tr.evader_reward)
            terminated[i], truncated[i] = tr.terminated, tr.truncated
            out[i] = tr.info()
        return out

    def render(self) -> None:
        """Nothing to draw (``render_mode`` is None); see the class docstring."""
        return None
