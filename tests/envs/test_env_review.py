"""Review of the environments: seeds, non-real actions, length_scale, scripted pursuers,
render after close, and the action round trip's stated exactness."""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import gymnasium
import numpy as np
import pytest

import encircle
import encircle.envs  # registers the ids
from encircle.envs import EvaderEnv, PursuerTeamEnv, action_to_input, input_to_action, parallel_env
from encircle.envs.vector import EvaderVectorEnv
from encircle.errors import UsageError, ValidationError
from encircle.observation import Observation
from encircle.partition import find_egp
from encircle.sets import InputSet

PAPER = encircle.Scenario.paper()
F32_MAX = float(np.finfo(np.float32).max)

NON_REAL: list[tuple[Any, str]] = [
    (np.array([1j, 0.0]), "numeric"),
    (np.array([1.0 + 0j, 0.0]), "numeric"),  # complex dtype even with zero imaginary parts
    ("ab", "numeric"),
    (np.array([1.0, None], dtype=object), "numeric"),
    ([1.0, None], "numeric"),
    ([True, False], "numeric"),
    (["1", "2"], "numeric"),
    ([math.nan, 0.0], "finite"),
]


# -- (a) seeds ----------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [-1, 1.5, True, "3", np.float64(2.0)])
def test_parallel_env_refuses_bad_seeds(bad: Any) -> None:
    p = parallel_env()
    with pytest.raises(ValidationError, match=r"seed must be an integer >= 0 or None, got"):
        p.reset(seed=bad)


@pytest.mark.parametrize("bad", [-1, 1.5, True])
def test_gymnasium_env_refuses_bad_seeds(bad: Any) -> None:
    with pytest.raises(ValidationError, match=r"seed must be an integer >= 0 or None"):
        EvaderEnv(strategy="direct-charge").reset(seed=bad)


def test_valid_seeds_still_reproduce() -> None:
    a, b = parallel_env(), parallel_env()
    oa, _ = a.reset(seed=np.int64(4))
    ob, _ = b.reset(seed=4)
    for k in oa:
        np.testing.assert_array_equal(oa[k], ob[k])
    assert a.reset()[0].keys() == oa.keys()  # None continues the stream


# -- (b) non-real actions: refused, and the state is left as it was ------------------------
def _play(env: Any, actions: list[Any]) -> list[np.ndarray]:
    return [np.asarray(env.step(a)[0]).copy() for a in actions]


@pytest.mark.parametrize(("bad", "words"), NON_REAL)
def test_evader_env_refuses_non_real_actions_without_moving(bad: Any, words: str) -> None:
    rng = np.random.default_rng(0)
    good = [rng.uniform(-1, 1, 2).astype(np.float32) for _ in range(3)]
    ref = EvaderEnv()  # egp-tmpc: its tubes hold state between steps
    ref.reset(seed=1)
    want = _play(ref, good)
    e = EvaderEnv()
    e.reset(seed=1)
    p0, e0 = e.pursuers, e.evader
    with _no_warning(), pytest.raises(ValidationError, match=rf"evader action must be {words}"):
        e.step(bad)
    assert e.t == 0
    np.testing.assert_array_equal(e.pursuers, p0)
    np.testing.assert_array_equal(e.evader, e0)
    got = _play(e, good)  # the strategy's state did not move either
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)


def test_pursuer_team_env_refuses_complex_actions() -> None:
    e = PursuerTeamEnv()
    e.reset(seed=0)
    p0 = e.pursuers
    with pytest.raises(ValidationError, match="action must be numeric"):
        e.step(np.zeros(10, dtype=complex))
    assert e.t == 0
    np.testing.assert_array_equal(e.pursuers, p0)


