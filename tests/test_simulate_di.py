"""The game with double-integrator pursuers: step, checks, observation, episode files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from encircle.episode import load_episode
from encircle.errors import ScenarioError, ValidationError
from encircle.game import Game, check_pursuer_accels
from encircle.observation import Observation
from encircle.scenario import Scenario
from encircle.sets import InputSet
from encircle.simulate import simulate
from encircle.strategies.base import PursuitStrategy

NORMS = ("inf", "2")


def di_paper(norm: str = "inf", **kw) -> Scenario:
    return Scenario.paper(norm).with_(
        dynamics="double-integrator", accel_limit=0.3, pursuer_speed=1.2, **kw
    )


class Scripted(PursuitStrategy):
    """Plays a fixed acceleration sequence (and records what it saw)."""

    name = "scripted"

    def __init__(self, accels: np.ndarray) -> None:
        self.accels = accels
        self.seen: list[Observation] = []

    def reset(self, observation, limits, rng) -> None:
        self.t = 0

    def act(self, observation):
        self.seen.append(observation)
        a = self.accels[self.t]
        self.t += 1
        return a


def random_feasible_accels(rng, v0, T, a_max, u_p, norm):
    """Accelerations in A whose velocities stay in V (drawn, then clipped by tracking)."""
    A, V = InputSet(a_max, norm), InputSet(u_p, norm)
    v = v0.copy()
    out = []
    for _ in range(T):
        target = V.project(rng.uniform(-u_p, u_p, size=v.shape))
        a = A.project(target - v) * (1 - 1e-9)  # strictly inside A: the game keeps it as is
        out.append(a)
        v = v + a
    return np.array(out)


@pytest.mark.parametrize("norm", NORMS)
def test_game_step_is_the_closed_form_integration(norm):
    """p(T) = p0 + T v0 + sum_t (T - t - 1/2) a_t, v(T) = v0 + sum a_t (exact ZOH of p'' = a)."""
    rng = np.random.default_rng(1)
    v0 = InputSet(1.2, norm).project(rng.uniform(-0.5, 0.5, size=(5, 2)))
    sc = di_paper(norm, pursuer_velocities=v0, max_steps=30)
    T = 30
    acc = random_feasible_accels(rng, np.array(sc.pursuer_velocities), T, 0.3, 1.2, norm)
    ep = simulate(sc, Scripted(acc), "straight", seed=0)
    assert ep.steps == T and ep.pursuer_velocities is not None
    p0 = np.array(sc.pursuers)
    for k in range(T + 1):
        w = (k - np.arange(k) - 0.5)[:, None, None]
        p = p0 + k * v0 + (w * acc[:k]).sum(axis=0)
        v = v0 + acc[:k].sum(axis=0)
        np.testing.assert_allclose(ep.pursuers[k], p, rtol=0, atol=1e-11)
        np.testing.assert_allclose(ep.pursuer_velocities[k], v, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ep.pursuer_inputs, acc)
    # the evader stays a single integrator
    np.testing.assert_allclose(np.diff(ep.evader, axis=0), ep.evader_inputs, atol=1e-12)


def test_strategy_sees_velocities_read_only():
    sc = di_paper(pursuer_velocities=np.full((5, 2), 0.25), max_steps=2)
    s = Scripted(np.zeros((2, 5, 2)))
    simulate(sc, s, "straight", seed=0)
    obs = s.seen[0]
    np.testing.assert_array_equal(obs.pursuer_velocities, np.full((5, 2), 0.25))
    with pytest.raises(ValueError):
        obs.pursuer_velocities[0, 0] = 1.0
    # single integrators see None
    assert Game.observe(0, np.zeros(2), np.ones((4, 2))).pursuer_velocities is None


@pytest.mark.parametrize("norm", NORMS)
def test_accelerations_outside_the_bounds_are_errors_naming_the_strategy(norm):
    A, V = InputSet(0.3, norm), InputSet(1.2, norm)
    v = np.zeros((2, 2))
    with pytest.raises(ValidationError, match=r"'bad'.*acceleration set"):
        check_pursuer_accels(np.array([[0.31, 0.0], [0.0, 0.0]]), v, A, V, "bad")
    # within rounding: projected onto A
    a = check_pursuer_accels(np.array([[0.3 * (1 + 1e-12), 0.0], [0, 0]]), v, A, V, "ok")
    assert A.norm_of(a).max() <= 0.3
    # a velocity beyond pursuer_speed
    v = np.array([[1.2, 0.0], [0.0, 0.0]])
    with pytest.raises(ValidationError, match=r"'fast'.*faster than pursuer_speed"):
        check_pursuer_accels(np.array([[0.1, 0.0], [0, 0]]), v, A, V, "fast")
    with pytest.raises(ValidationError, match="shape"):
        check_pursuer_accels(np.zeros((3, 2)), v, A, V, "s")
    with pytest.raises(ValidationError, match="non-finite"):
        check_pursuer_accels(np.full((2, 2), np.nan), v, A, V, "s")


def test_rounding_of_the_velocity_is_projected_after_the_move():
    sc = di_paper()
    game = Game(sc)
    state = np.zeros((5, 4))
    state[:, 2] = 1.2 - 1e-17  # rounds to 1.2
    a = np.zeros((5, 2))
    a[:, 0] = 1e-12  # inside rounding: accepted, the velocity is projected onto V
    a = game.pursuer_accels(a, state[:, 2:4], "s")
    new, _ = game.move_di(state, np.zeros(2), a, np.zeros(2))
    assert np.all(new[:, 2] <= 1.2)
    np.testing.assert_array_equal(new[:, 0], (state[:, 0] + state[:, 2]) + 0.5 * a[:, 0])


def test_noise_is_refused_with_double_integrators():
    with pytest.raises(ScenarioError, match=r"noise.*not supported with double-integrator"):
        simulate(di_paper(position_noise=0.1), "direct-charge", "straight", seed=0)


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_episode_file_round_trip_with_velocities(tmp_path, suffix):
    sc = di_paper(pursuer_velocities=np.full((5, 2), 0.1), max_steps=15)
    ep = simulate(sc, "direct-charge", "straight", seed=3)
    path = ep.save(tmp_path / f"ep{suffix}")
    back = load_episode(path)
    assert back.scenario.double_integrator
    np.testing.assert_array_equal(back.pursuer_velocities, ep.pursuer_velocities)
    np.testing.assert_array_equal(back.pursuers, ep.pursuers)
    np.testing.assert_array_equal(back.pursuer_inputs, ep.pursuer_inputs)


def test_single_integrator_episode_files_have_no_velocities(tmp_path):
    ep = simulate(Scenario.paper(), "direct-charge", "straight", seed=0, max_steps=5)
    assert ep.pursuer_velocities is None
    p = ep.save(tmp_path / "ep.json")
    data = json.loads(p.read_text())
    assert "pursuer_velocities" not in data and data["schema"] == "encircle.episode/1"
    assert load_episode(p).pursuer_velocities is None


def test_same_seed_same_bits():
    sc = di_paper(pursuer_velocities=np.full((5, 2), -0.2), max_steps=40)
    a = simulate(sc, "voronoi", "random", seed=5)
    b = simulate(sc, "voronoi", "random", seed=5)
    np.testing.assert_array_equal(a.pursuers, b.pursuers)
    np.testing.assert_array_equal(a.pursuer_velocities, b.pursuer_velocities)
    np.testing.assert_array_equal(a.evader, b.evader)


def test_observation_make_checks_velocities():
    obs = Observation.make(0, [0, 0], [[1, 2], [3, 4]], [[0, 0], [0.5, 0]])
    assert obs.pursuer_velocities is not None and obs.pursuer_velocities.shape == (2, 2)
    with pytest.raises(ValidationError, match="shape of pursuers"):
        Observation.make(0, [0, 0], [[1, 2], [3, 4]], [[0, 0]])
