"""The disk norm's guided step with its geometry computed once per row set (issue 14).

:meth:`SectorTube._guided_disk` keeps the state-independent part of its KKT enumeration
(the rows, their feet and crossings) per row set; the answer is checked against an
independent computation, the projection of the target onto ``{z : A z <= b_bar,
|z - x| <= u_p}`` by Dykstra's alternating projections, for a tube and for its
:meth:`~encircle.tube.SectorTube.retargeted` copies (whose rows differ: a stale cache
would answer for the old sector).
"""

from __future__ import annotations

import math

import numpy as np

from encircle.partition import AnglePartition
from encircle.scenario import Limits, TubeSettings
from encircle.sets import InputSet
from encircle.tube import SectorTube


def _dykstra(
    c: np.ndarray, A: np.ndarray, b: np.ndarray, x: np.ndarray, r: float, iters: int = 1500
) -> np.ndarray:
    """Euclidean projection of ``c`` onto the half-planes and the disk (Dykstra)."""
    z = c.astype(float).copy()
    k = A.shape[0] + 1
    inc = np.zeros((k, 2))
    for _ in range(iters):
        for j in range(k):
            y = z + inc[j]
            if j < A.shape[0]:
                a = A[j]
                v = a @ y - b[j]
                p = y - max(v, 0.0) * a / (a @ a)
            else:
                d = y - x
                n = math.hypot(d[0], d[1])
                p = x + d * (r / n) if n > r else y
            inc[j] = y - p
            z = p
    return z


def _tube(start: float, width: float) -> SectorTube:
    rest = (2 * math.pi - width) / 3
    A = AnglePartition(start, np.array([width, rest, rest, rest])).halfplanes(0)
    lim = Limits(InputSet(1.3, "2"), InputSet(1.0, "2"), 1.0)
    tube = SectorTube(A, lim, TubeSettings(), formulation="first-step")
    tube.exact_guided_disk = True
    return tube


def test_guided_disk_is_the_projection_for_the_tube_and_its_retargeted_copies() -> None:
    rng = np.random.default_rng(3)
    tube = _tube(0.4, 1.3)
    tube.reset(np.array([math.cos(1.05), math.sin(1.05)]) * 20)
    copies = [(tube, 0.4 + 1.3 / 2)]
    for start, width in [(0.9, 1.1), (0.1, 1.5), (0.9, 1.1)]:
        rest = (2 * math.pi - width) / 3
        A2 = AnglePartition(start, np.array([width, rest, rest, rest])).halfplanes(0)
        copies.append((tube.retargeted(A2), start + width / 2))
    checked = 0
    for _ in range(15):
        for t, mid in copies:
            A, b = t.tightened_state_set()
            x = np.array([math.cos(mid), math.sin(mid)]) * rng.uniform(3, 15) + rng.normal(size=2)
            g = rng.normal(size=2) * 1.5
            z = t._guided_disk(x[0], x[1], x[0] + g[0], x[1] + g[1], held=False)
            if np.max(A @ x - b) > -0.5:  # keep to states whose one-step set is not thin
                continue
            want = _dykstra(x + g, A, b, x, 1.3)
            assert z is not None
            assert np.allclose(z, want, atol=1e-6), (z, want)
            checked += 1
    assert checked > 25
