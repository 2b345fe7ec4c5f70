"""The shared, sector-independent parts of the tube QP and its laws, against the formulas.

:func:`~encircle.tube.qp.build_condensed_qp` builds only the rows of the state set per
sector and takes the rest (Hessian, error and input rows) from a memo keyed by the exact
horizon, weights and sets; the law data take the Hessian's inverse and the one-sided
constraint pattern from memos keyed by exact bytes; :func:`touching_rows` and the law's
columns are computed with fewer numpy calls. Each is compared here, bit for bit (``tobytes``,
so the sign of zeros counts), with the uncached construction written out with ``np.kron``,
``np.linalg.inv`` and the original loops.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from tests.references import condensed_qp

from encircle.scenario import Limits, TubeSettings
from encircle.sets import InputSet
from encircle.tube import SectorTube
from encircle.tube import explicit as ex
from encircle.tube import qp as qpm
from encircle.tube.qp import build_condensed_qp
from encircle.tube.sets import input_set_polygon


def _poly(r: float, sides: int) -> tuple[str, bytes, bytes]:
    C, d = input_set_polygon(r, sides)
    return ("poly", np.ascontiguousarray(C).tobytes(), np.asarray(d, float).tobytes())


_SETS = [
    (("box", 1.1), ("box", 0.3)),
    (("box", 1.0), None),
    (_poly(1.0, 16), _poly(0.4, 16)),
    (_poly(1.0, 8), None),
    (_poly(1.0, 8), ("box", 0.2)),
]


@pytest.mark.parametrize("sets", range(len(_SETS)))
def test_condensed_qp_matches_the_uncached_construction(sets: int) -> None:
    err, inp = _SETS[sets]
    rng = np.random.default_rng(sets)
    for trial in range(40):
        k = int(rng.choice([2, 4]))
        A = rng.normal(size=(k, 2))
        A /= np.linalg.norm(A, axis=1)[:, None]
        if trial % 4 == 0:  # signed zeros in the rows: their products must keep the sign
            A[0, 0], A[1, 1] = 0.0, -0.0
        b = -rng.uniform(0.0, 1.0, size=k)
        K = int(rng.integers(1, 12))
        Q = rng.normal(size=(2, 2))
        QRP = np.stack([Q @ Q.T + np.eye(2), rng.uniform(0.1, 2) * np.eye(2), 3.0 * np.eye(2)])
        qp = build_condensed_qp(A.tobytes(), b.tobytes(), K, QRP.tobytes(), err, inp)
        want = condensed_qp(A, b, K, QRP, err, inp)
        got = (qp.H, qp.f, qp.G, qp.bu0, qp.Eu, qp.bl0, qp.El)
        for name, w, g in zip(("H", "f", "G", "bu0", "Eu", "bl0", "El"), want, got, strict=True):
            assert g.shape == w.shape and g.tobytes() == w.tobytes(), (name, trial)
            assert not g.flags.writeable
        assert qp.n_simple == qp.n_vars == want[0].shape[0]


def test_kron_eye_is_numpys_kron() -> None:
    rng = np.random.default_rng(7)
    for n in (1, 2, 5, 11):
        A = rng.normal(size=(int(rng.integers(1, 5)), 2))
        A[0, 0] = -0.0
        assert qpm._kron_eye(n, A).tobytes() == np.kron(np.eye(n), A).tobytes()


def test_sectors_share_the_sector_free_part() -> None:
    """Two sectors of the same horizon, weights and sets share one read-only Hessian."""
    QRP = np.stack([np.eye(2), 0.5 * np.eye(2), 2.0 * np.eye(2)]).tobytes()
    err, inp = ("box", 1.1), ("box", 0.3)
    A1 = np.array([[1.0, 0.0], [0.0, 1.0]])
    A2 = np.array([[0.6, 0.8], [-0.8, 0.6]])
    b = np.array([-1.0, -1.0])
    q1 = build_condensed_qp(A1.tobytes(), b.tobytes(), 5, QRP, err, inp)
    q2 = build_condensed_qp(A2.tobytes(), b.tobytes(), 5, QRP, err, inp)
    assert q1 is not q2 and q1.H is q2.H and not q1.H.flags.writeable
    assert q1.G.tobytes() != q2.G.tobytes()
    assert qpm._sector_free.cache_info().maxsize is not None


def _tube(norm: str, A: np.ndarray, formulation: str = "first-step") -> SectorTube:
    lim = Limits(pursuer=InputSet(1.5, norm), evader=InputSet(1.0, norm), capture_radius=0.5)  # type: ignore[arg-type]
    return SectorTube(A, lim, TubeSettings(), formulation=formulation)  # type: ignore[arg-type]


def _sector(t0: float, width: float) -> np.ndarray:
    t1 = t0 + width
    return np.array([[math.sin(t0), -math.cos(t0)], [-math.sin(t1), math.cos(t1)]])


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_law_data_match_the_direct_computation(norm: str) -> None:
    rng = np.random.default_rng(11)
    for _ in range(6):
        tube = _tube(norm, _sector(rng.uniform(-3, 3), rng.uniform(0.8, 2.0)))
        qp = tube.parametric_qp
        data = ex._QPLaws(qp)
        Hinv = np.linalg.inv(qp.H)
        Hinv = 0.5 * (Hinv + Hinv.T)
        assert data.Hinv.tobytes() == Hinv.tobytes()
        assert data.Hinv_f.tobytes() == (Hinv @ qp.f).tobytes()
        up = np.flatnonzero(np.isfinite(qp.bu0))
        lo = np.flatnonzero(np.isfinite(qp.bl0))
        rows = np.concatenate([up, lo])
        assert data.side_G.tobytes() == qp.G[rows].tobytes()
        sign = np.concatenate([np.ones(up.size), -np.ones(lo.size)])
        assert data.side_sign.tobytes() == sign.tobytes()
        B = np.column_stack(
            [np.concatenate([qp.Eu[up], qp.El[lo]]), np.concatenate([qp.bu0[up], qp.bl0[lo]])]
        )
        assert data.side_B.tobytes() == B.tobytes()
        up_side = [-1] * qp.G.shape[0]
        lo_side = [-1] * qp.G.shape[0]
        for s, i in enumerate(up.tolist()):
            up_side[i] = s
        for s, i in enumerate(lo.tolist()):
            lo_side[i] = up.size + s
        assert data.up_list == up_side and data.lo_list == lo_side
        assert data.up_side.tolist() == up_side and data.lo_side.tolist() == lo_side
        assert data.n_sides == rows.size
    assert len(ex._HINV_MEMO) <= ex._HINV_MEMO_SIZE


def _reference_build(data: ex._QPLaws, sides: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    Ga = data.side_G[sides]
    HG = data.Hinv @ Ga.T
    rhs = data.side_B[sides].copy()
    rhs[:, 2] += Ga @ data.Hinv_f
    try:
        lam = -np.linalg.solve(Ga @ HG, rhs) if sides.size else np.zeros((0, 3))
    except np.linalg.LinAlgError:
        return None
    Y = -(HG @ lam)
    Y[:, 2] -= data.Hinv_f
    C = data.side_sign[:, None] * (data.side_G @ Y - data.side_B)
    C[:, 2] -= ex.PRIMAL_TOL
    C[sides] = -data.side_sign[sides][:, None] * lam
    C[sides, 2] -= ex.DUAL_TOL
    if not (np.all(np.isfinite(C)) and np.all(np.isfinite(Y))):
        return None
    return C, Y


def _reference_touching_rows(C: np.ndarray, d: float) -> np.ndarray | None:
    C2, c = C[:, :2], C[:, 2]
    scale = np.abs(c) + np.abs(C2).sum(axis=1) * d
    drop_below = -ex.PRUNE_RTOL * scale
    cut_above = 1e-3 * ex.PRUNE_RTOL * scale
    poly = [(-d, -d), (d, -d), (d, d), (-d, d)]
    for _ in range(C.shape[0] + 1):
        V = np.array(poly)
        vals = C2 @ V.T + c[:, None]
        excess = vals.max(axis=1) - cut_above
        j = int(excess.argmax())
        if not excess[j] > 0.0:
            break
        poly = ex._clip(poly, vals[j].tolist())
        if len(poly) < 3:
            return None
    worst = (C2 @ np.array(poly).T + c[:, None]).max(axis=1)
    if not np.all(np.isfinite(worst)):
        return None
    return np.flatnonzero(worst >= drop_below)


@pytest.mark.parametrize(("norm", "formulation"), [("inf", "first-step"), ("2", "paper")])
def test_laws_match_the_reference_construction(norm: str, formulation: str) -> None:
    """Laws met along random walks: the law, its pruned rows and its columns, bit for bit."""
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(4):
        tube = _tube(norm, _sector(rng.uniform(-3, 3), rng.uniform(0.8, 2.0)), formulation)
        data = ex._QPLaws(tube.parametric_qp)
        # a point well inside the sector, then a random walk (laws at many active sets)
        a = tube.A
        x = -(a[0] + a[1]) * 8.0
        tube.reset(x)
        for _ in range(30):
            x = x + rng.uniform(-1.5, 1.5, 2)
            tube.control(x)
        cache = tube._laws
        assert cache is not None
        for i, law in enumerate(cache._laws):
            key = next(k for k, v in cache._keys.items() if v == i)
            sides = np.frombuffer(key, dtype=np.intp)
            want = _reference_build(data, sides)
            got = data.build(sides)
            assert want is not None and got is not None
            assert got[0].tobytes() == want[0].tobytes() and got[1].tobytes() == want[1].tobytes()
            assert law.C.tobytes() == want[0].tobytes()
            for col, ref in zip((law.Y0, law.Y1, law.Y2), want[1].T, strict=True):
                assert (
                    col.flags.c_contiguous and col.tobytes() == np.ascontiguousarray(ref).tobytes()
                )
            assert law.head == [tuple(r) for r in want[1][:4].tolist()]
            for dom in (cache.domain, 10.0, 1e6):
                keep = ex.touching_rows(want[0], dom)
                ref_keep = _reference_touching_rows(want[0], dom)
                assert (keep is None) == (ref_keep is None)
                if keep is not None and ref_keep is not None:
                    assert keep.tobytes() == ref_keep.tobytes()
            checked += 1
    assert checked >= 4


def test_touching_rows_matches_the_reference_on_random_certificates() -> None:
    rng = np.random.default_rng(2)
    for _ in range(300):
        m = int(rng.integers(1, 40))
        C = rng.normal(size=(m, 3))
        C[:, 2] -= rng.uniform(0.0, 3.0, m)
        if rng.random() < 0.3:
            C[0, :2] = 0.0
        d = float(rng.choice([1.0, 10.0, 1e3]))
        keep, ref = ex.touching_rows(C, d), _reference_touching_rows(C, d)
        assert (keep is None) == (ref is None)
        if keep is not None and ref is not None:
            assert keep.tobytes() == ref.tobytes()
