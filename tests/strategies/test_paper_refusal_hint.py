"""The paper formulation's refusal of a start near a side says what would play it."""

from __future__ import annotations

import pytest

import encircle
from encircle.errors import InfeasibleError

# found by a review: eq. (ERPQP) puts a ray 7.9e-5 from guardian 2; the disk tube at
# u_p = u_e cannot start there in the paper's formulation
PURSUERS = [
    [-37.17527975079051, -54.19460730391781],
    [140.6544087531298, 22.210402736174508],
    [-81.77434260462151, -5.630404510123942],
    [-59.3633550596361, -77.60540502583964],
]
EVADER = [-2.627831985255715, -2.3676995964693717]


def test_the_refusal_names_the_clearance_and_the_formulation_that_plays_it() -> None:
    sc = encircle.Scenario(
        pursuers=PURSUERS, evader=EVADER, pursuer_speed=1.0, norm="2", max_steps=60
    )
    with pytest.raises(InfeasibleError) as err:
        encircle.simulate(sc, "egp-tmpc-paper", "widest-gap", seed=0)
    text = str(err.value)
    assert "too close to its sector's sides or apex for the tube to start" in text
    assert "egp-tmpc (the first-step formulation) does not" in text and "\n" not in text
    ep = encircle.simulate(sc, "egp-tmpc", "widest-gap", seed=0)
    assert ep.encirclement_kept and ep.min_hull_margin > 0