@pytest.mark.parametrize(("bad", "words"), NON_REAL)
def test_parallel_env_refuses_non_real_actions_without_moving(bad: Any, words: str) -> None:
    guardians = [int(i) for i in find_egp(PAPER.pursuers, PAPER.evader, 4).pursuers]
    chaser = next(i for i in range(5) if i not in guardians)
    rng = np.random.default_rng(2)
    good = [
        {f"pursuer_{chaser}": rng.uniform(-1, 1, 2), "evader": rng.uniform(-1, 1, 2)}
        for _ in range(3)
    ]
    ref = parallel_env(strategy="egp-tmpc", scripted_pursuers=guardians)
    ref.reset(seed=5)
    want = [ref.step(a)[0] for a in good]
    p = parallel_env(strategy="egp-tmpc", scripted_pursuers=guardians)
    p.reset(seed=5)
    for agent in (f"pursuer_{chaser}", "evader"):
        acts = {f"pursuer_{chaser}": np.zeros(2), "evader": np.zeros(2), agent: bad}
        with (
            _no_warning(),
            pytest.raises(ValidationError, match=rf"action of '{agent}' must be {words}"),
        ):
            p.step(acts)
    assert p.t == 0
    got = [p.step(a)[0] for a in good]
    for g, w in zip(got, want, strict=True):
        for k in w:
            np.testing.assert_array_equal(g[k], w[k])


@pytest.mark.parametrize("row", [np.array([1j, 0.0]), np.array([math.nan, 0.0])])
def test_vector_env_refuses_bad_actions_without_moving(row: np.ndarray) -> None:
    good = [np.array([[0.3, -0.2], [-0.7, 0.1]]), np.array([[1.0, 1.0], [0.2, -0.9]])]
    ref = EvaderVectorEnv(2)
    ref.reset(seed=3)
    want = [ref.step(a)[0] for a in good]
    v = EvaderVectorEnv(2)
    v.reset(seed=3)
    bad = np.array([[0.0, 0.0], row], dtype=row.dtype)
    with (
        _no_warning(),
        pytest.raises(ValidationError, match=r"actions? .*must be (numeric|finite)"),
    ):
        v.step(bad)
    assert [d.t for d in v.drivers] == [0, 0]
    got = [v.step(a)[0] for a in good]
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)
    obj = np.array([[0.0, 0.0], [1.0, None]], dtype=object)
    with pytest.raises(ValidationError, match="sub-environment 1 must be numeric"):
        v.step(obj)
    with pytest.raises(ValidationError, match="actions must be numeric"):
        v.step("ab")


