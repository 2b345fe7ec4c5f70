"""Environment construction and reset on bad arguments.

* An unknown keyword is a ``ValidationError`` naming it and listing the accepted ones, for
  every environment, built directly or through ``gymnasium.make`` / ``make_vec`` /
  ``parallel_env`` / ``env``.
* A reset refused for its arguments (seed, options) leaves the environment exactly as it
  was: same episode running, same generator. Gymnasium's passive env checker (added by
  ``gymnasium.make``) breaks after a rejected *first* reset whatever the environment does;
  the unwrapped environment, and ``disable_env_checker=True``, work.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np
import pytest

import encircle
from encircle.envs import (
    EvaderEnv,
    EvaderVectorEnv,
    PursuerTeamEnv,
    PursuitParallelEnv,
    env,
    parallel_env,
)
from encircle.errors import EncircleError, UsageError, ValidationError

PAPER = encircle.Scenario.paper()
ZERO = np.zeros(2, dtype=np.float32)

COMMON = (
    "scenario",
    "family",
    "rewards",
    "max_steps",
    "terminate_on_escape",
    "length_scale",
    "render_mode",
)

BUILDERS: dict[str, tuple[Callable[..., Any], str, tuple[str, ...]]] = {
    "EvaderEnv": (EvaderEnv, "EvaderEnv", ("strategy", "strategy_options")),
    "PursuerTeamEnv": (PursuerTeamEnv, "PursuerTeamEnv", ("evader", "evader_options")),
    "make-Evader": (
        lambda **kw: gymnasium.make("encircle/Evader-v0", **kw),
        "EvaderEnv",
        ("strategy",),
    ),
    "make-PursuerTeam": (
        lambda **kw: gymnasium.make("encircle/PursuerTeam-v0", **kw),
        "PursuerTeamEnv",
        ("evader",),
    ),
    "EvaderVectorEnv": (
        lambda **kw: EvaderVectorEnv(2, **kw),
        "EvaderVectorEnv",
        ("num_envs", "strategy"),
    ),
    "make_vec-entry-point": (
        lambda **kw: gymnasium.make_vec("encircle/Evader-v0", num_envs=2, **kw),
        "EvaderVectorEnv",
        ("num_envs",),
    ),
    "make_vec-sync": (
        lambda **kw: gymnasium.make_vec(
            "encircle/Evader-v0", num_envs=2, vectorization_mode="sync", **kw
        ),
        "EvaderEnv",
        ("strategy",),
    ),
    "PursuitParallelEnv": (
        PursuitParallelEnv,
        "PursuitParallelEnv",
        ("strategy", "scripted_pursuers", "evader_options"),
    ),
    "parallel_env": (parallel_env, "PursuitParallelEnv", ("scripted_pursuers",)),
    "aec-env": (env, "PursuitParallelEnv", ("scripted_pursuers",)),
}


@pytest.mark.parametrize("key", list(BUILDERS))
def test_an_unknown_keyword_is_a_validation_error(key: str) -> None:
    build, owner, own = BUILDERS[key]
    with pytest.raises(ValidationError) as info:
        build(bogus=1)
    message = str(info.value)
    assert isinstance(info.value, EncircleError)
    assert not isinstance(info.value, TypeError)
    assert "'bogus'" in message
    assert owner in message
    accepted = message.split("accepted keywords:", 1)[1]
    for name in (*COMMON, *own):
        assert name in accepted, (name, message)
    assert "bogus" not in accepted
    assert "self" not in accepted.replace(",", " ").split()


def test_several_unknown_keywords_are_all_named() -> None:
    with pytest.raises(ValidationError, match=r"unknown keywords 'bogus', 'zz' for EvaderEnv"):
        EvaderEnv(zz=2, bogus=1)


def test_a_misspelt_keyword_is_refused_not_ignored() -> None:
    with pytest.raises(ValidationError, match="'strategy_option'"):
        EvaderEnv(strategy_option={"sectors": 5})
    # the correct spelling still works
    EvaderEnv(strategy_options={"sectors": 5}).close()


# -- rejected resets --------------------------------------------------------------------


def _state(e: EvaderEnv) -> tuple[Any, ...]:
    d = e._driver
    return (d.t, d.done, d.scenario.name, d.pursuers.copy(), d.evader.copy())


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"seed": -1}, "seed must be an integer >= 0"),
        ({"seed": 1.5}, "seed must be an integer"),
        ({"options": [1, 2]}, "options must be a dict or None"),
        (
            {"seed": 3, "options": {"scenario": PAPER.with_(pursuers=PAPER.pursuers[:4])}},
            r"options\['scenario'\] must have 5 pursuers",
        ),
        ({"seed": 3, "options": {"scenario": "no-such-scenario"}}, "unknown scenario"),
        (
            {"seed": 3, "options": {"scenario": PAPER.with_(evader=[10.0, 88.0])}},
            "starts captured",
        ),
    ],
)
def test_a_refused_reset_leaves_the_env_as_it_was(kwargs: dict[str, Any], match: str) -> None:
    e = EvaderEnv()
    e.reset(seed=0)
    e.step(ZERO)
    before = _state(e)
    rng_state = e.np_random.bit_generator.state
    with pytest.raises(EncircleError, match=match):
        e.reset(**kwargs)
    after = _state(e)
    assert after[:3] == before[:3]
    np.testing.assert_array_equal(after[3], before[3])
    np.testing.assert_array_equal(after[4], before[4])
    assert e.np_random.bit_generator.state == rng_state
    # the episode goes on exactly as an untouched twin's
    twin = EvaderEnv()
    twin.reset(seed=0)
    twin.step(ZERO)
    for _ in range(2):
        np.testing.assert_array_equal(e.step(ZERO)[0], twin.step(ZERO)[0])


def test_a_refused_first_reset_then_reset_plays_as_a_fresh_env() -> None:
    e = EvaderEnv()
    with pytest.raises(ValidationError, match="seed"):
        e.reset(seed=-1)
    with pytest.raises(UsageError, match="before reset"):
        e.step(ZERO)
    obs, _ = e.reset(seed=0)
    fresh = EvaderEnv()
    obs2, _ = fresh.reset(seed=0)
    np.testing.assert_array_equal(obs, obs2)
    np.testing.assert_array_equal(e.step(ZERO)[0], fresh.step(ZERO)[0])


def test_the_unwrapped_env_works_after_a_rejected_reset_through_make() -> None:
    wrapped = gymnasium.make("encircle/Evader-v0")
    with pytest.raises(EncircleError):
        wrapped.reset(seed=-1)
    inner = wrapped.unwrapped
    obs, _ = inner.reset(seed=0)
    obs1, reward, terminated, truncated, info = inner.step(ZERO)
    assert obs1.shape == obs.shape == (10,)
    assert info["t"] == 1 and not terminated and not truncated
    assert reward == pytest.approx(encircle.envs.Rewards().survive)


def test_disable_env_checker_works_after_a_rejected_reset() -> None:
    e = gymnasium.make("encircle/Evader-v0", disable_env_checker=True)
    with pytest.raises(EncircleError):
        e.reset(seed=-1)
    e.reset(seed=0)
    assert e.step(ZERO)[4]["t"] == 1


def test_gymnasium_env_checker_still_breaks_after_a_rejected_first_reset() -> None:
    # Gymnasium's PassiveEnvChecker marks its reset check done before calling the env;
    # when that first reset raises, its first step fails on the missing reset data
    # (gymnasium 1.4.0). If this starts passing, the workaround in
    # docs/environments.md can go.
    e = gymnasium.make("encircle/Evader-v0")
    with pytest.raises(EncircleError):
        e.reset(seed=-1)
    e.reset(seed=0)
    with pytest.raises(TypeError, match="cannot unpack non-iterable NoneType"):
        e.step(ZERO)


def test_a_failure_after_the_checks_still_ends_the_episode() -> None:
    # the strategy rejects the scenario only when it starts (no EGP for an evader outside
    # the hull): that is not an argument check, and no episode is left running
    e = EvaderEnv()
    e.reset(seed=0)
    with pytest.raises(EncircleError, match="egp-tmpc cannot start"):
        e.reset(options={"scenario": PAPER.with_(evader=[200.0, 0.0])})
    with pytest.raises(UsageError, match="after the episode ended"):
        e.step(ZERO)


def test_parallel_env_refused_reset_leaves_it_as_it_was() -> None:
    p = parallel_env(strategy="egp-tmpc", scripted_pursuers=[0, 1, 2, 3])
    p.reset(seed=0)
    p.step({a: ZERO for a in p.agents})
    t = p._driver.t
    assert p._rng is not None
    state = p._rng.bit_generator.state
    with pytest.raises(ValidationError, match=r"options\['scenario'\] must have 5 pursuers"):
        p.reset(seed=5, options={"scenario": PAPER.with_(pursuers=PAPER.pursuers[:4])})
    assert p._driver.t == t and not p._driver.done
    assert p._rng is not None
    assert p._rng.bit_generator.state == state
    p.step({a: ZERO for a in p.agents})
    assert p._driver.t == t + 1


def test_vector_env_refused_reset_leaves_it_as_it_was() -> None:
    v = EvaderVectorEnv(2)
    v.reset(seed=0)
    v.step(np.zeros((2, 2), dtype=np.float32))
    states = [r.bit_generator.state for r in v._rngs if r is not None]
    ts = [d.t for d in v.drivers]
    with pytest.raises(ValidationError, match="options must be a dict or None"):
        v.reset(seed=9, options=[1])  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match=r"options\['scenario'\] must have 5 pursuers"):
        v.reset(seed=9, options={"scenario": PAPER.with_(pursuers=PAPER.pursuers[:4])})
    assert [d.t for d in v.drivers] == ts
    assert [d.done for d in v.drivers] == [False, False]
    assert [r.bit_generator.state for r in v._rngs if r is not None] == states
    v.step(np.zeros((2, 2), dtype=np.float32))
    assert [d.t for d in v.drivers] == [t + 1 for t in ts]
