"""The environments play the documented game: same as simulate(), rewards, ends, seeding."""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import pytest

import encircle
from encircle.envs import (
    EvaderEnv,
    PursuerTeamEnv,
    Rewards,
    StartsCapturedError,
    input_to_action,
    parallel_env,
)
from encircle.errors import NotEncircledError, RegistryError, UsageError, ValidationError
from encircle.experiments.families import sample_scenario
from encircle.observation import Observation
from encircle.partition import find_egp
from encircle.scenario import Limits
from encircle.strategies import DirectCharge

PAPER = encircle.Scenario.paper()
REWARDS = Rewards(survive=0.01, capture=1.0, escape=1.0)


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
def test_evader_env_plays_the_same_game_as_simulate(strategy: str) -> None:
    inputs = corners(7, PAPER.max_steps)
    ep = encircle.simulate(PAPER, strategy, Replay(inputs), seed=0)
    e = EvaderEnv(strategy=strategy)
    obs, info = e.reset(seed=0)
    L = e.length_scale
    assert info["encircled"] and info["t"] == 0
    for t in range(ep.steps):
        expected = ((ep.pursuers[t] - ep.evader[t]) / L).astype(np.float32).ravel()
        np.testing.assert_array_equal(obs, expected)
        obs, _, terminated, truncated, info = e.step(inputs[t].astype(np.float32))
        np.testing.assert_array_equal(e.pursuers, ep.pursuers[t + 1])  # bit for bit
        np.testing.assert_array_equal(e.evader, ep.evader[t + 1])
        assert info["encircled"] == bool(ep.encircled[t + 1])
        assert info["hull_margin"] == ep.hull_margin[t + 1]
        assert terminated == (ep.capture_step == t + 1)
        assert not truncated
    assert terminated and ep.captured


def test_rewards_escape_and_capture_against_direct_charge() -> None:
    ep = encircle.simulate(PAPER, "direct-charge", "straight", seed=0)
    assert ep.captured and not ep.encirclement_kept
    k, T = ep.first_violation, ep.capture_step
    assert k is not None and T is not None and 0 < k < T
    e = EvaderEnv(strategy="direct-charge", rewards=REWARDS)
    e.reset(seed=0)
    down = np.array([0.0, -1.0], dtype=np.float32)
    rewards, escaped = [], []
    for _ in range(T):
        _, r, terminated, truncated, info = e.step(down)
        rewards.append(r)
        escaped.append(info["escaped"])
    assert terminated and not truncated and info["captured"]
    expected = [0.01] * (T - 1) + [-1.0]
    expected[k - 1] = 0.01 + 1.0  # the bonus is paid once, on the breaking step
    assert rewards == expected
    assert escaped == [False] * (k - 1) + [True] * (T - k + 1)  # latched


def test_terminate_on_escape_ends_at_the_breaking_step() -> None:
    k = encircle.simulate(PAPER, "direct-charge", "straight", seed=0).first_violation
    e = EvaderEnv(strategy="direct-charge", terminate_on_escape=True)
    e.reset(seed=1)
    terminated, truncated = False, False
    while not (terminated or truncated):
        _, r, terminated, truncated, info = e.step(np.array([0.0, -1.0], dtype=np.float32))
    assert terminated and e.t == k and r == Rewards().survive + Rewards().escape
    assert info["escaped"] and not info["encircled"] and not info["captured"]
    with pytest.raises(UsageError, match="after the episode ended"):
        e.step(np.zeros(2, dtype=np.float32))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_egp_tmpc_holds_against_random_evader_actions(seed: int) -> None:
    e = gymnasium.make("encircle/Evader-v0", family="uniform")
    e.reset(seed=seed)
    e.action_space.seed(seed)
    done, steps = False, 0
    while not done:
        _, r, terminated, truncated, info = e.step(e.action_space.sample())
        assert info["encircled"] and not info["escaped"]
        assert r <= Rewards().survive
        done, steps = terminated or truncated, steps + 1
    assert terminated and info["captured"]


def test_truncation_at_the_step_limit() -> None:
    e = EvaderEnv(max_steps=5)
    e.reset(seed=0)
    flags = [e.step(np.zeros(2, dtype=np.float32))[2:4] for _ in range(5)]
    assert flags == [(False, False)] * 4 + [(False, True)]
    assert e.t == 5


