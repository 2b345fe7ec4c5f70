"""Algorithm 2 on the paper scenario, the assignment rule, failures, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from encircle import (
    EVADERS,
    InfeasibleError,
    NotEncircledError,
    Scenario,
    ValidationError,
    simulate,
)
from encircle.partition import AnglePartition
from encircle.strategies import EGPTubeMPC


@pytest.mark.slow
@pytest.mark.parametrize("norm", ["inf", "2"])
@pytest.mark.parametrize("evader", EVADERS.names())
def test_paper_scenario_keeps_encirclement_and_captures(norm: str, evader: str) -> None:
    s = Scenario.paper(norm)  # type: ignore[arg-type]
    ep = simulate(s, "egp-tmpc", evader, seed=0)
    assert ep.captured, ep.summary()
    assert ep.capture_step is not None and ep.capture_step <= s.max_steps
    assert ep.encirclement_kept, ep.summary()
    assert np.all(ep.hull_margin[: ep.capture_step + 1] >= 0.0)
    assert ep.solver_failures == 0


@pytest.mark.parametrize("norm", ["inf", "2"])
@pytest.mark.parametrize("strategy", ["egp-tmpc", "egp-tmpc-paper"])
def test_guardians_stay_in_their_sectors(norm: str, strategy: str) -> None:
    """The fixed assignment: the t=0 guardians hold their closed sectors at every step."""
    s = Scenario.paper(norm)  # type: ignore[arg-type]
    ep = simulate(s, strategy, "widest-gap", seed=0)
    egp = ep.info["egp"]
    held = ep.info.get("partition", egp)  # egp-tmpc: the centred boundaries it holds
    part = AnglePartition(held["start"], np.array(held["widths"]))
    guardians = ep.info["guardians"]
    assert guardians == egp["pursuers"]
    for m, g in enumerate(guardians):
        A = part.halfplanes(m)
        rel = ep.pursuers[:, g] - ep.evader
        assert np.all(rel @ A.T <= 0.0)


@pytest.mark.slow
def test_direct_charge_loses_encirclement() -> None:
    """The baseline breaks encirclement on the paper scenario (straight and widest-gap)."""
    s = Scenario.paper()
    lost = {
        ev: not simulate(s, "direct-charge", ev, seed=0).encirclement_kept for ev in EVADERS.names()
    }
    assert lost["straight"] and lost["widest-gap"], lost


def test_equal_speeds_hold_encirclement() -> None:
    s = Scenario.paper().with_(pursuer_speed=1.0, max_steps=300)
    ep = simulate(s, "egp-tmpc", "widest-gap", seed=0)
    assert ep.info["tube_mode"] == "hold"
    assert ep.encirclement_kept


def test_injected_solver_failures_keep_encirclement() -> None:
    s = Scenario.paper()
    strat = EGPTubeMPC(s.tube)

    class Injecting(EGPTubeMPC):
        def act(self, observation):  # type: ignore[no-untyped-def]
            if observation.t % 5 == 1:
                for tube in self.tubes:
                    tube.inject_failures(2)
            return super().act(observation)

    strat = Injecting(s.tube)
    ep = simulate(s, strat, "widest-gap", seed=0)
    assert ep.solver_failures > 0
    assert ep.encirclement_kept and ep.captured


def test_not_encircled_start_is_rejected() -> None:
    s = Scenario(pursuers=[[1, 1], [2, 1], [1, 2], [3, 3]], evader=[0, 0], capture_radius=0.1)
    with pytest.raises(NotEncircledError, match="not strictly encircled"):
        simulate(s, "egp-tmpc", "straight")


def test_too_few_pursuers_is_rejected() -> None:
    s = Scenario(pursuers=[[10, 0], [-10, 10], [-10, -10]], evader=[0, 0])
    with pytest.raises(ValidationError, match="at least 4 pursuers"):
        simulate(s, "egp-tmpc", "straight")


def test_slower_pursuers_are_rejected() -> None:
    s = Scenario.paper().with_(pursuer_speed=0.9)
    with pytest.raises(ValidationError, match="pursuer_speed"):
        simulate(s, "egp-tmpc", "straight")


def test_guardian_too_close_to_start() -> None:
    # directions 10, 30, 200, 210 deg force a 30-degree sector [0, 30] for the pursuer at
    # 10 deg; its tightened cone's apex is at (4.46, 1), out of reach from radius 1
    ang = np.radians([10.0, 30.0, 200.0, 210.0])
    r = np.array([1.0, 50.0, 50.0, 50.0])
    s = Scenario(
        pursuers=np.column_stack([r * np.cos(ang), r * np.sin(ang)]),
        evader=[0, 0],
        capture_radius=0.1,
    )
    with pytest.raises(InfeasibleError, match="sector 0 pursuer 0: tube QP infeasible"):
        simulate(s, "egp-tmpc-paper", "straight")


def test_more_sectors() -> None:
    s = Scenario.paper()
    ep = simulate(s, EGPTubeMPC(s.tube, sectors=5), "widest-gap", seed=0)
    assert len(ep.info["guardians"]) == 5 and ep.info["chasers"] == []
    assert ep.encirclement_kept and ep.captured
