"""simulate_batch with double-integrator pursuers: the per-episode scalar fallback (issue 15).

A batch may mix single- and double-integrator scenarios; every episode must still be the
one :func:`encircle.simulate` records for its scenario, names and seed (bit for bit, in
the order of ``scenarios``), and the double-integrator ones must obey the zero-order hold
``p + v + a/2``, ``v + a`` (checked independently of the game code, from the recorded
accelerations).
"""

from __future__ import annotations

import numpy as np
import pytest

import encircle
from encircle.batch import simulate_batch, simulate_batch_table
from encircle.errors import NotEncircledError

SI = encircle.Scenario.paper()
SMALL = SI.with_(pursuers=SI.pursuers * 0.3, name="paper-small", max_steps=60)
DI = SI.with_(dynamics="double-integrator", accel_limit=0.3, pursuer_speed=1.2, max_steps=120)
DI2 = encircle.Scenario.paper("2").with_(
    dynamics="double-integrator", accel_limit=0.3, pursuer_speed=1.2, max_steps=40
)

FIELDS = (
    "pursuers",
    "evader",
    "pursuer_inputs",
    "evader_inputs",
    "hull_margin",
    "encircled",
    "nearest_distance",
)


def _same(ep: encircle.Episode, ref: encircle.Episode) -> None:
    assert (ep.capture_step, ep.captured, ep.seed) == (ref.capture_step, ref.captured, ref.seed)
    for name in FIELDS:
        a, b = getattr(ep, name), getattr(ref, name)
        assert a.shape == b.shape and a.tobytes() == b.tobytes(), name
    if ref.pursuer_velocities is None:
        assert ep.pursuer_velocities is None
    else:
        assert ep.pursuer_velocities is not None
        assert ep.pursuer_velocities.tobytes() == ref.pursuer_velocities.tobytes()
    assert (ep.strategy, ep.evader_policy, ep.info) == (ref.strategy, ref.evader_policy, ref.info)


@pytest.mark.parametrize(
    "strategy", [pytest.param("egp-tmpc", marks=pytest.mark.slow), "direct-charge", "voronoi"]
)
def test_mixed_batch_equals_simulate_in_order(strategy: str) -> None:
    scenarios = [DI, SMALL, DI2, SMALL.with_(max_steps=10)]
    seeds = [3, 5, 7, 11]
    batch = simulate_batch(scenarios, strategy, "random", seeds)
    assert [ep.pursuer_velocities is not None for ep in batch] == [True, False, True, False]
    for ep, sc, seed in zip(batch, scenarios, seeds, strict=True):
        _same(ep, encircle.simulate(sc, strategy, "random", seed=seed))
    assert batch[0].captured  # from the paper's start: captured within 120 steps


def test_double_integrator_episodes_follow_the_zero_order_hold() -> None:
    (ep,) = simulate_batch([DI], "egp-tmpc", "widest-gap", [0], max_steps=40)
    P, V, A = ep.pursuers, ep.pursuer_velocities, ep.pursuer_inputs
    assert V is not None
    np.testing.assert_array_equal(V[0], DI.pursuer_velocities)
    np.testing.assert_allclose(P[1:], P[:-1] + V[:-1] + A / 2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(V[1:], V[:-1] + A, rtol=0, atol=1e-12)
    assert np.abs(A).max() <= DI.accel_limit  # inside A, no tolerance
    assert np.abs(V).max() <= DI.pursuer_speed  # inside V


def test_max_steps_and_options_reach_the_fallback() -> None:
    eps = simulate_batch([DI, DI], "direct-charge", "straight", [0, 1], max_steps=4)
    assert [ep.steps for ep in eps] == [4, 4]
    (ep,) = simulate_batch([DI], "direct-charge", "straight", [2], evader_options={"heading": 1.0})
    _same(
        ep,
        encircle.simulate(
            DI, "direct-charge", encircle.make_evader("straight", heading=1.0), seed=2
        ),
    )


def test_table_rows_of_double_integrators_are_the_episodes_outcomes() -> None:
    scenarios = [DI2, SMALL, DI2.with_(max_steps=5)]
    table = simulate_batch_table(scenarios, "voronoi", "random", [1, 2, 3])
    assert (table.strategy, table.evader) == ("voronoi", "random")
    for row, sc, seed in zip(table.rows(), scenarios, [1, 2, 3], strict=True):
        ref = encircle.simulate(sc, "voronoi", "random", seed=seed)
        assert row["status"] == "played"
        assert row["captured"] == ref.captured and row["capture_step"] == ref.capture_step
        assert row["steps"] == ref.steps and row["first_violation"] == ref.first_violation
        assert row["min_hull_margin"] == ref.min_hull_margin
        assert row["margin_kept"] == ref.margin_kept
        assert row["encirclement_kept"] == ref.encirclement_kept


def test_a_start_error_names_the_episode() -> None:
    outside = DI.with_(evader=np.array([500.0, 500.0]))  # not encircled: egp-tmpc refuses
    with pytest.raises(NotEncircledError, match=r"episode 1 \(seed 9\)"):
        simulate_batch([DI.with_(max_steps=1), outside], "egp-tmpc", "random", [0, 9])