def test_pursuer_team_gets_the_negative_reward_and_captures() -> None:
    e = PursuerTeamEnv(evader="widest-gap", rewards=REWARDS)
    obs, _ = e.reset(seed=0)
    U = e.scenario.limits.pursuer
    total, done = 0.0, False
    while not done:
        rel = obs.reshape(-1, 2) * e.length_scale  # p - e
        action = input_to_action(U.toward(-rel), U).astype(np.float32).ravel()
        obs, r, terminated, truncated, info = e.step(action)
        total += r
        done = terminated or truncated
    assert terminated and info["captured"]
    assert total == pytest.approx(-0.01 * (e.t - 1) + 1.0 - (1.0 if info["escaped"] else 0.0))


def test_parallel_observations_rewards_and_layout() -> None:
    p = parallel_env(rewards=REWARDS)
    obs, infos = p.reset(seed=3)
    rel = ((PAPER.pursuers - PAPER.evader) / p.length_scale).astype(np.float32)
    np.testing.assert_array_equal(obs["evader"], rel.ravel())
    for i in range(5):
        np.testing.assert_array_equal(obs[f"pursuer_{i}"], np.roll(rel, -i, axis=0).ravel())
    e = EvaderEnv(strategy="direct-charge")
    np.testing.assert_array_equal(e.reset(seed=0)[0], obs["evader"])
    actions = {a: p.action_space(a).sample() for a in p.agents}
    _, rewards, term, trunc, infos = p.step(actions)
    assert rewards["evader"] == 0.01
    assert all(rewards[f"pursuer_{i}"] == -0.01 for i in range(5))
    assert set(term) == set(trunc) == set(infos) == set(p.possible_agents)


def test_parallel_env_with_scripted_guardians_keeps_the_encirclement() -> None:
    guardians = [int(i) for i in find_egp(PAPER.pursuers, PAPER.evader, 4).pursuers]
    chaser = next(i for i in range(5) if i not in guardians)
    p = parallel_env(strategy="egp-tmpc", scripted_pursuers=guardians)
    assert p.possible_agents == [f"pursuer_{chaser}", "evader"]
    for seed in (0, 1):
        p.reset(seed=seed)
        assert p.strategy is not None
        assert {int(i) for i in p.strategy.guardians} == set(guardians)
        for a in p.agents:
            p.action_space(a).seed(seed)
        while p.agents:
            actions = {a: p.action_space(a).sample() for a in p.agents}
            _, _, term, trunc, infos = p.step(actions)
            assert infos["evader"]["encircled"]
        assert term["evader"] or trunc["evader"]


def _rollout(make: Any, seed: int, steps: int) -> list[bytes]:
    e = make()
    obs, _ = e.reset(seed=seed)
    e.action_space.seed(seed)
    out = [obs.tobytes()]
    for _ in range(steps):
        obs, _, terminated, truncated, _ = e.step(e.action_space.sample())
        out.append(obs.tobytes())
        if terminated or truncated:
            break
    return out


@pytest.mark.parametrize(
    "make",
    [
        lambda: EvaderEnv(family="ring", strategy="egp-tmpc"),
        lambda: PursuerTeamEnv(family="uniform", evader="random"),
    ],
)
def test_same_seed_same_bits_different_seed_different_game(make: Any) -> None:
    assert _rollout(make, 11, 40) == _rollout(make, 11, 40)
    assert _rollout(make, 11, 1)[0] != _rollout(make, 12, 1)[0]


def test_unseeded_reset_continues_the_stream() -> None:
    a, b = EvaderEnv(family="uniform"), EvaderEnv(family="uniform")
    first = [a.reset(seed=5)[0].tobytes(), a.reset()[0].tobytes()]
    second = [b.reset(seed=5)[0].tobytes(), b.reset()[0].tobytes()]
    assert first == second and first[0] != first[1]


class Picky(DirectCharge):
    """Direct Charge that rejects its first ``k`` initial states (as egp-tmpc rejects a
    state without an EGP)."""

    def __init__(self, k: int) -> None:
        super().__init__()
        self.k = k
        self.seen: list[str] = []

    def reset(self, observation: Observation, limits: Limits, rng: np.random.Generator) -> None:
        self.seen.append(observation.pursuers.tobytes().hex())
        if len(self.seen) <= self.k:
            raise NotEncircledError("picky: not this one")
        super().reset(observation, limits, rng)


