"""The environments play the scenario's noise, and check every action before the game moves.

* Sensing and actuation noise (``position_noise``, ``input_noise``) is played as
  :func:`encircle.simulate` plays it: with adversarial noise (no draw) an
  :class:`~encircle.envs.EvaderEnv` replaying a simulated episode's evader inputs meets the
  simulated positions at every step, bit for bit; with uniform noise a strategy that
  commands nothing sees positions off by at most ``position_noise`` and moves by at most
  ``input_noise``, and pursuer agents observe the sensed positions, the evader the true
  ones. The vector environment steps noisy episodes by their own drivers, equal to
  ``SyncVectorEnv``.
* The vector environment's encirclement test is the scalar one's (``geom_tol``) far from
  the origin too.
* An invalid action given to the AEC environment is refused at once, naming its agent,
  and that agent acts again; ragged action batches are a ValidationError.
* ``render_mode="human"`` with a backend that cannot load falls back at construction.
"""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
from typing import Any

import gymnasium
import numpy as np
import pytest

import encircle
import encircle.envs
from encircle.envs import EvaderEnv, PursuerTeamEnv, input_to_action
from encircle.envs.vector import VECTOR_ENTRY_POINT
from encircle.errors import ValidationError
from encircle.geometry import hull_margin
from encircle.observation import Observation
from encircle.strategies import PursuitStrategy

TEST_ID = "encircle-test/EvaderVectorNoise-v0"
if TEST_ID not in gymnasium.registry:
    gymnasium.register(
        id=TEST_ID,
        entry_point="encircle.envs.gymnasium_envs:EvaderEnv",
        vector_entry_point=VECTOR_ENTRY_POINT,
    )

NOISY = encircle.Scenario.paper().with_(position_noise=0.01, input_noise=0.02, max_steps=40)


@pytest.mark.parametrize("strategy", ["egp-tmpc", "voronoi", "direct-charge"])
def test_adversarial_noise_replays_simulate_bit_for_bit(strategy: str) -> None:
    sc = NOISY.with_(noise="adversarial")
    ep = encircle.simulate(sc, strategy, "widest-gap", seed=3)
    clean = encircle.simulate(
        sc.with_(position_noise=0.0, input_noise=0.0), strategy, "widest-gap", seed=3
    )
    assert not np.array_equal(ep.pursuers[1], clean.pursuers[1])  # the noise moves the game
    env = EvaderEnv(sc, strategy=strategy)
    env.reset(seed=3)
    for t, u in enumerate(ep.evader_inputs):
        env.step(input_to_action(u, sc.limits.evader))
        assert env.unwrapped.pursuers.tobytes() == ep.pursuers[t + 1].tobytes(), t
        assert env.unwrapped.evader.tobytes() == ep.evader[t + 1].tobytes(), t


class _Recorder(PursuitStrategy):
    """Commands nothing; records what it is shown."""

    name = "recorder"

    def __init__(self) -> None:
        self.seen: list[Observation] = []

    def reset(self, observation: Any, limits: Any, rng: Any) -> None:
        self.seen = [observation]

    def act(self, observation: Any) -> np.ndarray:
        self.seen.append(observation)
        return np.zeros_like(observation.pursuers)


