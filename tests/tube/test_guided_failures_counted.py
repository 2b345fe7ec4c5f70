"""At u_p = u_e a guided projection that fails is a solver failure, not a designed hold.

The guided step of :meth:`encircle.tube.SectorTube.guided_xy` falls back on the held plan
both when ``F(x)`` is numerically empty (the designed hold of ``u_p = u_e``) and when the
projection does not answer; only the first is a hold.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import encircle
from encircle.strategies import PursuitStrategy


class _Injecting(PursuitStrategy):
    """egp-tmpc with failures injected into random guardians' tubes before some steps."""

    name = "injecting"

    def __init__(self, scenario: encircle.Scenario, rate: float, seed: int) -> None:
        self.inner = encircle.make_strategy("egp-tmpc", scenario)
        self.rate = rate
        self.rng = np.random.default_rng(seed)
        self.injected = 0

    def reset(self, observation: Any, limits: Any, rng: np.random.Generator) -> None:
        self.inner.reset(observation, limits, rng)

    def act(self, observation: Any) -> Any:
        for tube in self.inner.tubes:  # type: ignore[attr-defined]
            if self.rng.random() < self.rate:
                tube.inject_failures(1)
                self.injected += 1
        return self.inner.act(observation)

    def info(self) -> dict[str, Any]:
        return self.inner.info()

    @property
    def solver_failures(self) -> int:  # type: ignore[override]
        return self.inner.solver_failures  # type: ignore[return-value]


def _start(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 7))
    ang = rng.uniform(0, 2 * np.pi, n)
    r = rng.uniform(20, 80, n)
    return np.c_[r * np.cos(ang), r * np.sin(ang)]


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_injected_failures_at_equal_speeds_are_counted_as_failures(norm: str) -> None:
    sc = encircle.Scenario(
        pursuers=_start(906), evader=[0.0, 0.0], pursuer_speed=1.0, norm=norm, max_steps=150
    )
    clean = encircle.make_strategy("egp-tmpc", sc)
    encircle.simulate(sc, clean, "widest-gap", seed=6)
    assert sum(t.holds for t in clean.tubes) == 0  # type: ignore[attr-defined]
    strategy = _Injecting(sc, 0.3, 6)
    ep = encircle.simulate(sc, strategy, "widest-gap", seed=6)
    tubes = strategy.inner.tubes  # type: ignore[attr-defined]
    assert strategy.injected > 10
    # each guardian's tube answers once a step, so every injection is met: each one is a
    # failure, none a designed hold, and the episode reports them all
    assert sum(t.failures for t in tubes) == strategy.injected
    assert sum(t.holds for t in tubes) == 0
    assert ep.solver_failures == strategy.injected
    assert ep.encirclement_kept  # the held plan is still the recursively feasible one