def test_family_draws_that_the_strategy_rejects_are_redrawn() -> None:
    picky = Picky(k=3)
    e = EvaderEnv(family="uniform", strategy=picky)
    e.reset(seed=21)
    # the same stream by hand: draw, the two seeds of the policies, draw again ...
    rng = np.random.default_rng(21)
    draws = []
    for _ in range(4):
        draws.append(sample_scenario("uniform", rng, base=PAPER))
        rng.integers(0, 2**63, size=2)
    assert len(set(picky.seen)) == 4
    np.testing.assert_array_equal(e.scenario.pursuers, draws[3].pursuers)
    assert [d.pursuers.tobytes().hex() for d in draws] == picky.seen


def test_a_strategy_that_rejects_every_draw_is_reported() -> None:
    e = EvaderEnv(family="ring", strategy=Picky(k=10**6))
    with pytest.raises(ValidationError, match=r"no usable scenario in 100 draws.*picky: not this"):
        e.reset(seed=0)


def test_a_fixed_scenario_the_strategy_rejects_is_an_error() -> None:
    outside = PAPER.with_(evader=[200.0, 0.0])
    with pytest.raises(NotEncircledError, match="egp-tmpc cannot start"):
        EvaderEnv(outside).reset(seed=0)
    captured = PAPER.with_(evader=[10.0, 88.0])
    with pytest.raises(StartsCapturedError, match="starts captured"):
        EvaderEnv(captured, strategy="direct-charge").reset(seed=0)


