"""The environments with double-integrator pursuers play simulate()'s game (issue 15).

The reference is :func:`encircle.simulate` of the same scenario, strategy, evader inputs and
seed (its ``_simulate_di`` loop), compared bit for bit; the pursuers' own actions are
checked against the closed form of the zero-order hold, ``p + v + a/2`` and ``v + a``,
with the velocity saturated to ``V`` by hand (component-wise clip for the box norm).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import pytest

import encircle
from encircle.envs import EvaderEnv, PursuerTeamEnv, parallel_env
from encircle.envs.game import saturate_accels
from encircle.envs.vector import EvaderVectorEnv
from encircle.errors import ValidationError
from encircle.observation import Observation
from encircle.sets import InputSet

DI = encircle.Scenario.paper().with_(
    dynamics="double-integrator", accel_limit=0.3, pursuer_speed=1.2
)
DI2 = encircle.Scenario.paper("2").with_(
    dynamics="double-integrator", accel_limit=0.3, pursuer_speed=1.2
)


def corners(seed: int, n: int) -> np.ndarray:
    """Extreme points of the paper's W (u_e = 1): exactly representable as float32 actions."""
    rng = np.random.default_rng(seed)
    return np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])[rng.integers(4, size=n)]


class Replay:
    """An evader for simulate() that plays a fixed input sequence."""

    name = "replay"

    def __init__(self, inputs: np.ndarray) -> None:
        self.inputs = inputs

    def __call__(self, observation: Observation) -> np.ndarray:
        return self.inputs[observation.t]


@pytest.mark.parametrize("strategy", ["egp-tmpc", "direct-charge", "voronoi"])
def test_evader_env_plays_the_same_di_game_as_simulate(strategy: str) -> None:
    inputs = corners(3, DI.max_steps)
    ep = encircle.simulate(DI, strategy, Replay(inputs), seed=0)
    assert ep.pursuer_velocities is not None
    e = EvaderEnv(DI, strategy=strategy)
    obs, info = e.reset(seed=0)
    L, n = e.length_scale, DI.n_pursuers
    assert e.observation_space.shape == (4 * n,)
    assert info["encircled"]
    terminated = False
    for t in range(ep.steps):
        expected = np.concatenate(
            [(ep.pursuers[t] - ep.evader[t]) / L, ep.pursuer_velocities[t] / L]
        )
        np.testing.assert_array_equal(obs, expected.astype(np.float32).ravel())
        obs, _, terminated, truncated, info = e.step(inputs[t].astype(np.float32))
        np.testing.assert_array_equal(e.pursuers, ep.pursuers[t + 1])  # bit for bit
        np.testing.assert_array_equal(e.pursuer_velocities, ep.pursuer_velocities[t + 1])
        np.testing.assert_array_equal(e.evader, ep.evader[t + 1])
        assert info["hull_margin"] == ep.hull_margin[t + 1]
        assert info["encircled"] == bool(ep.encircled[t + 1])
        assert terminated == (ep.capture_step == t + 1)
        assert not truncated
    assert terminated and ep.captured


def test_parallel_env_with_scripted_egp_tmpc_plays_simulate_di() -> None:
    inputs = corners(11, DI.max_steps)
    ep = encircle.simulate(DI, "egp-tmpc", Replay(inputs), seed=0)
    penv = parallel_env(scenario=DI, strategy="egp-tmpc")
    assert penv.possible_agents == ["evader"]
    obs, _ = penv.reset(seed=1)
    assert obs["evader"].shape == (4 * DI.n_pursuers,)
    for t in range(ep.steps):
        _, _, term, _, _ = penv.step({"evader": inputs[t].astype(np.float32)})
        np.testing.assert_array_equal(penv.pursuers, ep.pursuers[t + 1])
        np.testing.assert_array_equal(penv.pursuer_velocities, ep.pursuer_velocities[t + 1])
    assert term["evader"] and ep.capture_step == ep.steps
    assert penv.agents == []


