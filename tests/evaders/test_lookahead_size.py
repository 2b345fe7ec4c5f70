"""The look-ahead evader at large team sizes: bounded memory, and a clear refusal.

Its hull margins test every pair of pursuers in every rolled-out state (``N^2`` normals):
at ``N = 2000`` the arrays took the machine's memory and the process was killed. The pairs
are now taken in blocks (checked against SciPy's convex hull), and a search whose work a
step exceeds :data:`~encircle.evaders.advanced.LOOKAHEAD_MAX_WORK` is refused at reset.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull

import encircle.evaders.advanced as adv
from encircle import Scenario, simulate
from encircle.errors import ValidationError
from encircle.evaders import make_evader


def _ring(n: int) -> list[list[float]]:
    a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.column_stack([100 * np.cos(a), 100 * np.sin(a)]).tolist()


def test_blocked_margins_equal_one_block_and_the_convex_hull(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    rng = np.random.default_rng(4)
    P = rng.normal(size=(60, 30, 2)) * 20.0
    q = rng.normal(size=(60, 2)) * 5.0
    whole = adv._hull_margins(P, q)
    monkeypatch.setattr(adv, "PAIR_BLOCK", 7 * 60)  # 7 pairs a block, the last one short
    blocked = adv._hull_margins(P, q)
    np.testing.assert_array_equal(blocked, whole)
    for s in range(P.shape[0]):
        hull = ConvexHull(P[s])
        inside = -(hull.equations[:, :2] @ q[s] + hull.equations[:, 2])
        if inside.min() >= 0:  # inside: the distance to the nearest edge line
            assert blocked[s] == pytest.approx(float(inside.min()), abs=1e-9)


def test_a_search_too_large_for_the_team_is_refused() -> None:
    sc = Scenario.paper().with_(pursuers=_ring(260))
    with pytest.raises(ValidationError, match=r"lookahead with 260 pursuers .* 1152 rolled-out"):
        simulate(sc, "egp-tmpc", "lookahead", seed=0, max_steps=1)
    # a smaller search is allowed at that size
    small = make_evader("lookahead", depth=1, horizon=1, headings=0)
    ep = simulate(sc, "direct-charge", small, seed=0, max_steps=1)
    assert ep.pursuers.shape[1] == 260