def test_reset_option_replaces_the_scenario() -> None:
    other = PAPER.with_(pursuers=PAPER.pursuers * 0.5, name="half")
    e = EvaderEnv()
    e.reset(seed=0, options={"scenario": other})
    assert e.scenario.name == "half"
    e.reset(seed=0)
    assert e.scenario.name == "paper"
    with pytest.raises(ValidationError, match=r"options\['scenario'\] must have 5 pursuers"):
        e.reset(options={"scenario": PAPER.with_(pursuers=PAPER.pursuers[:4])})
    # options refused for their arguments change nothing: the episode keeps running
    assert e.scenario.name == "paper" and e.t == 0
    e.step(np.zeros(2, dtype=np.float32))
    assert e.t == 1


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"strategy": "no-such"}, RegistryError, "unknown strategy 'no-such'; registered: "),
        ({"family": "spiral"}, ValidationError, "family must be one of"),
        ({"max_steps": 0}, ValidationError, "max_steps must be >= 1"),
        ({"length_scale": -1.0}, ValidationError, "length_scale must be > 0"),
        ({"terminate_on_escape": 1}, ValidationError, "terminate_on_escape must be a bool"),
        ({"rewards": {"survive": 1}}, ValidationError, "rewards must be a Rewards"),
        ({"render_mode": "ansi"}, ValidationError, "render_mode must be None or one of"),
        ({"scenario": 3}, ValidationError, "scenario must be a Scenario"),
        ({"strategy_options": {"sectors": 3}}, ValidationError, "sectors must be >= 4"),
        (
            {"strategy": "direct-charge", "strategy_options": {"k": 1}},
            ValidationError,
            "no options",
        ),
        ({"strategy_options": {"sector": 5}}, ValidationError, "unknown option 'sector'"),
    ],
)
def test_bad_arguments_are_named(kwargs: dict[str, Any], error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        EvaderEnv(**kwargs)  # when the environment is built, not at the first reset


def test_parallel_env_argument_errors() -> None:
    with pytest.raises(ValidationError, match="scripted pursuer index must be an integer in"):
        parallel_env(strategy="egp-tmpc", scripted_pursuers=[5])
    with pytest.raises(ValidationError, match=r"scripted pursuers \[1\] need a strategy"):
        parallel_env(scripted_pursuers=[1])
    with pytest.raises(ValidationError, match="leave at least one agent"):
        parallel_env(strategy="egp-tmpc", evader="widest-gap")
    with pytest.raises(RegistryError, match="unknown evader 'ghost'"):
        parallel_env(evader="ghost")
    p = parallel_env(strategy="egp-tmpc", scripted_pursuers=[0, 1, 2, 3])
    with pytest.raises(ValidationError, match=r"'pursuer_0' is not an agent.*driven by a built-in"):
        p.action_space("pursuer_0")
    with pytest.raises(UsageError, match="before reset"):
        p.step({})
    p.reset(seed=0)
    with pytest.raises(ValidationError, match=r"actions missing for agents \['evader'\]"):
        p.step({"pursuer_4": np.zeros(2)})
    with pytest.raises(ValidationError, match=r"unknown agents \['pursuer_0'\]"):
        p.step({"pursuer_0": np.zeros(2), "pursuer_4": np.zeros(2), "evader": np.zeros(2)})
    with pytest.raises(ValidationError, match="action of 'evader' must be finite"):
        p.step({"pursuer_4": np.zeros(2), "evader": np.array([np.nan, 0.0])})
    with pytest.raises(ValidationError, match=r"action of 'pursuer_4' must have shape \(2,\)"):
        p.step({"pursuer_4": np.zeros(3), "evader": np.zeros(2)})


def test_gym_step_errors() -> None:
    e = PursuerTeamEnv()
    with pytest.raises(UsageError, match="before reset"):
        e.step(np.zeros(10, dtype=np.float32))
    e.reset(seed=0)
    with pytest.raises(ValidationError, match=r"action must have shape \(10,\)"):
        e.step(np.zeros(4, dtype=np.float32))
    e.step(np.zeros((5, 2), dtype=np.float32))  # the (N, 2) form is accepted too
    v = EvaderEnv()
    v.reset(seed=0)
    with pytest.raises(ValidationError, match="evader action must have shape"):
        v.step(np.zeros(3, dtype=np.float32))


# -- one truth with simulate (issue 12): escape on the capture step, copies, read-only views --

ESCAPE_ON_CAPTURE = encircle.Scenario(
    pursuers=[[1.5, -1.0], [-10.0, -1.0], [0.0, 10.0], [10.0, 5.0]],
    evader=[0.0, 0.0],
    pursuer_speed=1.1,
    evader_speed=1.5,
    capture_radius=1.6,
    max_steps=5,
)


def _down(obs: Observation) -> np.ndarray:
    return np.array([0.0, -1.5])


def test_leaving_the_hull_on_the_capture_step_is_an_escape_in_both() -> None:
    """The evader crosses the bottom edge and is captured by (1.5, -1) in the same step."""
    from encircle.strategies import PursuitStrategy

    class Still(PursuitStrategy):
        name = "still"

        def reset(self, observation, limits, rng):  # type: ignore[no-untyped-def]
            pass

        def act(self, observation):  # type: ignore[no-untyped-def]
            return np.zeros_like(observation.pursuers)

    ep = encircle.simulate(ESCAPE_ON_CAPTURE, Still(), _down, seed=0)
    assert ep.capture_step == 1 and not ep.encirclement_kept
    env = PursuerTeamEnv(scenario=ESCAPE_ON_CAPTURE, evader=_down)
    env.reset(seed=0)
    zero = np.zeros(2 * ESCAPE_ON_CAPTURE.n_pursuers, dtype=np.float32)
    _, _, terminated, _, info = env.step(zero)
    assert terminated and info["captured"] and info["escaped"]  # was escaped=False before


@pytest.mark.parametrize("copy_kind", ["deepcopy", "pickle"])
@pytest.mark.parametrize("strategy", ["egp-tmpc", "egp-tmpc-paper", "voronoi", "direct-charge"])
def test_environments_copy_after_reset_and_replay_the_same(copy_kind: str, strategy: str) -> None:
    import copy
    import pickle

    env = EvaderEnv(strategy=strategy)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(5):
        env.step(rng.uniform(-1, 1, size=2).astype(np.float32))
    twin = copy.deepcopy(env) if copy_kind == "deepcopy" else pickle.loads(pickle.dumps(env))
    actions = rng.uniform(-1, 1, size=(8, 2)).astype(np.float32)
    a = [env.step(act)[0] for act in actions]
    b = [twin.step(act)[0] for act in actions]
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def test_a_policy_cannot_move_the_pursuers_through_its_observation() -> None:
    moved: list[bool] = []

    def vandal(obs: Observation) -> np.ndarray:
        try:
            obs.pursuers.setflags(write=True)
            obs.pursuers[:] = 0.0
            moved.append(True)
        except ValueError:
            moved.append(False)
        return np.array([0.0, -1.0])

    ep = encircle.simulate(PAPER, "direct-charge", vandal, seed=0, max_steps=3)
    assert moved and not any(moved)
    assert np.array_equal(ep.pursuers[0], PAPER.pursuers)
