"""Law construction against independent computations.

The affine law ``Y`` and its certificate ``C`` (:meth:`encircle.tube.explicit._QPLaws.build`)
against a direct solve of the KKT system at sample states; the rows kept by
:func:`~encircle.tube.explicit.touching_rows` against a linear program per row (the maximum
of the row over the region polygon, by HiGHS).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import linprog

import encircle.tube.explicit as ex
from encircle import InputSet, Limits, TubeSettings
from encircle.partition import AnglePartition
from encircle.tube import SectorTube, TubeBatch


def _tube(norm: str, start: float, width: float) -> SectorTube:
    rest = (2 * math.pi - width) / 3
    A = AnglePartition(start, np.array([width, rest, rest, rest])).halfplanes(0)
    lim = Limits(InputSet(1.1, norm), InputSet(1.0, norm), capture_radius=5.0)  # type: ignore[arg-type]
    tube = SectorTube(A, lim, TubeSettings(horizon=10))
    mid = -(A[0] + A[1])
    tube.reset(mid / np.hypot(*mid) * 60)
    return tube


def _laws(norm: str, seed: int) -> tuple[SectorTube, list[np.ndarray]]:
    """A tube and the active sets (side indices) its law cache met on random states."""
    rng = np.random.default_rng(seed)
    tube = _tube(norm, float(rng.uniform(-3, 3)), float(rng.uniform(0.9, 1.8)))
    batch = TubeBatch(tube)
    batch.solve(rng.uniform(-90, 90, (120, 2)))
    keys = batch.cache._keys
    return tube, [np.frombuffer(k, dtype=np.intp).copy() for k in keys]


def _sides(tube: SectorTube) -> tuple[np.ndarray, np.ndarray]:
    """Row and sign (+1 upper, -1 lower) of each one-sided constraint, uppers first."""
    qp = tube.parametric_qp
    up = np.flatnonzero(np.isfinite(qp.bu0))
    lo = np.flatnonzero(np.isfinite(qp.bl0))
    return np.concatenate([up, lo]), np.concatenate([np.ones(up.size), -np.ones(lo.size)])


def _kkt(tube: SectorTube, sides: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(y, lam)`` of the equality-constrained QP by one solve of the full KKT matrix."""
    qp = tube.parametric_qp
    row, sign = _sides(tube)
    r = row[sides]
    b = np.where(sign[sides] > 0, qp.bu0[r] + qp.Eu[r] @ x, qp.bl0[r] + qp.El[r] @ x)
    G = qp.G[r]
    n, a = qp.H.shape[0], r.size
    K = np.block([[qp.H, G.T], [G, np.zeros((a, a))]])
    sol = np.linalg.solve(K, np.concatenate([-qp.f, b]))
    return sol[:n], sol[n:]


@pytest.mark.parametrize(("norm", "seed"), [("inf", 1), ("inf", 2), ("2", 3)])
def test_law_and_certificate_match_a_direct_kkt_solve(norm: str, seed: int) -> None:
    tube, active = _laws(norm, seed)
    assert len(active) >= 3
    qp = tube.parametric_qp
    row, sign = _sides(tube)
    data = ex._qp_laws(qp)
    rng = np.random.default_rng(seed)
    for sides in active:
        built = data.build(sides)
        assert built is not None
        C, Y = built
        assert C.shape == (row.size, 3) and Y.shape == (qp.H.shape[0], 3)
        for x in rng.uniform(-100, 100, (3, 2)):
            y, lam = _kkt(tube, sides, x)
            xa = np.array([x[0], x[1], 1.0])
            scale = 1.0 + np.abs(y).max()
            np.testing.assert_allclose(Y @ xa, y, rtol=0, atol=1e-9 * scale)
            # primal rows: s (g'y - b) - PRIMAL_TOL; dual rows: -s lam - DUAL_TOL
            b = np.where(sign > 0, qp.bu0[row] + qp.Eu[row] @ x, qp.bl0[row] + qp.El[row] @ x)
            want = sign * (qp.G[row] @ y - b) - ex.PRIMAL_TOL
            want[sides] = -sign[sides] * lam - ex.DUAL_TOL
            got = C @ xa
            fin = np.isfinite(want)
            assert fin.all()
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-8 * scale)


def _row_maxima(C: np.ndarray, d: float) -> np.ndarray | None:
    """Maximum of each row of ``C [x; 1]`` over ``{x in [-d, d]^2 : C [x; 1] <= 0}`` (LP)."""
    out = np.empty(C.shape[0])
    for i in range(C.shape[0]):
        res = linprog(
            -C[i, :2], A_ub=C[:, :2], b_ub=-C[:, 2], bounds=[(-d, d), (-d, d)], method="highs"
        )
        if res.status != 0:
            return None
        out[i] = -res.fun + C[i, 2]
    return out


