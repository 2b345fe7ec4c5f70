"""A still evader (u_e = 0) is a valid scenario; the double-integrator tube says why it refuses."""

from __future__ import annotations

import pytest

import encircle


def test_the_refusal_names_the_double_integrator_tube():
    sc = encircle.Scenario.paper("2").with_(
        dynamics="double-integrator", accel_limit=0.3, pursuer_speed=1.2, evader_speed=0.0
    )
    with pytest.raises(encircle.ValidationError, match=r"evader_speed .*0\.0.*double-integrator"):
        encircle.simulate(sc, "egp-tmpc", "straight", seed=0)
    # the single-integrator game with a still evader plays
    ep = encircle.simulate(sc.with_(dynamics="single-integrator"), "egp-tmpc", "straight", seed=0)
    assert ep.captured