def test_pursuer_team_actions_are_accelerations_of_the_zero_order_hold() -> None:
    env = PursuerTeamEnv(DI, evader="straight", max_steps=30)
    env.reset(seed=0)
    n, a_max, u_p = DI.n_pursuers, DI.accel_limit, DI.pursuer_speed
    rng = np.random.default_rng(4)
    saturated = 0
    for _ in range(30):
        p, v, e = env.pursuers, env.pursuer_velocities, env.evader
        act = rng.choice([-1.0, 1.0, 0.5], size=(n, 2)).astype(np.float32)
        obs, _, term, trunc, _ = env.step(act.ravel())
        # independent: a = r * action (box norm), new velocity clipped into the box V
        v_new = np.clip(v + a_max * act.astype(float), -u_p, u_p)
        saturated += int(np.any(np.abs(v + a_max * act) > u_p))
        np.testing.assert_allclose(env.pursuer_velocities, v_new, rtol=0, atol=1e-12)
        np.testing.assert_allclose(env.pursuers, p + (v + v_new) / 2, rtol=0, atol=1e-12)
        assert np.abs(env.pursuer_velocities).max() <= u_p  # inside V, no tolerance
        L = env.length_scale
        rel = np.concatenate([(env.pursuers - env.evader) / L, env.pursuer_velocities / L])
        np.testing.assert_array_equal(obs, rel.astype(np.float32).ravel())
        assert e.shape == (2,)
        if term or trunc:
            break
    assert saturated > 0  # the saturation was exercised


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_saturated_accels_stay_in_both_sets(norm: str) -> None:
    rng = np.random.default_rng(0)
    A, V = InputSet(0.3, norm), InputSet(1.2, norm)
    v = np.asarray(V.project(rng.uniform(-1.5, 1.5, size=(500, 2))))
    a = np.asarray(A.project(rng.uniform(-0.5, 0.5, size=(500, 2))))
    s = saturate_accels(a, v, V)
    inside = V.norm_of(v + a) <= V.radius
    np.testing.assert_array_equal(s[inside], a[inside])  # untouched when legal
    assert (~inside).sum() > 50
    assert np.all(A.norm_of(s) <= A.radius * (1 + 1e-12))
    assert np.all(V.norm_of(v + s) <= V.radius * (1 + 1e-12))
    # brute force: the new velocity is the nearest point of V to v + a
    grid = np.stack(np.meshgrid(np.linspace(-1.2, 1.2, 241), np.linspace(-1.2, 1.2, 241)), -1)
    grid = grid.reshape(-1, 2)
    grid = grid[V.norm_of(grid) <= V.radius]
    for k in np.flatnonzero(~inside)[:20]:
        best = np.hypot(*(grid - (v[k] + a[k])).T).min()
        assert np.hypot(*(v[k] + s[k] - v[k] - a[k])) <= best + 1e-12


def test_pettingzoo_pursuer_observations_roll_positions_and_velocities_alike() -> None:
    penv = parallel_env(scenario=DI2, evader="straight", max_steps=20)
    obs, _ = penv.reset(seed=0)
    n = DI2.n_pursuers
    a = {name: np.array([0.7, -0.2], dtype=np.float32) for name in penv.agents}
    obs, *_ = penv.step(a)
    base = obs["pursuer_0"].reshape(2, n, 2)
    for i in range(n):
        got = obs[f"pursuer_{i}"].reshape(2, n, 2)
        np.testing.assert_array_equal(got, np.roll(base, -i, axis=1))
    assert penv.observation_space("pursuer_1").shape == (4 * n,)


def test_single_integrator_spaces_are_unchanged() -> None:
    n = encircle.Scenario.paper().n_pursuers
    assert EvaderEnv().observation_space.shape == (2 * n,)
    assert PursuerTeamEnv().action_space.shape == (2 * n,)
    assert parallel_env().observation_space("evader").shape == (2 * n,)
    assert EvaderEnv().pursuer_velocities is None


def test_a_scenario_of_other_dynamics_is_refused_at_reset() -> None:
    e = EvaderEnv(DI, strategy="direct-charge")
    with pytest.raises(ValidationError, match="dynamics"):
        e.reset(seed=0, options={"scenario": encircle.Scenario.paper()})
    with pytest.raises(ValidationError, match="dynamics"):
        EvaderEnv(strategy="direct-charge").reset(seed=0, options={"scenario": DI})


def test_vector_env_on_di_equals_sync_vector_env() -> None:
    kwargs: dict[str, Any] = {"scenario": DI, "strategy": "direct-charge", "max_steps": 8}
    batched = EvaderVectorEnv(2, **kwargs)
    sync = gymnasium.vector.SyncVectorEnv([lambda: EvaderEnv(**kwargs) for _ in range(2)])
    assert batched.single_observation_space == sync.single_observation_space
    oa, _ = batched.reset(seed=3)
    ob, _ = sync.reset(seed=3)
    assert oa.tobytes() == ob.tobytes()
    rng = np.random.default_rng(0)
    for _ in range(12):
        act = rng.uniform(-1, 1, size=(2, 2)).astype(np.float32)
        ra, rb = batched.step(act), sync.step(act)
        for x, y in zip(ra[:4], rb[:4], strict=True):
            assert x.tobytes() == y.tobytes()


@pytest.mark.slow
def test_learned_guardians_may_leave_the_strategy_s_plan() -> None:
    # egp-tmpc's guardians are [0, 4, 2, 3]: 3 and 4 are learned here, and the strategy's
    # (discarded) accelerations for them may not fit the velocities the agents gave them;
    # only the scripted rows are its commands (this episode used to raise at t = 74)
    penv = parallel_env(scenario=DI, strategy="egp-tmpc", scripted_pursuers=[0, 1, 2])
    penv.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(100):
        penv.step({a: rng.uniform(-1, 1, 2).astype(np.float32) for a in penv.agents})
        v = penv.pursuer_velocities
        assert v is not None and np.abs(v).max() <= DI.pursuer_speed
        if not penv.agents:
            break
    assert penv.t > 74
