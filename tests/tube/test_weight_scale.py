"""Tube weights of any magnitude: only their ratios matter (eq. (TMPCOp)'s minimiser).

Scaling ``Q``, ``R`` and ``P`` by one positive constant scales the cost and leaves the
optimum where it is, so the games must be the same. Before the tube brought the weights'
magnitude into a fixed band (by a power of two, exact), ``Q = 1e14 I`` reported a feasible
start infeasible and ``Q = 1e-20 I`` was refused as "not positive definite".
"""

from __future__ import annotations

import numpy as np
import pytest

from encircle import Scenario, TubeSettings, simulate
from encircle.errors import ScenarioError
from encircle.tube.controller import WEIGHT_BAND, _weights_bytes

PAPER = Scenario.paper()


@pytest.mark.parametrize("c", [1e-300, 1e-20, 1e-7, 1e7, 1e14, 1e20, 1e100, 1e300])
@pytest.mark.parametrize("strategy", ["egp-tmpc", "egp-tmpc-paper"])
def test_scaled_weights_play_the_same_game(c: float, strategy: str) -> None:
    ref = simulate(PAPER, strategy, "widest-gap", seed=0)
    ep = simulate(PAPER.with_(tube=TubeSettings(Q=c, P=3 * c)), strategy, "widest-gap", seed=0)
    assert ep.capture_step == ref.capture_step
    assert ep.encirclement_kept and ep.solver_failures == 0
    # the solver's answers agree to its own tolerances, not bit for bit
    np.testing.assert_allclose(ep.pursuers, ref.pursuers, rtol=0, atol=1e-9)


def test_weights_inside_the_band_are_used_as_they_are() -> None:
    s = TubeSettings()  # the paper's Q = I, R = 0, P = 3I
    want = np.stack([np.eye(2), np.zeros((2, 2)), 3 * np.eye(2)]).tobytes()
    assert _weights_bytes(s) == want
    big = TubeSettings(Q=2.0**WEIGHT_BAND, R=0.0, P=2.0**WEIGHT_BAND)
    assert (
        _weights_bytes(big)
        == np.stack(
            [2.0**WEIGHT_BAND * np.eye(2), np.zeros((2, 2)), 2.0**WEIGHT_BAND * np.eye(2)]
        ).tobytes()
    )


def test_weights_outside_the_band_are_scaled_by_a_power_of_two() -> None:
    s = TubeSettings(Q=[[3e14, 1e14], [1e14, 2e14]], R=5e13, P=9e14)
    got = np.frombuffer(_weights_bytes(s)).reshape(3, 2, 2)
    Q, R, P = (np.asarray(m, dtype=float) for m in (s.Q, s.R, s.P))
    k = got[2, 0, 0] / P[0, 0]
    assert k == 2.0 ** round(np.log2(k))  # a power of two
    assert 1.0 <= got.max() < 2.0
    np.testing.assert_array_equal(got, np.stack([Q, R, P]) * k)  # exact: no rounding


def test_tiny_weights_are_positive_definite_and_near_singular_ones_are_not() -> None:
    TubeSettings(Q=1e-20, P=1e-20)  # as definite as I: accepted
    with pytest.raises(ScenarioError, match=r"tube\.Q must be positive definite"):
        TubeSettings(Q=[[1.0, 0.0], [0.0, 1e-13]])
    with pytest.raises(ScenarioError, match=r"tube\.P must be positive definite"):
        TubeSettings(P=[[1e-20, 0.0], [0.0, 1e-33]])
    with pytest.raises(ScenarioError, match=r"tube\.Q must be symmetric"):
        TubeSettings(Q=[[1e-20, 1e-25], [0.0, 1e-20]])
