"""egp-tmpc's cheaper start-up (issue 14): memos of Algorithm 1 and of the centred LP.

:func:`encircle.partition.find_egp` and :func:`encircle.partition.centred_partition` keep
their answers by the exact bytes of their inputs. A memo hit must be the answer of the
unmemoised computation (``_find_egp``, ``_centred_partition``: the solvers run again), and
a caller that changes the arrays it was given must not change a later answer. The
start-up of :class:`~encircle.strategies.EGPTubeMPC` must give the same tubes with empty
memos and with warm ones, and its chasers must be ``np.setdiff1d`` of the guardians.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import encircle.partition as P
from encircle import Scenario
from encircle.geometry import angles
from encircle.observation import Observation
from encircle.partition import centred_partition, find_egp
from encircle.strategies import make_strategy


def _starts(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    out = []
    while len(out) < n:
        p = rng.uniform(-60, 60, size=(int(rng.integers(4, 8)), 2))
        out.append(p)
    return out


def _same_egp(a: P.EGP, b: P.EGP) -> None:
    assert a.exists == b.exists
    assert a.reason == b.reason
    if a.exists:
        assert a.start == b.start
    else:
        assert math.isnan(a.start) and math.isnan(b.start)
    np.testing.assert_array_equal(a.widths, b.widths)
    np.testing.assert_array_equal(a.pursuers, b.pursuers)
    np.testing.assert_array_equal(a.evader, b.evader)
    assert (a.partition is None) == (b.partition is None)
    if a.partition is not None and b.partition is not None:
        np.testing.assert_array_equal(a.partition.boundaries, b.partition.boundaries)


def test_find_egp_memo_hits_equal_the_unmemoised_algorithm() -> None:
    rng = np.random.default_rng(21)
    found = 0
    for p in _starts(rng, 60):
        e = rng.uniform(-5, 5, 2)
        for M in range(4, p.shape[0] + 1):
            first = find_egp(p, e, M)
            again = find_egp(p.copy(), e.copy(), M)  # a memo hit
            fresh = P._find_egp(P.as_points(p, "p"), P.as_point(e, "e"), M, P.ANGLE_MARGIN)
            _same_egp(first, fresh)
            _same_egp(again, fresh)
            found += first.exists
    assert found > 20  # both kinds of answers were compared


def test_a_caller_cannot_corrupt_the_find_egp_memo() -> None:
    sc = Scenario.paper("inf")
    egp = find_egp(sc.pursuers, sc.evader)
    want = egp.pursuers.copy()
    with pytest.raises(ValueError):
        egp.pursuers[:] = 0  # read-only: a caller cannot write into a memo's result
    writable = egp.pursuers.copy()
    writable[:] = 0  # the caller's own copy
    again = find_egp(sc.pursuers, sc.evader)
    np.testing.assert_array_equal(again.pursuers, want)
    assert again.pursuers is not egp.pursuers
    with pytest.raises(ValueError):
        again.widths[0] = 1.0  # shared, read-only


def test_centred_partition_memo_hits_equal_the_lp() -> None:
    rng = np.random.default_rng(22)
    solved = 0
    for _ in range(200):
        M = int(rng.integers(4, 7))
        a = np.sort(rng.uniform(0, 2 * math.pi, M))
        try:
            first = centred_partition(a)
        except P.NoEGPError:
            with pytest.raises(P.NoEGPError):
                centred_partition(a.copy())
            continue
        again = centred_partition(a.copy())
        fresh = P._centred_partition(a, P.ANGLE_MARGIN)
        assert first is again  # immutable, shared
        assert first.start == fresh.start
        np.testing.assert_array_equal(first.widths, fresh.widths)
        solved += 1
    assert solved > 20


def _clear_memos() -> None:
    from encircle.tube import controller

    P._EGP_MEMO.clear()
    P._CENTRED_MEMO.clear()
    controller._tightened_rows.cache_clear()
    controller._guided_rows.cache_clear()


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_reset_is_the_same_with_cold_and_warm_memos(norm: str) -> None:
    sc = Scenario.paper(norm)
    obs = Observation.make(0, sc.evader, sc.pursuers)
    _clear_memos()
    cold = make_strategy("egp-tmpc", sc)
    cold.reset(obs, sc.limits, np.random.default_rng(0))
    warm = make_strategy("egp-tmpc", sc)
    warm.reset(obs, sc.limits, np.random.default_rng(0))
    np.testing.assert_array_equal(cold.guardians, warm.guardians)
    assert cold.partition is not None and warm.partition is not None
    np.testing.assert_array_equal(cold.partition.boundaries, warm.partition.boundaries)
    for a, b in zip(cold.tubes, warm.tubes, strict=True):
        np.testing.assert_array_equal(a.A, b.A)
        np.testing.assert_array_equal(a.tightened_state_set()[1], b.tightened_state_set()[1])
        np.testing.assert_array_equal(a._plan_y(), b._plan_y())
    want = np.setdiff1d(np.arange(sc.pursuers.shape[0]), warm.guardians)
    np.testing.assert_array_equal(warm._chasers, want)
    assert warm._chasers.dtype == want.dtype
    assert warm._chaser_list == want.tolist()
    # the partition the guardians were centred in is the LP's, not a stale one
    alpha = angles(sc.pursuers[warm.guardians] - sc.evader)
    unwrapped = alpha[0] + np.mod(alpha - alpha[0], 2 * math.pi)
    fresh = P._centred_partition(unwrapped, P.ANGLE_MARGIN)
    np.testing.assert_array_equal(warm.partition.boundaries, fresh.boundaries)
