"""egp-tmpc at equal speeds (issue 13, docs/capture.md §3): a start whose guardians pin a
thin sector, found by the equal-speed campaign, is captured with encirclement kept."""

from __future__ import annotations

import math

import numpy as np
import pytest

from encircle import Scenario, simulate
from encircle.geometry import hull_margin
from encircle.strategies.egp_tmpc import EGPTubeMPC

# near-degenerate, N = 10, box norm, u_p = u_e: replicate 4 of the equal-speed campaign.
# Two guardians are 180 degrees apart as seen from the evader, so Theorem 1 with M = 4
# pins the ray of the nearer one's 10-degree sector; before the per-ray shortfall of
# target_partition the straight runner was never captured (10,000 steps).
_PURSUERS = [
    [42.049215806884064, -71.49396389245032],
    [69.93492207993643, -53.7370856861789],
    [-21.692643148006766, -10.500542603677474],
    [-92.00555217276334, -83.87898955596415],
    [-7.570117455866239, -5.5748305163699285],
    [-16.73434634167623, 80.24386634250104],
    [-11.13319735468734, 12.631924644684986],
    [19.494253340162373, 80.65016150571776],
    [-40.12849462200698, 49.57022607683243],
    [99.7652535732997, -42.84027403208523],
]
_EVADER = [-28.455540836588643, -77.67024270028723]


def _pinned_start() -> Scenario:
    return Scenario(
        pursuers=np.array(_PURSUERS),
        evader=np.array(_EVADER),
        pursuer_speed=1.0,
        evader_speed=1.0,
        capture_radius=5.0,
        norm="inf",
        max_steps=400,
        name="pinned-thin-sector",
    )


@pytest.mark.parametrize("evader", ["straight", "widest-gap"])
def test_pinned_thin_sector_is_widened_and_the_runner_captured(evader: str) -> None:
    """Captured within 100 steps (65 and 68 steps; not within 10,000 before), the evader in
    the closed hull at every step (margin >= 0 from the hull's geometry, no tolerance), and
    the thin sector widened on its free side by a verified re-partition."""
    sc = _pinned_start()
    strategy = EGPTubeMPC()
    ep = simulate(sc, strategy, evader, seed=3714477663990773437)
    assert ep.captured and ep.capture_step is not None and ep.capture_step <= 100
    margins = [hull_margin(ep.pursuers[t], ep.evader[t]) for t in range(ep.steps + 1)]
    assert min(margins) >= 0.0
    assert ep.solver_failures == 0
    start_thin = float(np.min(strategy.partition_log[0][1].widths))
    final_thin = float(np.min(strategy.partition.widths))
    assert start_thin < math.radians(11.0) < math.radians(20.0) < final_thin