def test_uniform_noise_is_sensed_and_applied_within_its_bounds() -> None:
    sc = NOISY.with_(noise="uniform", position_noise=0.3, input_noise=0.25)
    rec = _Recorder()
    env = EvaderEnv(sc, strategy=rec)
    env.reset(seed=0)
    truths = [(env.unwrapped.evader, env.unwrapped.pursuers)]
    for _ in range(10):
        env.step(np.zeros(2))
        truths.append((env.unwrapped.evader, env.unwrapped.pursuers))
    # reset, then the observation of each of the 10 steps
    assert len(rec.seen) == 11
    errors = []
    for k, obs in enumerate(rec.seen):
        e, p = truths[max(k - 1, 0)]
        errors.append(np.abs(obs.pursuers - p).max())
        errors.append(np.abs(obs.evader - e).max())
    assert max(errors) <= 0.3 and min(errors) > 0.0  # box norm: within nu, and drawn
    moves = [np.abs(b[1] - a[1]).max(axis=1) for a, b in itertools.pairwise(truths)]
    assert max(m.max() for m in moves) <= 0.25 and min(m.min() for m in moves) > 0.0
    # same seed, same game
    env2 = EvaderEnv(sc, strategy=_Recorder())
    env2.reset(seed=0)
    for _ in range(10):
        env2.step(np.zeros(2))
    assert env2.unwrapped.pursuers.tobytes() == env.unwrapped.pursuers.tobytes()


def test_pursuer_agents_observe_the_sensed_positions_and_the_evader_the_true_ones() -> None:
    sc = NOISY.with_(position_noise=0.3, input_noise=0.0)
    team = PursuerTeamEnv(sc, evader="straight")
    obs, _ = team.reset(seed=1)
    scale = team.unwrapped.length_scale
    true = ((team.unwrapped.pursuers - team.unwrapped.evader) / scale).astype(np.float32).ravel()
    off = np.abs(obs.astype(float) - true.astype(float)).max() * scale
    # p and e both off by at most 0.3 (box norm), float32 rounding of the scaled values
    assert 0.0 < off <= 0.6 + 1e-5 * scale
    ev = EvaderEnv(sc, strategy="voronoi")
    obs_e, _ = ev.reset(seed=1)
    exact = ((ev.unwrapped.pursuers - ev.unwrapped.evader) / ev.unwrapped.length_scale).astype(
        np.float32
    )
    assert obs_e.tobytes() == exact.ravel().tobytes()


def test_vector_env_with_noise_equals_sync() -> None:
    kwargs: dict[str, Any] = {"scenario": NOISY, "strategy": "egp-tmpc", "max_steps": 12}
    batched = gymnasium.make_vec(
        TEST_ID, num_envs=3, vectorization_mode="vector_entry_point", **kwargs
    )
    sync = gymnasium.make_vec(TEST_ID, num_envs=3, vectorization_mode="sync", **kwargs)
    oa, _ = batched.reset(seed=4)
    ob, _ = sync.reset(seed=4)
    assert oa.tobytes() == ob.tobytes()
    rng = np.random.default_rng(0)
    for _ in range(30):
        a = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        ra = batched.step(a)
        rb = sync.step(a)
        for x, y in zip(ra[:4], rb[:4], strict=True):
            assert np.asarray(x).tobytes() == np.asarray(y).tobytes()
        assert ra[4]["hull_margin"].tobytes() == rb[4]["hull_margin"].tobytes()


def test_vector_encirclement_uses_the_scalar_tolerance_far_from_the_origin() -> None:
    """A margin of -5e-7 at (1e3, 1e3): within geom_tol of the local scale, not of the old one."""
    off = np.array([1e3, 1e3])
    P0 = np.array([[-50.0, -50], [50, -50], [50, 50], [-50, 50]]) + off
    E0 = np.array([0.0, 49.9]) + off
    sc = encircle.Scenario(pursuers=P0, evader=E0, max_steps=10, name="far")
    probe = EvaderEnv(sc, strategy="direct-charge")
    probe.reset(seed=0)
    probe.step(np.zeros(2))
    P1 = probe.unwrapped.pursuers
    lo, hi = 0.0, 1.0
    for _ in range(200):
        mid = (lo + hi) / 2
        if hull_margin(P1, E0 + np.array([0.0, mid * sc.evader_speed])) > -5e-7:
            lo = mid
        else:
            hi = mid
    a = np.array([0.0, hi])
    single = EvaderEnv(sc, strategy="direct-charge")
    single.reset(seed=0)
    _, r_single, _, _, info = single.step(a)
    assert -1e-6 < info["hull_margin"] < 0.0
    vec = gymnasium.make_vec(
        TEST_ID,
        num_envs=1,
        vectorization_mode="vector_entry_point",
        scenario=sc,
        strategy="direct-charge",
    )
    vec.reset(seed=0)
    _, reward, _, _, vinfo = vec.step(a[None])
    assert bool(vinfo["encircled"][0]) == info["encircled"]
    assert bool(vinfo["escaped"][0]) == info["escaped"]
    assert float(reward[0]) == float(r_single)


