"""The containment tolerance far from the origin: a verdict that does not move with the game.

``geom_tol`` is ``GEOM_RTOL * max(1, size)`` (the configuration's size around the evader)
plus 64 ulps of its largest coordinate. The expectations here are closed forms written out
by hand and the verdicts of the same game at the origin, where the tolerance is 1e-7.
"""

from __future__ import annotations

import numpy as np
import pytest

import encircle
from encircle.batch import simulate_batch_table
from encircle.geometry import GEOM_RTOL, SUBTRACTION_ULPS, geom_tol, geom_tols

EPS = float(np.finfo(float).eps)


def test_the_tolerance_in_closed_form():
    P = [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]]
    # size 4 around (2, 2), largest coordinate 4
    assert geom_tol(P, [2.0, 2.0]) == GEOM_RTOL * 2.0 + 64.0 * EPS * 4.0
    # the same square moved by 1e10: the size is unchanged, the rounding part grows
    Q = np.array(P) + 1e10
    want = GEOM_RTOL * 2.0 + 64.0 * EPS * (1e10 + 4.0)
    assert geom_tol(Q, [1e10 + 2.0, 1e10 + 2.0]) == want
    assert want < 2e-4  # the old rule (1e-9 of the largest coordinate) gave 10
    # below unit size the first part is absolute
    assert geom_tol([[0.1, -0.2]], [0.0, 0.0]) == GEOM_RTOL + 64.0 * EPS * 0.2
    assert SUBTRACTION_ULPS == 64.0


def test_the_stacked_tolerances_are_the_scalar_ones_bit_for_bit():
    rng = np.random.default_rng(5)
    for offset in (0.0, 1e3, 1e10, -3e12):
        P = rng.normal(scale=50.0, size=(40, 6, 2)) + offset
        E = rng.normal(scale=20.0, size=(40, 2)) + offset
        got = geom_tols(P, E)
        want = np.array([geom_tol(P[t], E[t]) for t in range(40)])
        assert got.tobytes() == want.tobytes()


@pytest.mark.parametrize("offset", [1e10, 3e10])
def test_a_lost_encirclement_is_lost_wherever_the_game_is(offset):
    base = encircle.Scenario.paper()
    p0 = np.array(base.pursuers)
    ref = encircle.simulate(base, "direct-charge", "widest-gap", seed=0)
    assert not ref.encirclement_kept and (~ref.encircled).sum() > 100
    moved = base.with_(pursuers=p0 + offset, evader=[offset, offset])
    ep = encircle.simulate(moved, "direct-charge", "widest-gap", seed=0)
    assert not ep.encirclement_kept
    np.testing.assert_array_equal(ep.encircled, ref.encircled)
    table = simulate_batch_table([base, moved], "direct-charge", "widest-gap", [0, 0])
    assert not table.encirclement_kept.any()
    assert table.first_violation[0] == table.first_violation[1] == int(np.argmin(ref.encircled))


def test_egp_tmpc_starts_far_from_the_origin_and_keeps_its_guarantee():
    # at 1.1e11 the old tolerance (110) called every pursuer "on the evader"
    base = encircle.Scenario.paper()
    off = 1.1e11
    sc = base.with_(pursuers=np.array(base.pursuers) + off, evader=[off, off])
    ep = encircle.simulate(sc, "egp-tmpc", "straight", seed=0)
    assert ep.encirclement_kept
    assert ep.min_hull_margin >= 0.0
