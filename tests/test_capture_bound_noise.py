"""The capture-time bound under input noise: the pursuers' true reach is u_p + input_noise.

Checked independently (closed-form distances to the reachable boxes / disks, and games
where a pursuer plays a constant intercept input and the noise pushes it along).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import encircle
from encircle.capture_bound import capture_time_bound, capture_time_bound_at, pursuer_reach
from encircle.errors import EncircleError, ValidationError
from encircle.evaders import DominanceEvader
from encircle.game import Game
from encircle.scenario import Limits
from encircle.sets import InputSet
from encircle.strategies.base import PursuitStrategy

NORMS = ("inf", "2")


def _clear(d: np.ndarray, w: np.ndarray, s: int, reach: float, rc: float, norm: str) -> float:
    """min_i dist_2(e(0) + s w, p_i(0) + s B(reach)) - r_c, from the evader's frame."""
    y = s * np.asarray(w, float)[None, :] - np.asarray(d, float)
    if norm == "2":
        dist = np.maximum(np.hypot(y[:, 0], y[:, 1]) - s * reach, 0.0)
    else:
        dist = np.hypot(*(y - np.clip(y, -s * reach, s * reach)).T)
    return float(dist.min() - rc)


def _first_reach(d, w, reach, rc, norm, limit=10_000) -> int:
    for s in range(1, limit):
        if _clear(d, w, s, reach, rc, norm) <= 0:
            return s
    return limit


@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize("nu", [0.05, 0.3, 1.0])
def test_no_pursuer_with_the_noisy_reach_captures_before_the_bound(norm, nu):
    sc = encircle.Scenario.paper(norm).with_(input_noise=nu)
    b = capture_time_bound(sc)
    d = sc.pursuers - sc.evader
    reach = sc.pursuer_speed + nu
    # valid: the escape survives every step before the bound against the true reach
    for s in range(1, b.steps):
        assert _clear(d, b.direction, s, reach, sc.capture_radius, norm) > 0, s
    # and it is the open-loop value: no velocity of a dense grid of W survives longer
    ue = min(sc.evader_speed, reach)
    ang = np.linspace(0, 2 * np.pi, 361)[:-1]
    ring = np.column_stack([np.cos(ang), np.sin(ang)])
    if norm == "inf":
        ring = ring / np.abs(ring).max(axis=1, keepdims=True)
    grid = np.concatenate([ring * ue * r for r in (1.0, 0.8, 0.5, 0.2)] + [np.zeros((1, 2))])
    worst = max(_first_reach(d, w, reach, sc.capture_radius, norm) for w in grid)
    assert worst <= b.steps
    # the noise matters: without it the same escape survives strictly longer
    assert b.steps < capture_time_bound(sc.with_(input_noise=0.0)).steps


def test_position_noise_does_not_change_the_bound():
    sc = encircle.Scenario.paper()
    a = capture_time_bound(sc)
    b = capture_time_bound(sc.with_(position_noise=3.0))
    assert (a.steps, a.direction.tolist()) == (b.steps, b.direction.tolist())


def test_pursuer_reach_is_the_sum_and_exact_without_noise():
    assert pursuer_reach(1.1, 0.0) == 1.1
    assert pursuer_reach(1.1, 0.3) == 1.1 + 0.3


class _Intercept(PursuitStrategy):
    """Every pursuer plays, at full speed, the constant input toward a point of the path."""

    name = "intercept"

    def __init__(self, aim: np.ndarray) -> None:
        self.aim = np.asarray(aim, float)

    def reset(self, observation, limits, rng) -> None:
        U = limits.pursuer
        v = self.aim[None, :] - np.asarray(observation.pursuers)
        n = U.norm_of(v)
        self.u = v * (U.radius / n)[:, None]

    def act(self, observation) -> np.ndarray:
        return self.u.copy()


@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize("mode", ["uniform", "adversarial"])
def test_intercepting_pursuers_with_noise_never_capture_before_the_bound(norm, mode):
    sc = encircle.Scenario.paper(norm).with_(input_noise=0.3, noise=mode)
    b = capture_time_bound(sc)
    w = b.direction.copy()
    old = capture_time_bound(sc.with_(input_noise=0.0)).steps
    early = []
    for seed in range(8):
        for k in (old - 5, old, old + 5):  # aim at where the escape is around step k
            ep = encircle.simulate(
                sc, _Intercept(sc.evader + k * w), lambda obs, w=w: w, seed=seed, max_steps=old + 10
            )
            if ep.captured:
                assert ep.capture_step >= b.steps, (seed, k, ep.capture_step, b.steps)
                early.append(ep.capture_step < old)
    if mode == "uniform" and norm == "inf":
        # the repro: with u_p alone the bound (78) was beaten by the noise
        assert any(early)


def test_dominance_evader_uses_the_noisy_reach():
    sc = encircle.Scenario.paper().with_(input_noise=0.3)
    ev = DominanceEvader()
    obs = Game.observe(0, np.array(sc.evader), np.array(sc.pursuers))
    ev.reset(obs, sc.limits, np.random.default_rng(0))
    ev(obs)
    assert ev.last_bound is not None
    assert ev.last_bound.steps == capture_time_bound(sc).steps


def test_huge_speeds_are_refused_without_warnings():
    lim = Limits(InputSet(1e308, "inf"), InputSet(1.0, "inf"), 5.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValidationError, match=r"limits\.pursuer\.radius"):
            capture_time_bound_at([[10.0, 0.0]], [0.0, 0.0], lim)
        with pytest.raises(EncircleError):
            encircle.Scenario.paper().with_(pursuer_speed=1e308)
