"""What a hand-driven loop (``docs/extending.md``) may hand the built-in parts: refused, named.

A strategy's or an evader's ``reset`` given no :class:`~encircle.Limits`, an observation
with a NaN, a step that is not a non-negative integer, an evader's input of the wrong
shape: each is a :class:`~encircle.ValidationError` naming the field and the value, never
an ``AttributeError`` from deep inside or a move made of a NaN.
"""

from __future__ import annotations

import numpy as np
import pytest

import encircle
from encircle import Observation, Scenario, ValidationError
from encircle.evaders.advanced import MAX_HEADINGS

PAPER = Scenario.paper()
E = np.asarray(PAPER.evader, dtype=float)
P = np.asarray(PAPER.pursuers, dtype=float)


@pytest.mark.parametrize("name", sorted(encircle.STRATEGIES))
@pytest.mark.parametrize("limits", [None, {"pursuer": 1.1}, 1.0])
def test_a_strategy_reset_without_limits_names_them(name: str, limits: object) -> None:
    strategy = encircle.make_strategy(name, PAPER)
    with pytest.raises(ValidationError, match=rf"^{name}: limits must be an encircle"):
        strategy.reset(Observation.make(0, E, P), limits, np.random.default_rng(0))  # type: ignore[arg-type]


@pytest.mark.parametrize("name", sorted(encircle.EVADERS))
def test_an_evader_reset_without_limits_names_them(name: str) -> None:
    evader = encircle.make_evader(name)
    with pytest.raises(ValidationError, match=r"limits must be an encircle.*got NoneType None"):
        evader.reset(Observation.make(0, E, P), None, np.random.default_rng(0))  # type: ignore[arg-type]


@pytest.mark.parametrize("name", sorted(encircle.EVADERS))
def test_every_evader_refuses_an_observation_with_a_nan(name: str) -> None:
    evader = encircle.make_evader(name)
    evader.reset(Observation.make(0, E, P), PAPER.limits, np.random.default_rng(0))
    bad = P.copy()
    bad[1, 0] = np.nan
    with pytest.raises(ValidationError, match=r"observation\.pursuers\[1\] must be finite"):
        evader(Observation(1, E, bad))
    # the same evader answers the checked observation
    u = np.asarray(evader(Observation.make(1, E, P)), dtype=float)
    assert u.shape == (2,) and np.isfinite(u).all()


@pytest.mark.parametrize("name", sorted(encircle.STRATEGIES))
def test_a_strategy_reset_on_a_nan_observation_names_the_field(name: str) -> None:
    bad = P.copy()
    bad[2, 1] = np.inf
    strategy = encircle.make_strategy(name, PAPER)
    with pytest.raises(ValidationError, match=r"observation\.pursuers\[2\] must be finite"):
        strategy.reset(Observation(0, E, bad), PAPER.limits, np.random.default_rng(0))


@pytest.mark.parametrize(
    ("t", "text"),
    [
        (1.5, "t must be an integer, got 1.5"),
        (-1, "t must be >= 0, got -1"),
        ("3", "t must be an integer, got '3'"),
        (True, "t must be an integer, got True"),
    ],
)
def test_observation_make_checks_the_step(t: object, text: str) -> None:
    with pytest.raises(ValidationError, match=text):
        Observation.make(t, E, P)  # type: ignore[arg-type]


def test_observation_make_keeps_integer_steps() -> None:
    assert Observation.make(np.int64(7), E, P).t == 7
    assert type(Observation.make(np.int64(7), E, P).t) is int


def test_an_evader_returning_none_shows_it() -> None:
    with pytest.raises(ValidationError, match=r"returned .*need \(2,\).*None"):
        encircle.simulate(PAPER, "direct-charge", lambda obs: None, seed=0, max_steps=3)


def test_max_min_headings_are_bounded() -> None:
    encircle.make_evader("max-min", headings=MAX_HEADINGS)
    with pytest.raises(
        ValidationError, match=rf"headings must be <= {MAX_HEADINGS}, got 1000000000"
    ):
        encircle.make_evader("max-min", headings=10**9)


def test_geometry_beyond_its_bound_names_the_value() -> None:
    with pytest.raises(ValidationError, match=r"within \+-1e\+150 .*, got 9e\+201$"):
        encircle.hull_margin(P * 1e200, E)
