"""A strategy or evader instance shared by two environments: the one not reset last is refused.

An instance keeps one episode's state and every environment resets it, so two environments
sharing one would steer each other's pursuers with guardians built for another scenario
(found by a review: one instance given to ``make_vec(..., "sync")`` broke the encirclement
377 times in 300 steps of 3 sub-environments, with no error).
"""

from __future__ import annotations

import gc
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import encircle
import encircle.envs  # registers the ids
from encircle.envs import EvaderEnv, PursuerTeamEnv, parallel_env
from encircle.errors import ValidationError
from encircle.evaders import make_evader


def test_a_vector_of_environments_sharing_one_strategy_instance_refuses_to_step() -> None:
    shared = encircle.make_strategy("egp-tmpc")
    ve = gymnasium.make_vec(
        "encircle/Evader-v0",
        num_envs=3,
        vectorization_mode="sync",
        strategy=shared,
        family="uniform",
    )
    ve.reset(seed=3)
    with pytest.raises(ValidationError) as err:
        ve.step(np.tile([1.0, -1.0], (3, 1)))
    text = str(err.value)
    assert text.startswith("strategy: this EGPTubeMPC instance was reset by another environment")
    assert "strategy='egp-tmpc'" in text and "\n" not in text


def test_by_name_every_environment_keeps_the_encirclement() -> None:
    """The same game, by name: every sub-environment has its own strategy; no escape."""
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


def test_the_environment_reset_last_plays_and_the_other_is_refused_unchanged() -> None:
    shared = encircle.make_strategy("voronoi")
    a, b = EvaderEnv(strategy=shared), EvaderEnv(strategy=shared)
    a.reset(seed=0)
    a.step(np.array([1.0, 0.0]))
    b.reset(seed=1)  # b's game is the instance's now
    before = a.unwrapped._driver.pursuers.copy()  # type: ignore[attr-defined]
    with pytest.raises(ValidationError, match="was reset by another environment"):
        a.step(np.array([1.0, 0.0]))
    np.testing.assert_array_equal(a.unwrapped._driver.pursuers, before)  # type: ignore[attr-defined]
    b.step(np.array([1.0, 0.0]))  # b plays on
    a.reset(seed=2)  # a takes it back; now b is refused
    a.step(np.array([1.0, 0.0]))
    with pytest.raises(ValidationError, match="was reset by another environment"):
        b.step(np.array([1.0, 0.0]))


def test_making_environments_in_a_loop_with_one_instance_works() -> None:
    """``env = make(...)`` builds the next environment while ``env`` holds the last."""
    shared = encircle.make_strategy("voronoi")
    runner = make_evader("zigzag")
    gc.disable()  # the old environments may linger in reference cycles: no matter
    try:
        for seed in range(3):
            env = gymnasium.make("encircle/Evader-v0", strategy=shared)
            env.reset(seed=seed)
            env.step(env.action_space.sample())
        for seed in range(3):
            team = PursuerTeamEnv(evader=runner)
            team.reset(seed=seed)
            team.step(np.zeros((team.unwrapped._driver.n_pursuers, 2)))  # type: ignore[attr-defined]
        for seed in range(3):
            par = parallel_env(evader=runner)
            par.reset(seed=seed)
            par.step({agent: np.zeros(2) for agent in par.agents})
    finally:
        gc.enable()


def test_evader_instances_with_state_are_claimed_and_plain_functions_are_not() -> None:
    runner = make_evader("zigzag")
    a, b = PursuerTeamEnv(evader=runner), PursuerTeamEnv(evader=runner)
    a.reset(seed=0)
    b.reset(seed=0)
    with pytest.raises(ValidationError, match=r"^evader: this Zigzag instance was reset by"):
        a.step(np.zeros((5, 2)))

    def still(obs: encircle.Observation) -> np.ndarray:
        return np.zeros(2)

    envs = [PursuerTeamEnv(evader=still) for _ in range(2)]  # stateless: shared freely
    for env in envs:
        env.reset(seed=0)
    for env in envs:
        env.step(np.zeros((5, 2)))


def test_a_deep_copy_plays_its_own_copy() -> None:
    import copy

    env = EvaderEnv(strategy=encircle.make_strategy("egp-tmpc"))
    env.reset(seed=0)
    twin = copy.deepcopy(env)
    a = env.step(np.array([1.0, 0.0]))
    b = twin.step(np.array([1.0, 0.0]))
    np.testing.assert_array_equal(a[0], b[0])
    twin.reset(seed=5)  # its own instance: env keeps playing
    env.step(np.array([1.0, 0.0]))


def test_closing_or_dropping_the_last_resetter_does_not_free_the_other() -> None:
    """The instance still holds the closed (or deleted) environment's game."""
    shared = encircle.make_strategy("voronoi")
    a, b = EvaderEnv(strategy=shared), EvaderEnv(strategy=shared)
    a.reset(seed=0)
    b.reset(seed=1)
    b.close()
    with pytest.raises(ValidationError, match="was reset by another environment"):
        a.step(np.array([1.0, 0.0]))
    del b
    gc.collect()
    with pytest.raises(ValidationError, match="was reset by another environment"):
        a.step(np.array([1.0, 0.0]))
    a.reset(seed=2)  # a's own reset: it plays again
    a.step(np.array([1.0, 0.0]))


def test_a_strategy_built_from_a_name_and_handed_on_is_claimed_too() -> None:
    a = EvaderEnv(strategy="egp-tmpc", family="clustered")
    a.reset(seed=0)
    b = EvaderEnv(strategy=a.unwrapped._driver.strategy, family="clustered")  # type: ignore[attr-defined]
    b.reset(seed=1)
    with pytest.raises(ValidationError, match=r"^strategy: this EGPTubeMPC instance was reset"):
        a.step(np.array([1.0, 0.0]))
    b.step(np.array([1.0, 0.0]))
    a.reset(seed=0)  # a builds a new strategy from its name: it plays again, b's is untouched
    a.step(np.array([1.0, 0.0]))
    b.step(np.array([1.0, 0.0]))


def test_a_deep_copy_of_the_refused_environment_is_refused_too() -> None:
    import copy

    shared = encircle.make_strategy("egp-tmpc")
    a = EvaderEnv(strategy=shared, family="clustered")
    b = EvaderEnv(strategy=shared, family="clustered")
    a.reset(seed=0)
    b.reset(seed=1)
    twin = copy.deepcopy(a)  # its copy of the instance holds b's game
    with pytest.raises(ValidationError, match="was reset by another environment"):
        twin.step(np.array([1.0, 0.0]))
    ok = copy.deepcopy(b)  # b's own game: its copy plays
    ok.step(np.array([1.0, 0.0]))


def test_pickled_environments_keep_their_own_claims_in_another_process(tmp_path: Path) -> None:
    """Tokens are random: a driver unpickled in a fresh process never shares one by chance."""
    import pickle
    import subprocess
    import sys

    env = EvaderEnv(strategy=encircle.make_strategy("voronoi"))
    env.reset(seed=0)
    blob = tmp_path / "env.pkl"
    blob.write_bytes(pickle.dumps(env))
    script = f"""
import pickle, numpy as np
import encircle.envs
from encircle.envs import EvaderEnv
from encircle.errors import ValidationError
a = pickle.loads(open({str(blob)!r}, "rb").read())
d = EvaderEnv(strategy=a.unwrapped._driver.strategy_spec)
a.reset(seed=0)
d.reset(seed=1)
try:
    a.step(np.array([1.0, 0.0]))
except ValidationError:
    print("refused")
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert out.stdout.strip() == "refused", out.stderr