def _check_against_lp(C: np.ndarray, d: float) -> int:
    """Kept rows: every row well above the drop threshold on the polygon, none well below."""
    keep = ex.touching_rows(C, d)
    if keep is None:  # (a degenerate polygon: every row is kept, see the next tests)
        return 0
    assert keep.dtype == np.intp
    top = _row_maxima(C, d)
    assert top is not None
    scale = np.abs(C[:, 2]) + np.abs(C[:, :2]).sum(axis=1) * d
    drop = -ex.PRUNE_RTOL * scale
    band = 1e-7 * scale + 1e-9  # far above the LP's tolerance, far below typical gaps
    kept = np.zeros(C.shape[0], dtype=bool)
    kept[keep] = True
    assert np.all(kept[top >= drop + band])
    assert not np.any(kept[top < drop - band])
    return int(np.count_nonzero(np.abs(top - drop) > band))


@pytest.mark.parametrize(("norm", "seed"), [("inf", 4), ("2", 5)])
def test_kept_rows_match_a_linear_program_per_row(norm: str, seed: int) -> None:
    tube, active = _laws(norm, seed)
    data = ex._qp_laws(tube.parametric_qp)
    decided = 0
    # the disk's certificates have 198 rows: fewer of them (one LP per row)
    for sides in active[: 5 if norm == "inf" else 2]:
        built = data.build(sides)
        assert built is not None
        for d in (1e3, 50.0)[: 2 if norm == "inf" else 1]:
            decided += _check_against_lp(np.ascontiguousarray(built[0]), d)
    assert decided > 0


def test_kept_rows_on_synthetic_polygons() -> None:
    """Tangents to a circle (kept), duplicates, far rows (dropped), rows through corners."""
    rng = np.random.default_rng(7)
    for _ in range(40):
        k = int(rng.integers(3, 9))
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        r = float(rng.uniform(1, 50))
        rows = [[math.cos(a), math.sin(a), -r] for a in ang]
        rows += [rows[0]]  # a duplicate
        rows += [[math.cos(a), math.sin(a), -r * 40] for a in rng.uniform(0, 6.3, 5)]
        # a row through a corner of the box (d = 100), outward
        rows += [[1.0, 1.0, -200.0]]
        C = np.array(rows)[rng.permutation(len(rows))].copy()
        _check_against_lp(C, 100.0)


def test_degenerate_polygons_keep_every_row() -> None:
    # empty regions: no polygon to prune on, every row is kept
    for C in (
        np.array([[0.0, 0.0, 1.0], [1.0, 0.0, -1.0]]),
        np.array([[1.0, 0.0, 5.0], [-1.0, 0.0, 5.0]]),
        np.array([[1.0, 1.0, 1.0], [-1.0, -1.0, 1.0], [0.0, 1.0, -1.0]]),
    ):
        assert ex.touching_rows(C, 10.0) is None


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_a_copied_law_cache_finds_its_qps_laws_and_answers_as_the_original(norm: str) -> None:
    import pickle

    tube, _ = _laws(norm, 4)
    batch = TubeBatch(tube)
    rng = np.random.default_rng(9)
    batch.solve(rng.uniform(-90, 90, (60, 2)))
    batch_cache = batch.cache
    copy = pickle.loads(pickle.dumps(batch_cache))
    # a plain pickle carries the QP: the copy's law data is its own QP's, rebuilt
    assert copy.qp is not batch_cache.qp and copy._data is ex._qp_laws(copy.qp)
    assert copy.n_regions == batch_cache.n_regions > 0
    for x0, x1 in rng.uniform(-90, 90, (200, 2)).tolist():
        j = batch_cache.locate(x0, x1)
        assert copy.locate(x0, x1) == j
        if j >= 0:
            assert copy.evaluate(j, x0, x1).tobytes() == batch_cache.evaluate(j, x0, x1).tobytes()


def test_the_laws_of_a_qp_are_built_once_and_again_after_a_clear(
    law_builds: list[int],
) -> None:
    tube, active = _laws("inf", 6)
    data = ex._qp_laws(tube.parametric_qp)
    assert data is ex._qp_laws(tube.parametric_qp)
    builds = law_builds
    builds[0] = 0  # count from here: the laws met above are built
    domain = tube.law_domain  # the domain of the batch's cache that met them
    first = [ex._memo_law(data, s, domain) for s in active]
    assert builds[0] == 0  # met by the cache already: built once, shared by the QP's caches
    ex.clear_law_memo()
    again = [ex._memo_law(data, s, domain) for s in active]
    assert builds[0] == len(active)
    for a, b in zip(first, again, strict=True):
        assert a is not None and b is not None and a is not b
        assert a.C.tobytes() == b.C.tobytes() and a.Y0.tobytes() == b.Y0.tobytes()
