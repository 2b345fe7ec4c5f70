"""The Voronoi baseline warns when its virtual box is too small for the scenario's unit.

The box half-side (150 by default) is a length: the paper scenario measured in a unit a
hundred times smaller puts every bisector outside it, and the baseline plays Direct Charge.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import encircle
from encircle.batch import simulate_batch_table
from encircle.strategies.voronoi import VoronoiBoxWarning, box_unreached


def _scaled(s: float) -> encircle.Scenario:
    base = encircle.Scenario.paper()
    return base.with_(
        pursuers=np.array(base.pursuers) * s,
        pursuer_speed=1.1 * s,
        evader_speed=1.0 * s,
        capture_radius=5.0 * s,
    )


def test_box_unreached_against_a_brute_force_of_the_box():
    # a bisector {x : d.(x - e) = |d|^2/2} misses the box iff every corner is short of it
    rng = np.random.default_rng(2)
    b = 10.0
    corners = np.array([[b, b], [b, -b], [-b, b], [-b, -b]])
    P = rng.uniform(-60.0, 60.0, size=(400, 1, 2))
    E = np.zeros((400, 2))
    P[:5] = 0.0  # pursuers on the evader: no bisector, never "unreached"
    got = box_unreached(E, P, b)[:, 0]
    d = P[:, 0, :]
    reach = (corners @ d.T).max(axis=0)  # max of d.x over the box
    want = reach < 0.5 * (d**2).sum(axis=1)
    assert np.array_equal(got, want)


def test_the_paper_unit_does_not_warn_and_a_small_unit_does():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        encircle.simulate(_scaled(1.0), "voronoi", "widest-gap", seed=0, max_steps=3)
        simulate_batch_table([_scaled(1.0)], "voronoi", "widest-gap", [0], max_steps=3)
    with pytest.warns(VoronoiBoxWarning, match=r"box_half_size=150\) misses the bisectors of 5 of"):
        encircle.simulate(_scaled(100.0), "voronoi", "widest-gap", seed=0, max_steps=3)
    with pytest.warns(VoronoiBoxWarning, match=r"misses the bisectors of 5 of the 5 pursuers"):
        simulate_batch_table([_scaled(100.0)], "voronoi", "widest-gap", [0], max_steps=3)
    # a box of the game's size plays the paper's game again
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        strategy = encircle.strategies.VoronoiPartition(box_half_size=1.5e4)
        ep = encircle.simulate(_scaled(100.0), strategy, "widest-gap", seed=0)
    ref = encircle.simulate(_scaled(1.0), "voronoi", "widest-gap", seed=0)
    assert ep.capture_step == ref.capture_step and ep.encirclement_kept == ref.encirclement_kept


def test_egp_tmpc_voronoi_guidance_does_not_warn():
    # a start 900 evader steps wide: its guidance's box (150 steps) misses every bisector,
    # which is the guidance's design (the box bounds the guidance, not the encirclement)
    base = encircle.Scenario.paper()
    sc = base.with_(pursuers=np.array(base.pursuers) * 10.0)
    with pytest.warns(VoronoiBoxWarning, match="misses the bisectors"):
        encircle.simulate(sc, "voronoi", "widest-gap", seed=0, max_steps=1)
    strategy = encircle.make_strategy("egp-tmpc", sc, guidance="voronoi")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ep = encircle.simulate(sc, strategy, "widest-gap", seed=0, max_steps=5)
    assert ep.steps == 5


def test_warn_box_false_is_kept_by_the_batched_engine_and_must_be_a_bool():
    base = encircle.Scenario.paper()
    big = base.with_(pursuers=np.array(base.pursuers) * 10.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        simulate_batch_table(
            [big] * 3,
            "voronoi",
            "straight",
            [0, 1, 2],
            max_steps=3,
            strategy_options={"warn_box": False},
        )
    with pytest.warns(VoronoiBoxWarning):
        simulate_batch_table([big] * 3, "voronoi", "straight", [0, 1, 2], max_steps=3)
    with pytest.raises(encircle.ValidationError, match="warn_box must be True or False, got 'no'"):
        encircle.strategies.VoronoiPartition(warn_box="no")  # type: ignore[arg-type]
