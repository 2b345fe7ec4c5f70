"""Non-numeric inputs of a strategy or an evader: a ValidationError naming the player."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import encircle
from encircle.errors import ValidationError
from encircle.game import check_evader_input, check_pursuer_inputs, numeric_array
from encircle.sets import InputSet
from encircle.strategies.base import PursuitStrategy

BAD = [
    [[1j, 0.0]] * 5,
    np.full((5, 2), 1j),
    "fast",
    [["1", "0"]] * 5,
    np.array([["a", "b"]] * 5),
    [[1.0, 0.0], [1.0]],
]


class _Returns(PursuitStrategy):
    name = "returns-this"

    def __init__(self, value):
        self.value = value

    def reset(self, observation, limits, rng):
        pass

    def act(self, observation):
        return self.value


@pytest.mark.parametrize("value", BAD, ids=range(len(BAD)))
def test_check_pursuer_inputs_refuses_non_numeric(value):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # (no ComplexWarning dropping an imaginary part)
        with pytest.raises(ValidationError, match=r"strategy 'mine' returned non-numeric inputs"):
            check_pursuer_inputs(value, InputSet(1.1, "inf"), 5, "mine")


@pytest.mark.parametrize("value", BAD[:3], ids=range(3))
def test_simulate_names_the_strategy(value):
    with pytest.raises(ValidationError, match=r"strategy 'returns-this' returned non-numeric"):
        encircle.simulate(encircle.Scenario.paper(), _Returns(value), "straight", seed=0)


@pytest.mark.parametrize("value", [1j, [1j, 0.0], np.array([1j, 0]), "ab"])
def test_evader_non_numeric_is_named(value):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValidationError, match=r"evader 'ev' returned a non-numeric input"):
            check_evader_input(value, "ev")


def test_none_entries_are_refused_as_non_finite():
    with pytest.raises(ValidationError, match=r"strategy 'mine' returned non-finite inputs"):
        check_pursuer_inputs([[None, 0.0]] * 5, InputSet(1.1, "inf"), 5, "mine")


def test_numeric_inputs_are_unchanged():
    u = np.array([[0.5, -0.25]] * 5)
    assert check_pursuer_inputs(u, InputSet(1.1, "inf"), 5, "s") is u
    got = check_pursuer_inputs([[1, 0]] * 5, InputSet(1.1, "inf"), 5, "s")
    assert got.dtype == np.float64 and got.tolist() == [[1.0, 0.0]] * 5
    assert numeric_array(np.array([1, 2], dtype=np.int32), "x").tolist() == [1.0, 2.0]
    assert check_evader_input((1, 0), "e").tolist() == [1.0, 0.0]


def test_a_numeric_custom_strategy_still_plays():
    ep = encircle.simulate(
        encircle.Scenario.paper(), _Returns([[0.0, 0.0]] * 5), "straight", seed=0, max_steps=3
    )
    assert np.array_equal(ep.pursuers[-1], encircle.Scenario.paper().pursuers)
