"""``LawCache.add`` on floats, and its compiled kernels, against the array formulation.

The agreement test of :meth:`encircle.tube.explicit.LawCache.add` (the law's ``y`` at the
solver's state within ``LAW_AGREE_TOL * (1 + max |y|)`` of the solver's answer) and the
active sides of :meth:`~encircle.tube.explicit.LawCache.active_sides` are computed on Python
floats by the reference code, and by ``encircle._kernels.laws.agrees`` / ``active_sides``
with compiled kernels; these tests check both backends' decisions against the array
expressions they replace, including answers that are off by the tolerance, NaN and
infinite, and multipliers on absent sides.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import encircle.tube.explicit as ex
from encircle import InputSet, Limits, TubeSettings, kernels
from encircle.partition import AnglePartition
from encircle.tube import SectorTube

#: The kernel backends: the reference code, and the compiled kernels where Numba imports.
BACKENDS = [
    "python",
    pytest.param(
        "numba",
        marks=pytest.mark.skipif(not kernels.available(), reason="numba is not installed"),
    ),
]


def _tube(norm: str) -> SectorTube:
    rest = (2 * math.pi - 1.2) / 3
    A = AnglePartition(0.3, np.array([1.2, rest, rest, rest])).halfplanes(0)
    lim = Limits(InputSet(1.1, norm), InputSet(1.0, norm), capture_radius=5.0)  # type: ignore[arg-type]
    tube = SectorTube(A, lim, TubeSettings(horizon=10))
    mid = -(A[0] + A[1])
    tube.reset(mid / np.hypot(*mid) * 60)
    return tube


def _array_agree(law: ex._Law, x: np.ndarray, y: np.ndarray) -> bool:
    """The array formulation the float loop replaces."""
    x0, x1 = float(x[0]), float(x[1])
    y_law = (law.Y0 * x0 + law.Y1 * x1) + law.Y2
    scale = 1.0 + float(np.abs(y).max())
    return bool(float(np.abs(y_law - y).max()) <= ex.LAW_AGREE_TOL * scale)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("norm", ["inf", "2"])
def test_add_decides_as_the_array_formulation(norm: str, backend: str) -> None:
    with kernels.use(backend):  # type: ignore[arg-type]
        _check_add_decisions(norm)


def _check_add_decisions(norm: str) -> None:
    tube = _tube(norm)
    x = np.array(tube._plan_x, dtype=float)
    res = tube._backend.solve(*tube._bounds(x))
    assert res.optimal and res.y is not None and res.lam is not None
    probe = ex.LawCache(tube._qp, 4, tube.law_domain)
    sides = probe.active_sides(res.lam)
    assert sides is not None
    law = ex._memo_law(probe._data, sides, probe.domain)
    assert law is not None
    certified = float(law.C.dot(np.array((x[0], x[1], 1.0))).max()) <= 0.0
    y0 = res.y
    tol = ex.LAW_AGREE_TOL * (1.0 + float(np.abs(y0).max()))
    rng = np.random.default_rng(3)
    cases = [y0.copy()]
    for _ in range(40):
        y = y0.copy()
        y[rng.integers(y.size)] += rng.choice([-1.0, 1.0]) * tol * rng.choice([0.5, 1.0, 1.5, 3.0])
        cases.append(y)
    for bad in (np.nan, np.inf, -np.inf):
        for j in (0, y0.size // 2, y0.size - 1):
            y = y0.copy()
            y[j] = bad
            cases.append(y)
    decided = set()
    for y in cases:
        with np.errstate(invalid="ignore"):
            want = _array_agree(law, x, y) and certified
        got = ex.LawCache(tube._qp, 4, tube.law_domain).add(res.lam, x, y) >= 0
        assert got == want, y
        decided.add(got)
    assert decided == {True, False}


def test_y_rows_are_the_columns_of_the_law() -> None:
    law = _tube("inf")._laws._laws[0]  # type: ignore[union-attr]
    assert [r[0] for r in law.Y_rows] == law.Y0.tolist()
    assert [r[1] for r in law.Y_rows] == law.Y1.tolist()
    assert [r[2] for r in law.Y_rows] == law.Y2.tolist()
    assert law.head == law.Y_rows[:4]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("seed", range(5))
def test_active_sides_match_the_array_formulation(seed: int, backend: str) -> None:
    laws = _tube("inf")._laws
    assert laws is not None
    d = laws._data
    up, lo = np.array(d.up_list), np.array(d.lo_list)
    rng = np.random.default_rng(seed)
    n = len(d.up_list)
    outcomes = set()
    for k in range(60):
        lam = np.where(rng.random(n) < 0.3, rng.normal(size=n), 0.0)
        if k % 4 == 1:  # a NaN multiplier: not zero and not positive, so its lower side
            lam[rng.integers(n)] = np.nan
        if k % 4 == 2:  # signed zeros are zero
            lam[rng.integers(n)] = -0.0
        if k % 4 == 3:  # signs of sides that exist only: a usable active set
            lam = np.where(up >= 0, np.abs(lam), np.where(lo >= 0, -np.abs(lam), 0.0))
        nz = np.flatnonzero(lam)
        with np.errstate(invalid="ignore"):
            sides = np.where(lam[nz] > 0, up[nz], lo[nz])
        with kernels.use(backend):  # type: ignore[arg-type]
            got = laws.active_sides(lam)
        if np.any(sides < 0):
            assert got is None
        else:
            assert got is not None and got.dtype == np.intp
            assert got.tolist() == sorted(sides.tolist())
        outcomes.add(got is None)
    assert outcomes == {True, False}  # both answers met (sides absent, and usable sets)


@pytest.mark.parametrize("backend", BACKENDS)
def test_an_answer_of_another_length_is_rejected_on_both_backends(backend: str) -> None:
    tube = _tube("inf")
    x = np.array(tube._plan_x, dtype=float)
    res = tube._backend.solve(*tube._bounds(x))
    assert res.optimal and res.y is not None and res.lam is not None
    with kernels.use(backend):  # type: ignore[arg-type]
        fresh = ex.LawCache(tube._qp, 4, tube.law_domain)
        assert fresh.add(res.lam, x, res.y) == 0  # the solver's own answer: cached
        for y in (res.y[:-1], np.append(res.y, 0.0), np.zeros(0)):
            cache = ex.LawCache(tube._qp, 4, tube.law_domain)
            assert cache.add(res.lam, x, y) == -1
            assert cache.rejected == 1 and cache.n_regions == 0
