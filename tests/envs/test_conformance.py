"""The libraries' own conformance suites, unmodified, over every environment we ship.

Gymnasium's ``check_env`` and PettingZoo's ``parallel_api_test``, ``parallel_seed_test``,
``api_test`` and ``seed_test`` are called as the libraries ship them. On top of passing,
each run must emit no warning at all (the checkers report most problems as warnings); the
only exception is PettingZoo's naming recommendation for the agent ``"evader"`` (it would
like ``"<descriptor>_<number>"``), which only the AEC ``api_test`` checks.
"""

from __future__ import annotations

import subprocess
import sys
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import gymnasium
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, seed_test

import encircle.envs as envs
from encircle.envs import ENV_IDS, PursuitParallelEnv, env, parallel_env
from encircle.scenario import Scenario

# double-integrator pursuers (issue 15): velocities in the observation, accelerations as actions
DI = Scenario.paper().with_(dynamics="double-integrator", accel_limit=0.3, pursuer_speed=1.2)

NAMING_ADVICE = "We recommend agents to be named in the format <descriptor>_<number>"


@contextmanager
def no_warnings(allowed: tuple[str, ...] = ()) -> Iterator[None]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield
    unexpected = [str(w.message) for w in caught if not any(a in str(w.message) for a in allowed)]
    assert unexpected == []


# short episodes keep the 1000-cycle API tests fast; the step limit is part of the game
GYM_CASES: list[tuple[str, dict[str, Any]]] = [
    ("encircle/Evader-v0", {}),
    ("encircle/Evader-v0", {"strategy": "direct-charge", "family": "uniform", "max_steps": 50}),
    ("encircle/Evader-v0", {"strategy": "voronoi", "scenario": "paper-norm2", "max_steps": 50}),
    ("encircle/Evader-v0", {"family": "ring", "terminate_on_escape": True, "max_steps": 60}),
    ("encircle/PursuerTeam-v0", {}),
    ("encircle/PursuerTeam-v0", {"evader": "random", "family": "clustered", "max_steps": 50}),
    ("encircle/Evader-v0", {"scenario": DI, "max_steps": 50}),
    ("encircle/PursuerTeam-v0", {"scenario": DI, "max_steps": 50}),
]


@pytest.mark.slow
@pytest.mark.parametrize(("env_id", "kwargs"), GYM_CASES)
def test_gymnasium_check_env(env_id: str, kwargs: dict[str, Any]) -> None:
    made = gymnasium.make(env_id, render_mode="rgb_array", **kwargs)
    # check_env also builds the "human" mode; headless (no display, or a non-interactive
    # MPLBACKEND as in CI) that mode warns HeadlessRenderWarning and falls back
    with no_warnings(allowed=("render_mode 'human':",)):
        check_env(made.unwrapped)
    made.close()


def test_every_registered_id_is_checked() -> None:
    ours = {k for k in gymnasium.registry if k.startswith("encircle/")}
    assert ours == set(ENV_IDS) == {case[0] for case in GYM_CASES}


PARALLEL_CASES: list[dict[str, Any]] = [
    {"max_steps": 200},
    {"strategy": "egp-tmpc", "scripted_pursuers": [0, 1, 2, 3]},
    {"evader": "widest-gap", "max_steps": 200},
    {"strategy": "voronoi", "family": "uniform", "max_steps": 100},
    {
        "strategy": "direct-charge",
        "scripted_pursuers": [2],
        "scenario": "paper-norm2",
        "max_steps": 100,
        "terminate_on_escape": True,
    },
    {"scenario": DI, "strategy": "egp-tmpc", "scripted_pursuers": [0, 1, 2], "max_steps": 100},
    {"scenario": DI, "max_steps": 100},
]


@pytest.mark.slow
@pytest.mark.parametrize("kwargs", PARALLEL_CASES)
def test_pettingzoo_parallel_api(kwargs: dict[str, Any]) -> None:
    with no_warnings():
        parallel_api_test(parallel_env(**kwargs), num_cycles=1000)


@pytest.mark.slow
@pytest.mark.parametrize("kwargs", PARALLEL_CASES)
def test_pettingzoo_parallel_seed(kwargs: dict[str, Any]) -> None:
    with no_warnings():
        parallel_seed_test(lambda: parallel_env(**kwargs))


@pytest.mark.slow
@pytest.mark.parametrize("kwargs", [PARALLEL_CASES[0], PARALLEL_CASES[1]])
def test_pettingzoo_aec_api_and_seed(kwargs: dict[str, Any]) -> None:
    with no_warnings(allowed=(NAMING_ADVICE,)):
        api_test(env(**kwargs), num_cycles=1000)
    with no_warnings():
        seed_test(lambda: env(**kwargs))


def test_factories_build_the_documented_classes() -> None:
    p = parallel_env()
    assert isinstance(p, PursuitParallelEnv)
    a = env()
    assert a.unwrapped is not None and a.possible_agents == p.possible_agents
    assert p.possible_agents == [f"pursuer_{i}" for i in range(5)] + ["evader"]


def test_import_encircle_imports_no_rl_library() -> None:
    code = (
        "import sys, encircle; "
        "bad = [m for m in ('gymnasium', 'pettingzoo', 'matplotlib', 'pandas', 'dask') "
        "if m in sys.modules]; print(bad)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.strip()
    assert out == "[]"


def test_registration_is_idempotent() -> None:
    before = {k: gymnasium.registry[k] for k in ENV_IDS}
    with no_warnings():
        envs.register_envs()
    assert all(gymnasium.registry[k] is before[k] for k in ENV_IDS)


def test_gymnasium_make_passes_keywords() -> None:
    made: Callable[..., Any] = gymnasium.make
    e = made("encircle/Evader-v0", strategy="direct-charge", max_steps=7)
    assert e.unwrapped.strategy is None  # built at reset
    e.reset(seed=0)
    assert e.unwrapped.strategy.name == "direct-charge"
    e.close()
