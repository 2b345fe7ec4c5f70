"""encircle.testing: the conformance checks pass on every registered component and catch breaks."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import encircle
from encircle.errors import ConformanceError
from encircle.strategies import DirectCharge, PursuitStrategy
from encircle.testing import check_evader, check_strategy


@pytest.mark.parametrize("name", encircle.STRATEGIES.names())
def test_every_registered_strategy_conforms(name: str) -> None:
    check_strategy(name)


@pytest.mark.parametrize("name", [n for n in encircle.EVADERS.names() if n != "lookahead"])
def test_every_registered_evader_conforms(name: str) -> None:
    check_evader(name)


def test_lookahead_conforms_on_one_scenario() -> None:  # ~100x a step of the others
    check_evader("lookahead", scenarios=[encircle.Scenario.paper()], steps=4)


class _WrongShape(DirectCharge):
    def act(self, observation):  # type: ignore[no-untyped-def]
        return super().act(observation)[:-1]


class _Unseeded(DirectCharge):
    """Ignores the generator it is given: not reproducible."""

    def act(self, observation):  # type: ignore[no-untyped-def]
        u = super().act(observation)
        return u * np.random.default_rng().uniform(0.5, 1.0)


class _Unpicklable(DirectCharge):
    def reset(self, observation, limits, rng):  # type: ignore[no-untyped-def]
        super().reset(observation, limits, rng)
        self.lock = threading.Lock()


class _TooFast(DirectCharge):
    def act(self, observation):  # type: ignore[no-untyped-def]
        return 2.0 * super().act(observation)


@pytest.mark.parametrize(
    ("cls", "match"),
    [
        (_WrongShape, "shape"),
        (_Unseeded, "same seed"),
        (_Unpicklable, "pickle"),
        (_TooFast, "outside"),
    ],
)
def test_broken_strategies_are_caught(cls: type[PursuitStrategy], match: str) -> None:
    with pytest.raises(ConformanceError, match=match):
        check_strategy(cls)


def test_not_a_strategy_is_caught() -> None:
    with pytest.raises(ConformanceError, match="not a PursuitStrategy"):
        check_strategy(lambda: object())  # type: ignore[arg-type,return-value]


def test_broken_evaders_are_caught() -> None:
    with pytest.raises(ConformanceError, match="non-finite"):
        check_evader(lambda: lambda obs: np.array([np.nan, 0.0]))
    with pytest.raises(ConformanceError, match="shape"):
        check_evader(lambda: lambda obs: np.zeros(3))
    with pytest.raises(ConformanceError, match="same seed"):
        check_evader(lambda: lambda obs: np.random.default_rng().normal(size=2))


def test_a_conformance_error_is_an_encircle_error() -> None:
    assert issubclass(ConformanceError, encircle.EncircleError)


def test_an_evader_policy_itself_is_checked() -> None:
    # a callable that takes the observation is the evader, not a factory of evaders
    check_evader(lambda observation: np.zeros(2))

    def broken(observation: object) -> np.ndarray:
        return np.full(2, np.nan)

    with pytest.raises(ConformanceError, match="returned a non-finite input"):
        check_evader(broken)
