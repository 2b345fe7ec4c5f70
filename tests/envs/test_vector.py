"""The batched vector environment equals Gymnasium's SyncVectorEnv of EvaderEnv, bit for bit.

``EvaderVectorEnv`` is reached the way users reach it, ``gymnasium.make_vec(...,
vectorization_mode="vector_entry_point")``, through an id registered here with the
``vector_entry_point`` the package's ``encircle/Evader-v0`` is meant to carry (the same
entry points; a separate id so the test does not depend on the registry's state). It is
compared with ``make_vec(..., vectorization_mode="sync")`` of the scalar environment:
same seeds, same actions, so the same observations, rewards, terminations, truncations
and infos at every step, across autoresets. Gymnasium ships no checker for vector
environments; the checks of ``gymnasium.utils.env_checker`` that apply to one are
repeated on it (spaces, reset and step return types, seeding determinism, returned data
not reused).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector.utils import batch_space
from gymnasium.vector.vector_env import AutoresetMode

import encircle.envs  # noqa: F401  (registers encircle/Evader-v0)
from encircle.envs.vector import VECTOR_ENTRY_POINT, EvaderVectorEnv
from encircle.errors import ValidationError
from encircle.scenario import Scenario

TEST_ID = "encircle-test/EvaderVector-v0"

if TEST_ID not in gymnasium.registry:
    gymnasium.register(
        id=TEST_ID,
        entry_point="encircle.envs.gymnasium_envs:EvaderEnv",
        vector_entry_point=VECTOR_ENTRY_POINT,
    )

CASES: list[dict[str, Any]] = [
    {"max_steps": 15},
    {"strategy": "voronoi", "family": "uniform", "max_steps": 15},
    {"strategy": "direct-charge", "scenario": "paper-norm2", "max_steps": 12},
    {"family": "ring", "terminate_on_escape": True, "max_steps": 15},
    {"strategy": "egp-tmpc-paper", "family": "clustered", "max_steps": 12},
    # sensing and actuation noise: not batched, each sub-environment steps by itself
    {
        "scenario": Scenario.paper().with_(position_noise=0.01, input_noise=0.02),
        "strategy": "voronoi",
        "max_steps": 15,
    },
    # double-integrator pursuers: not batched, each sub-environment steps by itself
    {
        "scenario": Scenario.paper().with_(
            dynamics="double-integrator", accel_limit=0.3, pursuer_speed=1.2
        ),
        "max_steps": 15,
    },
]


def _pair(num_envs: int, kwargs: dict[str, Any]) -> tuple[Any, Any]:
    batched = gymnasium.make_vec(
        TEST_ID, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs
    )
    sync = gymnasium.make_vec(TEST_ID, num_envs=num_envs, vectorization_mode="sync", **kwargs)
    return batched, sync


def _same_infos(a: dict[str, Any], b: dict[str, Any]) -> None:
    assert sorted(a) == sorted(b)
    for key in a:
        assert a[key].dtype == b[key].dtype, key
        assert a[key].tobytes() == b[key].tobytes(), key


@pytest.mark.slow
@pytest.mark.parametrize("kwargs", CASES)
def test_equals_sync_vector_env(kwargs: dict[str, Any]) -> None:
    n = 3
    batched, sync = _pair(n, kwargs)
    assert isinstance(batched.unwrapped, EvaderVectorEnv)
    rng = np.random.default_rng(5)
    obs_a, info_a = batched.reset(seed=42)
    obs_b, info_b = sync.reset(seed=42)
    assert obs_a.tobytes() == obs_b.tobytes()
    _same_infos(info_a, info_b)
    ended = 0
    for step in range(36):
        actions = rng.uniform(-1.2, 1.2, size=(n, 2)).astype(np.float32)
        if step == 20:  # a partial reset in the middle, with new seeds
            mask = np.array([True, False, True])
            obs_a, info_a = batched.reset(seed=[7, None, 9], options={"reset_mask": mask})
            obs_b, info_b = sync.reset(seed=[7, None, 9], options={"reset_mask": mask.copy()})
            assert obs_a.tobytes() == obs_b.tobytes()
            _same_infos(info_a, info_b)
        out_a = batched.step(actions)
        out_b = sync.step(actions)
        for x, y in zip(out_a[:4], out_b[:4], strict=True):
            assert x.dtype == y.dtype
            assert x.tobytes() == y.tobytes()
        _same_infos(out_a[4], out_b[4])
        ended += int(np.sum(out_a[2] | out_a[3]))
    assert ended > 0  # the autoreset was exercised
    batched.close()
    sync.close()


def test_spaces_and_metadata() -> None:
    env = gymnasium.make_vec(TEST_ID, num_envs=4, vectorization_mode="vector_entry_point")
    single = gymnasium.make(TEST_ID)
    assert env.num_envs == 4
    assert env.single_observation_space == single.observation_space
    assert env.single_action_space == single.action_space
    assert env.observation_space == batch_space(single.observation_space, 4)
    assert env.action_space == batch_space(single.action_space, 4)
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = env.reset(seed=0)
    assert isinstance(info, dict)
    assert obs in env.observation_space
    for _ in range(5):
        obs, rew, term, trunc, info = env.step(env.action_space.sample())
        assert obs in env.observation_space
        assert rew.shape == term.shape == trunc.shape == (4,)
        assert rew.dtype == np.float64 and term.dtype == trunc.dtype == np.bool_
        assert isinstance(info, dict)
    env.close()
    single.close()


def test_seeding_is_deterministic_and_data_is_not_reused() -> None:
    a = gymnasium.make_vec(TEST_ID, num_envs=2, vectorization_mode="vector_entry_point")
    b = gymnasium.make_vec(TEST_ID, num_envs=2, vectorization_mode="vector_entry_point")
    kwargs = {"family": "uniform", "strategy": "voronoi"}
    c = gymnasium.make_vec(TEST_ID, num_envs=2, vectorization_mode="vector_entry_point", **kwargs)
    d = gymnasium.make_vec(TEST_ID, num_envs=2, vectorization_mode="vector_entry_point", **kwargs)
    for x, y in ((a, b), (c, d)):
        ox, ix = x.reset(seed=123)
        oy, iy = y.reset(seed=123)
        assert data_equivalence(ox, oy) and data_equivalence(ix, iy)
        actions = np.full((2, 2), 0.5, dtype=np.float32)
        sx, sy = x.step(actions), y.step(actions)
        assert data_equivalence(sx, sy)
        again = x.step(actions)
        assert again[0] is not sx[0]  # a fresh array every call
        assert not np.shares_memory(again[0], sx[0])
    c2 = c.reset(seed=124)[0]
    assert not data_equivalence(c2, c.reset(seed=123)[0])  # the seed matters with a family


def test_rejects_bad_arguments() -> None:
    with pytest.raises(ValidationError, match="num_envs"):
        EvaderVectorEnv(0)
    with pytest.raises(ValidationError, match="strategy"):
        EvaderVectorEnv(2, strategy=object())  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="render_mode"):
        EvaderVectorEnv(2, render_mode="rgb_array")
    env = EvaderVectorEnv(2, max_steps=5)
    env.reset(seed=0)
    with pytest.raises(ValidationError, match="actions must have shape"):
        env.step(np.zeros(2))
    with pytest.raises(ValidationError, match="reset_mask"):
        env.reset(options={"reset_mask": np.zeros(2, dtype=bool)})
    with pytest.raises(ValidationError, match="seeds"):
        env.reset(seed=[1, 2, 3])
    for bad in (1.5, [1.5, 2], [-1, 2], True, "x", [0, True]):
        with pytest.raises(ValidationError, match=r"seed(\[\d\])? must be an integer >= 0"):
            env.reset(seed=bad)  # type: ignore[arg-type]
