"""Strategies used by hand: observations built with ``Observation(...)`` (which checks
nothing) are checked before a strategy acts, and egp-tmpc says when observations leave
the game's model (a teleport) instead of going on as if its guarantee held."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from tests.references import scaled

import encircle
from encircle import Observation, Scenario
from encircle.errors import GuaranteeWarning, InfeasibleError, ValidationError
from encircle.strategies import make_strategy

STRATEGIES = ("egp-tmpc", "egp-tmpc-paper", "voronoi", "direct-charge")


def _started(name: str, scenario: Scenario | None = None) -> tuple[object, Scenario]:
    sc = scenario or Scenario.paper()
    s = make_strategy(name, sc)
    s.reset(Observation.make(0, sc.evader, sc.pursuers), sc.limits, np.random.default_rng(0))
    return s, sc


@pytest.mark.parametrize("name", STRATEGIES)
@pytest.mark.parametrize(
    ("where", "value", "field"),
    [
        ("evader", math.nan, r"observation\.evader must be finite, got \[nan, 0\.0\]"),
        ("evader", math.inf, r"observation\.evader must be finite"),
        ("pursuer", math.nan, r"observation\.pursuers\[1\] must be finite"),
        ("pursuer", -math.inf, r"observation\.pursuers\[1\] must be finite"),
    ],
)
def test_non_finite_observations_are_refused(
    name: str, where: str, value: float, field: str
) -> None:
    s, sc = _started(name)
    e = np.array(sc.evader, dtype=float)
    p = np.array(sc.pursuers, dtype=float)
    if where == "evader":
        e[0] = value
    else:
        p[1, 0] = value
    with pytest.raises(ValidationError, match=f"^{name}: {field}"):
        s.act(Observation(1, e, p))  # type: ignore[attr-defined]


@pytest.mark.parametrize("name", STRATEGIES)
def test_observations_of_lists_or_wrong_shapes_are_refused(name: str) -> None:
    s, sc = _started(name)
    p = np.array(sc.pursuers, dtype=float)
    with pytest.raises(ValidationError, match=r"observation\.evader must have shape \(2,\)"):
        s.act(Observation(1, np.zeros(3), p))  # type: ignore[attr-defined]
    with pytest.raises(ValidationError, match=r"observation\.pursuers must have shape \(N, 2\)"):
        s.act(Observation(1, np.zeros(2), p.ravel()))  # type: ignore[attr-defined]
    with pytest.raises(ValidationError, match=r"observation\.evader must be an array of numbers"):
        s.act(Observation(1, np.array(["a", "b"]), p))  # type: ignore[attr-defined]


def test_observations_of_lists_are_refused() -> None:
    s, sc = _started("direct-charge")
    lists = Observation(1, list(sc.evader), [list(r) for r in sc.pursuers])  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match=r"observation\.evader must be a NumPy array .*make"):
        s.act(lists)  # type: ignore[attr-defined]


def _replay(name: str, seed: int, evader: str) -> tuple[encircle.Episode, list[np.ndarray]]:
    """The observations of a played episode, acted on by hand by a fresh strategy."""
    sc = Scenario.paper()
    ep = encircle.simulate(sc, name, evader, seed=seed, max_steps=40)
    s, _ = _started(name)
    inputs = []
    for t in range(ep.steps):
        obs = Observation.make(t, ep.evader[t], ep.pursuers[t])
        inputs.append(np.asarray(s.act(obs)))  # type: ignore[attr-defined]
    return ep, inputs


@pytest.mark.parametrize("evader", ["widest-gap", "random", "dominance"])
def test_a_game_that_follows_the_model_never_warns(evader: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", GuaranteeWarning)
        ep, inputs = _replay("egp-tmpc", 3, evader)
    # and by hand, the same inputs as the game (the strategy is a pure function of what it saw)
    assert np.array_equal(np.stack(inputs), ep.pursuer_inputs)


def test_a_teleport_warns_once_and_inputs_stay_valid() -> None:
    s, sc = _started("egp-tmpc")
    U = sc.limits.pursuer
    e = np.array(sc.evader, dtype=float)
    p = np.array(sc.pursuers, dtype=float)
    with pytest.warns(GuaranteeWarning, match=r"moved 200 in 1 step\(s\).*no longer holds"):
        u = s.act(Observation.make(1, e + np.array([200.0, 0.0]), p))  # type: ignore[attr-defined]
    assert np.all(np.isfinite(u)) and all(U.contains(row) for row in u)
    with warnings.catch_warnings():
        warnings.simplefilter("error", GuaranteeWarning)  # once an episode
        s.act(Observation.make(2, e - np.array([200.0, 0.0]), p))  # type: ignore[attr-defined]
    # a new episode warns again
    s.reset(Observation.make(0, sc.evader, sc.pursuers), sc.limits, np.random.default_rng(0))  # type: ignore[attr-defined]
    with pytest.warns(GuaranteeWarning):
        s.act(Observation.make(1, e + np.array([0.0, 1.5]), p))  # type: ignore[attr-defined]


def test_the_bound_counts_skipped_steps_and_the_noise() -> None:
    s, sc = _started("egp-tmpc")
    e = np.array(sc.evader, dtype=float)
    p = np.array(sc.pursuers, dtype=float)
    with warnings.catch_warnings():
        warnings.simplefilter("error", GuaranteeWarning)
        # 3 steps later the evader may be 3 u_e away (box norm: per coordinate)
        s.act(Observation.make(3, e + np.array([3.0, -3.0]), p))  # type: ignore[attr-defined]
        # asking again about a step already seen is not a move
        s.act(Observation.make(3, e + np.array([2.0, -3.0]), p))  # type: ignore[attr-defined]
    noisy = Scenario.paper().with_(position_noise=0.25, pursuer_speed=2.5)
    n, nsc = _started("egp-tmpc", noisy)
    e = np.array(nsc.evader, dtype=float)
    p = np.array(nsc.pursuers, dtype=float)
    with warnings.catch_warnings():
        warnings.simplefilter("error", GuaranteeWarning)
        n.act(Observation.make(1, e + np.array([1.5, 0.0]), p))  # u_e + 2 * 0.25: allowed  # type: ignore[attr-defined]
    with pytest.warns(GuaranteeWarning, match="moved 1.50001"):
        n.act(Observation.make(2, e + np.array([3.00001, 0.0]), p))  # type: ignore[attr-defined]


def test_paper_formulation_far_from_unit_speeds_says_why() -> None:
    k = 1e20
    sc = Scenario.paper()
    big = scaled(sc, k)
    with pytest.raises(InfeasibleError, match=r"^egp-tmpc-paper cannot start: .*scenario's units"):
        encircle.simulate(big, "egp-tmpc-paper", "straight", seed=0, max_steps=3)
    assert encircle.simulate(big, "egp-tmpc", "straight", seed=0, max_steps=3).encirclement_kept
