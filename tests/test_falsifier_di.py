"""The falsifier on a double-integrator scenario (it plays through simulate)."""

from __future__ import annotations

import numpy as np

from encircle.scenario import Scenario
from encircle.verify.falsifier import falsify


def test_falsifier_plays_double_integrator_games():
    sc = Scenario.paper("inf").with_(
        dynamics="double-integrator", accel_limit=0.3, pursuer_speed=1.2, max_steps=25
    )
    res = falsify(
        sc,
        "egp-tmpc",
        budget=3,
        seed=0,
        seed_evaders=["straight"],
        horizon_exhaustive=0,
        horizon=25,
    )
    assert res.rollouts == 3 and not res.violation_found
    assert res.tube_violations == 0 and res.solver_failures == 0
    assert res.capture_bound.method == "none" and not res.capture_bound.proven
    assert res.replay_matches
    assert res.episode.pursuer_velocities is not None
    V = sc.limits.pursuer
    assert np.all(V.norm_of(res.episode.pursuer_velocities) <= V.radius)
    assert "tube check violations 0" in res.summary()
    # the lower bound is a theorem about single integrators: not printed here
    assert "lower bound" not in res.summary()