def test_aec_refuses_a_bad_action_at_once_and_the_agent_acts_again() -> None:
    e = encircle.envs.env(strategy="voronoi", scripted_pursuers=[0, 1, 2])
    e.reset(seed=0)
    first = e.agent_selection
    for bad in (np.array([np.nan, 0.0]), None, [0.1], "up"):
        with pytest.raises(ValidationError, match=repr(first)):
            e.step(bad)
        assert e.agent_selection == first
    for _ in range(3 * 3):  # three full cycles of the three agents: the game goes on
        e.step(np.zeros(2))
    assert e.agent_selection == first


def test_ragged_action_batches_are_validation_errors() -> None:
    team = PursuerTeamEnv()
    team.reset(seed=0)
    with pytest.raises(ValidationError, match="action must be numeric"):
        team.step([[0.1], [0.1, 0.2]] + [[0.0, 0.0]] * 3)
    vec = gymnasium.make_vec(TEST_ID, num_envs=3, vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    with pytest.raises(ValidationError, match="actions must be numeric"):
        vec.step([[0, 0], [0], [0, 0]])


def test_human_mode_with_a_backend_that_cannot_load_falls_back_at_construction() -> None:
    code = (
        "import warnings\n"
        "from encircle.envs import EvaderEnv\n"
        "from encircle.envs.render import HeadlessRenderWarning\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    e = EvaderEnv(render_mode='human')\n"
        "print(sum(issubclass(x.category, HeadlessRenderWarning) for x in w))\n"
        "e.reset(seed=0)\n"
        "print(e.render())\n"
    )
    # a display variable naming no server: matplotlib's tk backend cannot load
    env = {**os.environ, "DISPLAY": ":987", "MPLBACKEND": "TkAgg"}
    env.pop("WAYLAND_DISPLAY", None)
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["1", "None"], out.stdout


@pytest.mark.parametrize("action", [[True, 0.5], [1.0, False]])
def test_booleans_mixed_with_numbers_are_refused(action: list[object]) -> None:
    env = EvaderEnv(strategy="voronoi")
    env.reset(seed=0)
    with pytest.raises(ValidationError, match="booleans"):
        env.step(action)
    team = PursuerTeamEnv()
    team.reset(seed=0)
    with pytest.raises(ValidationError, match="booleans"):
        team.step(action * 5)
    assert env.unwrapped.t == 0 and team.unwrapped.t == 0
    vec = gymnasium.make_vec(TEST_ID, num_envs=2, vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    with pytest.raises(ValidationError, match="booleans"):
        vec.step([action, [0.0, 0.0]])


def test_a_pursuer_agents_last_observation_is_sensed_at_the_last_state() -> None:
    """Also when the episode ends: its observation is of the state it ends in."""
    sc = NOISY.with_(position_noise=0.3, input_noise=0.0, max_steps=3)
    team = PursuerTeamEnv(sc, evader="straight")
    team.reset(seed=2)
    zero = np.zeros(2 * sc.n_pursuers, dtype=np.float32)
    for _ in range(3):
        obs, _, terminated, truncated, _ = team.step(zero)
    assert truncated and not terminated
    scale = team.unwrapped.length_scale
    true = (team.unwrapped.pursuers - team.unwrapped.evader) / scale
    off = np.abs(obs.astype(float) - true.ravel()).max() * scale
    assert 0.0 < off <= 0.6 + 1e-5 * scale
