"""egp-tmpc-paper far from the origin, and the message of a start too close to a ray.

The paper's formulation keeps its tube margin ``1e-7 u_e`` without rescaling its rounding
rule, so once the positions' rounding exceeds a sixteenth of it the guarantee is none and
the start is refused (an independent reviewer found the evader leaving the hull by rounding at 1e11
with ``encirclement_kept`` still True). Below that it plays, and the hull margin, computed
here with SciPy's hull, never goes negative.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from tests.references import scaled

import encircle
from encircle.errors import InfeasibleError, ValidationError
from encircle.partition import AnglePartition
from encircle.scenario import Limits, TubeSettings
from encircle.sets import InputSet
from encircle.tube import SectorTube
from encircle.tube.sets import TUBE_MARGIN

PAPER = encircle.Scenario.paper()


def _shifted(offset: float, norm: str = "inf") -> encircle.Scenario:
    P = np.asarray(PAPER.pursuers, dtype=float) + offset
    e = np.asarray(PAPER.evader, dtype=float) + offset
    return encircle.Scenario(pursuers=P, evader=e, norm=norm)


def _margin(P: np.ndarray, e: np.ndarray) -> float:
    """Signed distance of ``e`` inside the hull of ``P`` (positive inside), by SciPy."""
    hull = ConvexHull(P - e)  # the relative frame: the evader at the origin
    # facets n.x + c <= 0 inside, unit normals: the distance of the origin is -c
    return float(np.min(-hull.equations[:, 2]))


@pytest.mark.parametrize("offset", [1e8, 1e11, -3e12])
def test_paper_formulation_refuses_positions_its_margin_cannot_resolve(offset: float) -> None:
    sc = _shifted(offset)
    far = 4.0 * float(np.abs(np.asarray(sc.pursuers)).max())
    assert 16.0 * math.ulp(far) > TUBE_MARGIN  # the independent form of the rule
    with pytest.raises(ValidationError, match="too large for the paper's formulation"):
        encircle.simulate(sc, "egp-tmpc-paper", "widest-gap", seed=0, max_steps=5)


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_paper_formulation_plays_and_keeps_the_hull_below_the_limit(norm: str) -> None:
    sc = _shifted(1e6, norm)
    far = 4.0 * float(np.abs(np.asarray(sc.pursuers)).max())
    assert 16.0 * math.ulp(far) <= TUBE_MARGIN
    ep = encircle.simulate(sc, "egp-tmpc-paper", "widest-gap", seed=0, max_steps=60)
    margins = [_margin(ep.pursuers[t], ep.evader[t]) for t in range(ep.pursuers.shape[0])]
    assert min(margins) >= 0.0
    assert ep.encirclement_kept


def test_the_rule_scales_with_the_evader_s_speed() -> None:
    # the paper tube's margin is 1e-7 u_e: the paper scenario with every length and speed
    # times 1e6 is the same game (it plays), a slow evader far out is refused
    sc = PAPER
    k = 1e6
    big = scaled(sc, k)
    ep = encircle.simulate(big, "egp-tmpc-paper", "widest-gap", seed=0, max_steps=30)
    assert min(_margin(ep.pursuers[t], ep.evader[t]) for t in range(ep.pursuers.shape[0])) >= 0
    slow = _shifted(1e5).with_(pursuer_speed=1.1e-3, evader_speed=1e-3, capture_radius=5.0)
    far = 4.0 * float(np.abs(np.asarray(slow.pursuers)).max())
    assert 16.0 * math.ulp(far) > TUBE_MARGIN * 1e-3  # above the slow tube's margin
    with pytest.raises(ValidationError, match="too large for the paper's formulation"):
        encircle.simulate(slow, "egp-tmpc-paper", "widest-gap", seed=0, max_steps=3)


def test_a_start_near_a_ray_is_refused_with_its_distances() -> None:
    # a guardian 500 from the evader but 1e-3 inside a side of its sector (the paper's
    # tube, disk norm, u_p = u_e: the tightening keeps about u_e from each side)
    width = 1.2
    rest = (2 * math.pi - width) / 3
    A = AnglePartition(0.3, np.array([width, rest, rest, rest])).halfplanes(0)
    lim = Limits(InputSet(1.0, "2"), InputSet(1.0, "2"), capture_radius=5.0)
    tube = SectorTube(A, lim, TubeSettings())
    phi = 0.3  # the sector's start ray; its inside is counter-clockwise of it
    x0 = 500.0 * np.array([math.cos(phi), math.sin(phi)]) + 1e-3 * np.array(
        [-math.sin(phi), math.cos(phi)]
    )
    sides = -(A @ x0) / np.hypot(A[:, 0], A[:, 1])  # independent: the halfplanes A x <= 0
    assert sides.min() > 0.0 and sides.min() < 2e-3
    with pytest.raises(InfeasibleError) as info:
        tube.reset(x0)
    text = str(info.value)
    assert "sides or apex" in text
    assert "distance to the apex 500" in text
    assert f"{sides.min():.3g}" in text
