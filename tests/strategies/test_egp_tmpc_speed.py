"""The scalar forms of egp-tmpc's per-step checks (issue 14), against the array formulas.

:func:`_unwrapped_angles` and :meth:`EGPTubeMPC._targets_held` evaluate on floats what the
guided re-partition used to evaluate on arrays; each is compared with the array formula
(numpy, written out here) on random partitions, guardians and targets, including targets
inside and outside their tightened sectors and guardians out of order.
"""

from __future__ import annotations

import math

import numpy as np

from encircle.geometry import angles
from encircle.partition import AnglePartition
from encircle.strategies.egp_tmpc import EGPTubeMPC, _unwrapped_angles


def _random_partition(rng: np.random.Generator, M: int) -> AnglePartition:
    w = rng.uniform(0.5, 1.0, M)
    return AnglePartition(float(rng.uniform(-4, 4)), w * (2 * math.pi / w.sum()))


def test_unwrapped_angles_match_the_array_formula() -> None:
    rng = np.random.default_rng(8)
    none = 0
    for _ in range(400):
        M = int(rng.integers(4, 8))
        part = _random_partition(rng, M)
        phi = part.boundaries
        mid = phi + part.widths / 2 + rng.normal(size=M) * rng.choice([0.1, 2.0])
        rel = np.column_stack([np.cos(mid), np.sin(mid)]) * rng.uniform(1, 50, (M, 1))
        raw = angles(rel)
        want = phi + np.array([math.remainder(raw[m] - phi[m], 2 * math.pi) for m in range(M)])
        bad = np.any(np.diff(want) <= 0) or want[-1] - want[0] >= 2 * math.pi
        got = _unwrapped_angles(rel, part)
        if bad:
            assert got is None
            none += 1
        else:
            assert got is not None and got.tobytes() == want.tobytes()
    assert 20 < none < 380


def test_targets_held_matches_the_weighted_shortfall() -> None:
    rng = np.random.default_rng(9)
    held = 0
    for _ in range(2000):
        M = int(rng.integers(4, 7))
        part = _random_partition(rng, M)
        phi = part.boundaries
        tau = phi + part.widths * rng.uniform(-0.2, 1.2, M) + 2 * math.pi * rng.integers(-1, 2, M)
        beta = rng.uniform(0.0, 0.15, M) * rng.integers(0, 2, M)
        radius = rng.uniform(0.5, 30.0, M)
        ends = phi + part.widths
        tt = phi + np.array([math.remainder(tau[m] - phi[m], 2 * math.pi) for m in range(M)])
        short = np.maximum(phi + beta - tt, 0.0) + np.maximum(tt + beta - ends, 0.0)
        want = float(np.dot(radius, short)) <= 0.0
        got = EGPTubeMPC._targets_held(
            part, phi.tolist(), radius.tolist(), beta.tolist(), tau.tolist()
        )
        assert got == want
        held += want
    assert 50 < held < 1950
