"""A strategy or evader instance plays in one open environment at a time.

An instance keeps one episode's state and every environment resets it, so two environments
sharing one would steer each other's pursuers with guardians built for another scenario.
"""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest

import encircle
import encircle.envs  # registers the ids
from encircle.envs import EvaderEnv, PursuerTeamEnv, parallel_env
from encircle.errors import ValidationError
from encircle.evaders import make_evader


def test_a_vector_of_environments_refuses_one_shared_strategy_instance() -> None:
    shared = encircle.make_strategy("egp-tmpc")
    with pytest.raises(ValidationError) as err:
        gymnasium.make_vec(
            "encircle/Evader-v0",
            num_envs=3,
            vectorization_mode="sync",
            strategy=shared,
            family="uniform",
        )
    text = str(err.value)
    assert text.startswith("strategy: this EGPTubeMPC instance already plays in another")
    assert "strategy='egp-tmpc'" in text and "\n" not in text


def test_by_name_every_environment_keeps_the_encirclement() -> None:
    """The same game as the refused one, by name: the guarantee holds in each sub-environment."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ve = gymnasium.make_vec(
            "encircle/Evader-v0",
            num_envs=3,
            vectorization_mode="sync",
            strategy="egp-tmpc",
            family="uniform",
        )
        ve.reset(seed=3)
        escapes = 0
        for _ in range(150):
            *_, info = ve.step(np.tile([1.0, -1.0], (3, 1)))
            escapes += int(np.sum(info["escaped"] & info["_escaped"]))
    assert escapes == 0


def test_a_closed_or_deleted_environment_frees_its_instance() -> None:
    shared = encircle.make_strategy("voronoi")
    a = EvaderEnv(strategy=shared)
    with pytest.raises(ValidationError, match="already plays in another open environment"):
        EvaderEnv(strategy=shared)
    a.close()
    b = EvaderEnv(strategy=shared)  # a is closed: b may play it
    b.reset(seed=0)
    # a reset of the closed environment claims it again, and b holds it now: refused,
    # and a's state is unchanged by the refusal
    with pytest.raises(ValidationError, match="already plays in another open environment"):
        a.reset(seed=1)
    del a, b
    c = EvaderEnv(strategy=shared)  # both gone
    obs, _ = c.reset(seed=0)
    assert obs.shape == c.observation_space.shape
    # one environment resetting its own instance again and again is the intended use
    for seed in range(3):
        c.reset(seed=seed)


def test_evader_instances_with_state_are_claimed_and_plain_functions_are_not() -> None:
    runner = make_evader("zigzag")
    team = PursuerTeamEnv(evader=runner)
    with pytest.raises(ValidationError, match=r"^evader: this .* instance already plays"):
        PursuerTeamEnv(evader=runner)
    with pytest.raises(ValidationError, match=r"^evader: this .* instance already plays"):
        parallel_env(evader=runner)
    team.close()
    parallel_env(evader=runner).reset(seed=0)

    def still(obs: encircle.Observation) -> np.ndarray:
        return np.zeros(2)

    envs = [PursuerTeamEnv(evader=still) for _ in range(2)]  # stateless: shared freely
    for env in envs:
        env.reset(seed=0)


def test_a_deep_copy_plays_its_own_copy() -> None:
    import copy

    env = EvaderEnv(strategy=encircle.make_strategy("egp-tmpc"))
    env.reset(seed=0)
    twin = copy.deepcopy(env)
    a = env.step(np.array([1.0, 0.0]))
    b = twin.step(np.array([1.0, 0.0]))
    np.testing.assert_array_equal(a[0], b[0])
    twin.reset(seed=5)  # its own instance: no conflict with env's
    env.reset(seed=5)
