"""A scenario too far from the origin for its speeds is refused (moves would round away).

Where the positions can reach (the start plus ``max_steps`` moves of the evader), one ulp
must be at most ``2**-10`` of the slowest positive speed. Far beyond it the simulator used
to record inputs that the positions did not follow (at ``1e16`` with unit speeds nothing
moved, and Voronoi "captured" an evader that never moved). The ulps here are computed with
:func:`math.ulp` on exact powers of two, independently of the scenario's own check.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import encircle
from encircle import Scenario, ScenarioError

PAPER = Scenario.paper()


def _shifted(offset: float, scale: float = 1.0, **changes: object) -> Scenario:
    P = np.asarray(PAPER.pursuers, dtype=float) * scale + offset
    e = np.asarray(PAPER.evader, dtype=float) * scale + offset
    return PAPER.with_(pursuers=P, evader=e, **changes)


def test_the_reported_game_is_refused_naming_the_field_and_values() -> None:
    # the paper's pursuers x 1000 moved to 1e16: one ulp there is 2, twice a move
    with pytest.raises(ScenarioError) as info:
        _shifted(1e16, 1000.0)
    text = str(info.value)
    assert text.startswith("pursuers coordinates of magnitude 1e+16")
    assert "evader_speed 1" in text and "resolves 2 there" in text


@pytest.mark.parametrize("strategy", ["direct-charge", "voronoi", "egp-tmpc"])
def test_every_strategy_meets_the_refusal_before_playing(strategy: str) -> None:
    far = dict(_shifted(0.0).to_dict())
    far["pursuers"] = (np.asarray(PAPER.pursuers) * 1000 + 1e16).tolist()
    far["evader"] = (np.asarray(PAPER.evader) + 1e16).tolist()
    with pytest.raises(ScenarioError, match="too far from the origin"):
        encircle.simulate(Scenario.from_dict(far), strategy, "straight", seed=0)


def test_the_bound_is_one_ulp_per_1024th_of_the_slowest_speed() -> None:
    # 2**42 .. 2**43 has ulp 2**-10 (accepted at unit speed), 2**43 .. 2**44 has 2**-9
    assert math.ulp(2.0**42 + 2000.0) == 2.0**-10 and math.ulp(2.0**43) == 2.0**-9
    _shifted(2.0**42)  # the paper's start (coordinates within 90) at 2**42: accepted
    with pytest.raises(ScenarioError, match="evader_speed 1"):
        _shifted(2.0**43)
    # a faster game at the same place resolves its moves: accepted
    _shifted(2.0**43, pursuer_speed=2.2, evader_speed=2.0)
    # the slowest speed decides: a slow pursuer is named
    with pytest.raises(ScenarioError, match=r"pursuer_speed 0\.5"):
        _shifted(2.0**42, pursuer_speed=0.5)


def test_the_evaders_reach_over_max_steps_counts() -> None:
    # coordinates within 90, but an evader at 1e6 a step for 1e7 steps reaches 1e13,
    # where one ulp (2**-9) is far more than 1/1024 of the pursuers' 1e-3
    assert math.ulp(90.0 + 1e7 * 1e6) > 1e-3 / 1024
    fast = dict(pursuer_speed=1e-3, evader_speed=1e6)
    with pytest.raises(ScenarioError, match="max_steps=10000000"):
        PAPER.with_(max_steps=10_000_000, **fast)
    assert math.ulp(90.0 + 10 * 1e6) <= 1e-3 / 1024
    PAPER.with_(max_steps=10, **fast)


def test_a_standing_evader_is_judged_by_the_pursuers_speed() -> None:
    assert math.ulp(2.0**42 + 90.0) <= 1.1 / 1024 < math.ulp(2.0**44)
    _shifted(2.0**42, evader_speed=0.0)
    with pytest.raises(ScenarioError, match=r"pursuer_speed 1\.1"):
        _shifted(2.0**44, evader_speed=0.0)


def test_a_large_game_in_large_units_plays_and_its_moves_add_up() -> None:
    # every length and speed x 1e28 and the game moved to 1e30: a valid game
    sc = _shifted(1e30, 1e28, pursuer_speed=1.1e28, evader_speed=1e28, capture_radius=5e28)
    ep = encircle.simulate(sc, "direct-charge", "straight", seed=0, max_steps=5)
    moved = np.diff(ep.pursuers, axis=0)
    # each recorded move is its input within 1/1024 of a move (the bound's promise)
    assert np.all(np.abs(moved - ep.pursuer_inputs) <= 1.1e28 / 1024)


def test_accepted_far_game_records_moves_that_the_positions_follow() -> None:
    sc = _shifted(2.0**41)  # one ulp there: 2**-11 of a unit move
    ep = encircle.simulate(sc, "direct-charge", "straight", seed=0, max_steps=20)
    assert np.all(np.abs(np.diff(ep.pursuers, axis=0) - ep.pursuer_inputs) <= 2.0**-11)
    assert np.all(np.abs(np.diff(ep.evader, axis=0) - ep.evader_inputs) <= 2.0**-11)
    assert np.all(np.abs(np.diff(ep.evader, axis=0)).max(axis=1) > 0.5)  # the evader moves


def test_several_evaders_are_judged_by_the_slowest() -> None:
    # one ulp at 2**40 is 2**-12, 1/1024 of the slower evader's 0.25: accepted; at 2**42
    # (2**-10) refused, naming that evader
    assert math.ulp(2.0**40 + 1000.0) == 2.0**-12 == 0.25 / 1024
    for k, ok in ((40, True), (42, False)):
        o = 2.0**k
        make = lambda o=o: Scenario(  # noqa: E731
            pursuers=np.asarray(PAPER.pursuers) + o,
            evaders=[[o, o], [o + 1, o]],
            evader_speeds=[1.0, 0.25],
        )
        if ok:
            assert make().n_evaders == 2
        else:
            with pytest.raises(ScenarioError, match=r"evader_speeds\[1\] 0.25"):
                make()
