"""Scenario ranges: lengths the game cannot keep finite, or too small for its tolerance."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import encircle
from encircle.errors import EncircleError, ScenarioError
from encircle.scenario import MAX_LENGTH, MIN_LENGTH, Scenario
from encircle.strategies.voronoi import VoronoiBoxWarning

PAPER = Scenario.paper()


def _scaled(s: float, norm: str = "inf") -> Scenario:
    b = Scenario.paper(norm)
    return b.with_(
        pursuers=b.pursuers * s,
        evader=b.evader * s,
        pursuer_speed=b.pursuer_speed * s,
        evader_speed=b.evader_speed * s,
        capture_radius=b.capture_radius * s,
    )


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"capture_radius": 1e308}, "capture_radius"),
        ({"position_noise": 1e308}, "position_noise"),
        ({"input_noise": 1e308}, "input_noise"),
        ({"encirclement_margin": 1e200}, "encirclement_margin"),
        ({"pursuer_speed": 1e308, "evader_speed": 1e307}, "pursuer_speed"),
        ({"pursuer_speed": 2.0, "evader_speed": 1e100}, "evader_speed"),
        ({"pursuers": PAPER.pursuers * 1e306}, "pursuers"),
        ({"evader": [0.0, 1e80]}, "evader"),
        ({"evaders": [[0.0, 0.0], [1e80, 0.0]]}, "evaders"),
        ({"dynamics": "double-integrator", "accel_limit": 1e100}, "accel_limit"),
        ({"capture_radius": 1e-7}, "capture_radius"),
        ({"pursuer_speed": 1e-7, "evader_speed": 0.0}, "pursuer_speed"),
        ({"evader_speed": 5e-7}, "evader_speed"),
    ],
)
def test_out_of_range_lengths_are_refused_naming_the_field(changes, field):
    with pytest.raises(ScenarioError, match=field) as info:
        PAPER.with_(**changes)
    assert "1e+75" in str(info.value) or "1e-06" in str(info.value)


def test_the_bounds_themselves_are_accepted():
    PAPER.with_(capture_radius=MAX_LENGTH, position_noise=MAX_LENGTH)
    PAPER.with_(pursuer_speed=MIN_LENGTH, evader_speed=0.0, capture_radius=MIN_LENGTH)
    PAPER.with_(evader_speed=0.0)  # a standing evader is a valid game
    di = PAPER.with_(
        dynamics="double-integrator", accel_limit=0.3, pursuer_velocities=[[1.0, 0]] * 5
    )
    assert di.pursuer_velocities.shape == (5, 2)


def test_toml_is_checked_too(tmp_path):
    text = PAPER.with_(capture_radius=1.0).to_toml()
    text = text.replace("capture_radius = 1.0", "capture_radius = 1e300")
    p = tmp_path / "big.toml"
    p.write_text(text)
    with pytest.raises(ScenarioError, match="capture_radius"):
        Scenario.from_toml(p)


EXTREMES = {
    "scaled": _scaled(MAX_LENGTH / 90),
    "scaled-2": _scaled(MAX_LENGTH / 90, "2"),
    "capture_radius": PAPER.with_(capture_radius=MAX_LENGTH),
    "position_noise": PAPER.with_(position_noise=MAX_LENGTH, noise="adversarial"),
    "input_noise": PAPER.with_(input_noise=MAX_LENGTH),
    "speeds": PAPER.with_(pursuer_speed=MAX_LENGTH, evader_speed=MAX_LENGTH / 10),
    # the evader at the largest coordinate, with speeds whose moves resolve there
    # (tests/test_scenario_resolution.py)
    "evader": PAPER.with_(
        evader=[MAX_LENGTH, -MAX_LENGTH], pursuer_speed=1.1e63, evader_speed=1e63
    ),
    "di": PAPER.with_(
        dynamics="double-integrator", accel_limit=MAX_LENGTH, pursuer_speed=MAX_LENGTH
    ),
    "small": _scaled(MIN_LENGTH),
}


@pytest.mark.parametrize("case", sorted(EXTREMES))
@pytest.mark.parametrize("evader", ["straight", "widest-gap"])
def test_every_strategy_plays_or_refuses_cleanly_at_the_extremes(case, evader):
    sc = EXTREMES[case]
    for strategy in encircle.STRATEGIES:
        outcomes = []
        for play in (
            lambda s=strategy: encircle.simulate(sc, s, evader, seed=0, max_steps=3),
            lambda s=strategy: encircle.simulate_batch([sc], s, evader, seeds=[0], max_steps=3),
        ):
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                # a scaled game's Voronoi box (150 length units) misses every bisector: the
                # baseline says so (not a floating-point warning)
                warnings.simplefilter("ignore", VoronoiBoxWarning)
                try:
                    play()
                    outcomes.append("ok")
                except EncircleError as exc:
                    outcomes.append(type(exc).__name__)
        # the batched engine and simulate agree on whether the game can be played
        assert (outcomes[0] == "ok") == (outcomes[1] == "ok"), (strategy, outcomes)


def test_scaling_down_to_the_floor_does_not_change_a_game():
    ref = encircle.simulate(PAPER, "voronoi", "widest-gap", seed=0, max_steps=120)
    small = encircle.simulate(_scaled(1e-6 / 1.0), "voronoi", "widest-gap", seed=0, max_steps=120)
    assert small.capture_step == ref.capture_step
    assert np.array_equal(small.encircled, ref.encircled)


@pytest.mark.parametrize("changes", [{"position_noise": 1e10}, {"input_noise": 1e70}])
def test_egp_tmpc_reports_noise_too_large_for_the_speed_first(changes):
    # the observed start is not encircled either (noise of 1e10 moves every point far
    # away); the cause reported must be the speed condition, not that symptom
    with pytest.raises(encircle.ValidationError, match=r"4\*position_noise"):
        encircle.simulate(PAPER.with_(**changes), "egp-tmpc", "straight", seed=0, max_steps=3)