@contextmanager
def _no_warning() -> Iterator[None]:
    """Fail on any warning inside (numpy's ComplexWarning was the old symptom)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


# -- (c) length_scale ---------------------------------------------------------------------
def _need(sc: encircle.Scenario) -> float:
    reach = float(np.max(np.abs(sc.pursuers - sc.evader))) + sc.max_steps * (
        sc.pursuer_speed + sc.evader_speed
    )
    return reach / F32_MAX


def test_tiny_length_scale_is_refused_at_construction() -> None:
    with (
        _no_warning(),
        pytest.raises(ValidationError, match=r"length_scale must be >= .*got 1e-320"),
    ):
        gymnasium.make("encircle/Evader-v0", length_scale=1e-320)
    need = _need(PAPER)
    with pytest.raises(ValidationError, match="length_scale"):
        EvaderEnv(strategy="direct-charge", length_scale=need * 0.99)
    with pytest.raises(ValidationError, match="length_scale"):
        parallel_env(length_scale=need * 0.5)
    with pytest.raises(ValidationError, match="length_scale"):
        EvaderVectorEnv(2, length_scale=need * 0.5)


def test_smallest_allowed_length_scale_keeps_observations_finite() -> None:
    need = _need(PAPER)
    e = EvaderEnv(strategy="direct-charge", length_scale=need * 1.01)
    with _no_warning():
        obs, _ = e.reset(seed=0)
        for _ in range(3):
            assert np.all(np.isfinite(obs)) and e.observation_space.contains(obs)
            obs = e.step(np.array([1.0, 1.0], dtype=np.float32))[0]


def test_tiny_length_scale_is_refused_at_reset_for_other_scenarios() -> None:
    # far from the origin, with speeds whose moves double precision resolves there
    far = PAPER.with_(
        pursuers=PAPER.pursuers * 1e30, pursuer_speed=1.1e28, evader_speed=1e28, capture_radius=5.0
    )
    need = _need(PAPER)
    e = EvaderEnv(strategy="direct-charge", length_scale=need * 2)  # fine for the paper
    e.reset(seed=0)
    with pytest.raises(ValidationError, match=r"length_scale must be >= .* for scenario"):
        e.reset(seed=0, options={"scenario": far})


# -- (d) scripted pursuers ----------------------------------------------------------------
@pytest.mark.parametrize("dup", [[0, 0], [1, 2, 1], [np.int64(3), 3]])
def test_repeated_scripted_pursuers_are_refused(dup: list[int]) -> None:
    with pytest.raises(ValidationError, match=r"scripted_pursuers must list each pursuer once"):
        parallel_env(strategy="voronoi", scripted_pursuers=dup)
    parallel_env(strategy="voronoi", scripted_pursuers=sorted({int(i) for i in dup}))


# -- (e) render after close ---------------------------------------------------------------
def test_render_after_close_says_closed() -> None:
    for make in (
        lambda: EvaderEnv(strategy="direct-charge", render_mode="rgb_array"),
        lambda: parallel_env(render_mode="rgb_array"),
    ):
        env = make()
        with pytest.raises(UsageError, match="before reset"):
            env.render()
        env.reset(seed=0)
        frame = env.render()
        assert frame is not None and frame.ndim == 3
        env.close()
        env.close()  # idempotent
        with pytest.raises(UsageError, match=r"render\(\) called after close\(\)"):
            env.render()
        env.reset(seed=0)  # a new renderer
        frame = env.render()
        assert frame is not None and frame.ndim == 3
        env.close()


# -- (f) the action round trip, at the strength the docs state ----------------------------
def _inputs(rng: np.random.Generator, S: InputSet, n: int) -> np.ndarray:
    u = rng.uniform(-S.radius, S.radius, (n, 2))
    # some on the boundary, some tiny, and the axes
    u[: n // 10] = S.full_speed(u[: n // 10])
    u[n // 10 : n // 5] *= 1e-9
    u[n // 5 : n // 5 + 10, 0] = 0.0
    return np.asarray(S.project(u))


@pytest.mark.parametrize("r", [1.0, 0.5, 2.0, 4.0, 0.125, 2.0**-20])
def test_box_round_trip_is_exact_for_power_of_two_radii(r: float) -> None:
    S = InputSet(r, "inf")
    u = _inputs(np.random.default_rng(int(r * 1e6)), S, 100_000)
    back = action_to_input(input_to_action(u, S), S)
    assert back.tobytes() == u.tobytes()


@pytest.mark.parametrize("r", [0.7, 1.1, 1.3, 3.7])
def test_box_round_trip_is_within_one_ulp_otherwise(r: float) -> None:
    S = InputSet(r, "inf")
    u = _inputs(np.random.default_rng(11), S, 100_000)
    back = action_to_input(input_to_action(u, S), S)
    assert np.all(np.abs(back - u) <= np.spacing(np.abs(u)))
    assert np.any(back != u)  # not exact: the documented exception is real


@pytest.mark.parametrize("r", [1.0, 0.5, 0.7, 1.1, 3.0, 1e3])
def test_disk_round_trip_is_within_the_stated_bound(r: float) -> None:
    S = InputSet(r, "2")
    u = _inputs(np.random.default_rng(12), S, 100_000)
    back = action_to_input(input_to_action(u, S), S)
    err = np.abs(back - u).max()
    assert err <= 1e-15 * r
    inexact = float(np.mean(np.any(back != u, axis=1)))
    assert 0.3 < inexact < 0.9  # "about 60% of random inputs" are not exact


class _Replay:
    name = "replay"

    def __init__(self, inputs: np.ndarray) -> None:
        self.inputs = inputs

    def __call__(self, observation: Observation) -> np.ndarray:
        return np.asarray(self.inputs[observation.t])


@pytest.mark.parametrize("strategy", ["egp-tmpc", "direct-charge"])
@pytest.mark.parametrize("speed", [1.0, 0.5])
def test_box_replay_of_random_inputs_is_bit_for_bit(strategy: str, speed: float) -> None:
    """The docs' claim: box norm, power-of-two evader_speed, random (not corner) inputs."""
    sc = PAPER.with_(evader_speed=speed, pursuer_speed=1.1 * speed, max_steps=150)
    W = sc.limits.evader
    inputs = _inputs(np.random.default_rng(21), W, sc.max_steps)
    ep = encircle.simulate(sc, strategy, _Replay(inputs), seed=0)
    e = EvaderEnv(sc, strategy=strategy)
    e.reset(seed=0)
    for t in range(ep.steps):
        e.step(input_to_action(inputs[t], W))
        assert e.pursuers.tobytes() == ep.pursuers[t + 1].tobytes()
        assert e.evader.tobytes() == ep.evader[t + 1].tobytes()
