"""The law cache's compiled kernels against their reference code, bit for bit.

:func:`encircle.tube.explicit.touching_rows` (the certificate pruning) and the elementwise
part of a law build (``_certificate``) have a compiled kernel
(``encircle._kernels.laws``). The kernel must keep the same rows (and return None in the
same cases) as the NumPy reference ``_touching_rows_reference``, and build the same bits:
checked on certificates recorded from real law builds (box and disk norms, at several
domains and on row subsets), on random ones and on degenerate ones, and on whole
episodes. The reference's kept rows are checked against an independent computation of the
polygon (:class:`scipy.spatial.HalfspaceIntersection`).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from typing import TypeAlias

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.optimize import linprog
from scipy.spatial import HalfspaceIntersection

import encircle
import encircle.tube.explicit as ex
from encircle import InputSet, Limits, TubeSettings, kernels
from encircle.experiments.families import FAMILIES, sample_scenario
from encircle.partition import AnglePartition
from encircle.tube import SectorTube, TubeBatch

numba = pytest.importorskip("numba", reason="the fast extra (numba) is not installed")

Rows: TypeAlias = NDArray[np.intp] | None
Cert: TypeAlias = tuple[NDArray[np.float64], float]
Build: TypeAlias = tuple[ex._QPLaws, NDArray[np.intp]]


def _kernel_rows(C: NDArray[np.float64], d: float) -> Rows:
    with kernels.use("numba"):
        return ex.touching_rows(C, d)


def _same_rows(a: Rows, b: Rows) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return a.dtype == b.dtype == np.intp and a.shape == b.shape and bool(np.all(a == b))


def _check_same(certs: list[Cert]) -> int:
    """Kernel and reference on every certificate; the number of None answers."""
    nones = 0
    for C, d in certs:
        with np.errstate(all="ignore"):  # inf - inf on non-finite rows: the kernel is silent
            want = ex._touching_rows_reference(C, d)
        got = _kernel_rows(C, d)
        assert _same_rows(got, want), (C.tolist(), d, got, want)
        nones += want is None
    return nones


@contextlib.contextmanager
def _fresh_law_memo() -> Iterator[None]:
    """An empty law memo for the block (so laws are built there, not reused)."""
    ex.clear_law_memo()
    yield


def _scenarios(count: int) -> list[encircle.Scenario]:
    """The paper's start in both norms, then paper-family starts, the norms in turn."""
    rng = np.random.default_rng(17)
    out = [encircle.Scenario.paper("inf"), encircle.Scenario.paper("2")]
    for k in range(count - 2):
        out.append(sample_scenario(FAMILIES[k % len(FAMILIES)], rng, norm=("inf", "2")[k % 2]))
    return out


def _tube(norm: str, rng: np.random.Generator) -> SectorTube:
    """A tube of a random sector (as in ``test_law_build``), reset away from the origin."""
    width = float(rng.uniform(0.9, 1.8))
    rest = (2 * math.pi - width) / 3
    A = AnglePartition(float(rng.uniform(-3, 3)), np.array([width, rest, rest, rest]))
    H = A.halfplanes(0)
    lim = Limits(InputSet(1.1, norm), InputSet(1.0, norm), capture_radius=5.0)  # type: ignore[arg-type]
    tube = SectorTube(H, lim, TubeSettings(horizon=10))
    mid = -(H[0] + H[1])
    tube.reset(mid / np.hypot(*mid) * 60)
    return tube


@pytest.fixture(scope="module")
def recorded() -> tuple[list[Cert], list[Build]]:
    """The pruning inputs and build calls of egp-tmpc episodes (reference backend)."""
    certs: list[Cert] = []
    builds: list[Build] = []
    reference_rows = ex.touching_rows
    reference_build = ex._QPLaws.build

    def rows(C: NDArray[np.float64], d: float) -> Rows:
        certs.append((C.copy(), float(d)))
        return reference_rows(C, d)

    def build(self: ex._QPLaws, sides: NDArray[np.intp]) -> object:
        builds.append((self, sides.copy()))
        return reference_build(self, sides)

    with kernels.use("python"), _fresh_law_memo(), pytest.MonkeyPatch.context() as mp:
        mp.setattr(ex, "touching_rows", rows)
        mp.setattr(ex._QPLaws, "build", build)
        for k, sc in enumerate(_scenarios(20)):
            with contextlib.suppress(encircle.NoEGPError, encircle.InfeasibleError):
                encircle.simulate(sc, "egp-tmpc", "widest-gap", seed=k, max_steps=60)
        # and the laws met by a tube of another sector width on random states
        rng = np.random.default_rng(23)
        for norm in ("inf", "2"):
            TubeBatch(_tube(norm, rng)).solve(rng.uniform(-150, 150, (60, 2)))
    sizes = {C.shape[0] for C, _ in certs}
    assert {60, 66, 180, 198} <= sizes  # both norms (the disk has 3 times the rows)
    return certs, builds


def test_kernel_keeps_the_reference_rows_on_real_certificates(
    recorded: tuple[list[Cert], list[Build]],
) -> None:
    certs = recorded[0]
    rng = np.random.default_rng(3)
    cases: list[Cert] = []
    for C, d in certs:
        cases += [(C, d), (C, 1e3), (C, 200.0), (C, 60.0), (C, 8.0), (C, 2.0)]
        m = C.shape[0]
        for size in (2, 3, 5, m // 6, m // 3, m // 2):  # row subsets: other polygons, ties
            cases.append((np.ascontiguousarray(C[np.sort(rng.choice(m, size, replace=False))]), d))
        cases.append((np.ascontiguousarray(C[rng.permutation(m)]), d))
        cases += [(C * 3.0, d), (C[:, [1, 0, 2]].copy(), 500.0), (-C, 20.0)]  # other roundings
    assert len(certs) >= 100 and len(cases) >= 2000
    _check_same(cases)


def _random_certificate(rng: np.random.Generator) -> NDArray[np.float64]:
    """Random rows around a random centre: tangents, far rows, a few cutting it, scaled."""
    m = int(rng.integers(1, 25))
    p = rng.uniform(-30, 30, 2)
    ang = rng.uniform(0, 2 * np.pi, m)
    a = np.column_stack([np.cos(ang), np.sin(ang)])
    a += rng.normal(0, 0.3, (m, 2)) * (rng.random((m, 1)) < 0.3)
    r = rng.uniform(0.1, 30, m) * rng.choice([1.0, 1.0, 1.0, 5.0, -0.05], m)
    C = np.column_stack([a, -(a @ p) - r])
    return C * 10.0 ** rng.uniform(-3, 3, (m, 1))


def _degenerate_certificates() -> list[NDArray[np.float64]]:
    inf, nan = math.inf, math.nan
    d = 10.0
    rows = [
        [[0.0, 0.0, 0.0]],  # all zero: exactly on the bound everywhere
        [[0.0, 0.0, 0.0], [1.0, 0.0, -1.0]],
        [[0.0, 0.0, -0.0], [-0.0, 0.0, 0.0], [1.0, 1.0, -2 * d]],
        [[1.0, 1.0, -2 * d]],  # exactly touches the corner (d, d)
        [[1.0, 1.0, -2 * d], [-1.0, 1.0, -2 * d], [1.0, 0.0, -d]],  # through corners
        [[1.0, 0.0, -d], [0.0, 1.0, -d]],  # the box's own edges
        [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]],  # a segment: degenerate
        [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0]],  # a point
        [[1.0, 0.0, 1.0], [-1.0, 0.0, 1.0]],  # empty
        [[0.0, 0.0, 1.0]],  # empty: violated everywhere
        [[1.0, 0.0, 0.0]],  # half the box, through two edge midpoints
        [[1.0, 0.0, -d + 1e-12], [1.0, 0.0, -d - 1e-12]],  # near-duplicate edges
        [[inf, 0.0, 0.0]],
        [[0.0, 0.0, -inf]],
        [[0.0, 0.0, inf]],
        [[1.0, 0.0, 0.0], [nan, 0.0, 0.0]],
        [[1.0, 0.0, -1.0], [0.0, 0.0, nan]],
        [[1e308, 1e308, 0.0], [-1.0, 0.0, -1.0]],  # overflow to inf at vertices
        [[1e-300, -1e-300, 5e-324], [1.0, 0.0, -1.0]],  # tiny and subnormal
        [[1.0, 1e-17, -d], [1.0, -1e-17, -d]],  # nearly parallel, nearly collinear
    ]
    out = [np.array(r, dtype=float) for r in rows]
    # a thin sliver, and a polygon with many nearly collinear edges (a 200-gon)
    out.append(np.array([[0.0, 1.0, -1e-9], [0.0, -1.0, -1e-9], [1.0, 0.0, -1.0]]))
    ang = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    out.append(np.column_stack([np.cos(ang), np.sin(ang), -np.full(200, 5.0)]))
    return out


def test_kernel_keeps_the_reference_rows_on_random_and_degenerate_certificates() -> None:
    rng = np.random.default_rng(11)
    cases: list[Cert] = [(C, d) for C in _degenerate_certificates() for d in (10.0, 1.0, 1e3)]
    for _ in range(2000):
        cases.append((_random_certificate(rng), float(rng.choice([1.0, 50.0, 1e3]))))
    nones = _check_same(cases)
    assert 10 < nones < len(cases) // 2  # both answers are exercised


def test_non_contiguous_and_integer_inputs_give_the_same_rows() -> None:
    C = np.array([[1.0, 0.0, -1.0, 9.0], [0.0, 1.0, -2.0, 9.0], [-1.0, -1.0, -50.0, 9.0]])
    view = C[:, :3]  # not contiguous
    assert _same_rows(_kernel_rows(view, 10), ex._touching_rows_reference(view, 10))
    with kernels.use("python"):
        assert _same_rows(ex.touching_rows(view, 10.0), ex._touching_rows_reference(view, 10.0))


def _polygon(C: NDArray[np.float64], d: float) -> tuple[NDArray[np.float64], float] | None:
    """Vertices of ``{x in [-d, d]^2 : C [x; 1] <= 0}`` and its inradius (None if empty)."""
    box = np.array([[1.0, 0.0, -d], [-1.0, 0.0, -d], [0.0, 1.0, -d], [0.0, -1.0, -d]])
    A = np.vstack([C, box])
    # the Chebyshev centre: max r s.t. a' x + |a| r <= -c
    norm = np.hypot(A[:, 0], A[:, 1])
    ok = norm > 0
    if np.any(A[~ok, 2] > 0):
        return None
    A = A[ok]
    res = linprog(
        [0.0, 0.0, -1.0],
        A_ub=np.column_stack([A[:, :2], norm[ok]]),
        b_ub=-A[:, 2],
        bounds=[(-d, d), (-d, d), (0, None)],
        method="highs",
    )
    if res.status != 0 or res.x[2] <= 1e-6 * d:
        return None
    hs = HalfspaceIntersection(A, res.x[:2])
    return hs.intersections, float(res.x[2])


def test_reference_rows_match_the_polygon_by_halfspace_intersection(
    recorded: tuple[list[Cert], list[Build]],
) -> None:
    """Kept rows reach the drop threshold on the polygon; dropped rows stay below it."""
    rng = np.random.default_rng(5)
    cases: list[Cert] = [(_random_certificate(rng), 50.0) for _ in range(150)]
    cases += recorded[0][::5]
    decided = 0
    for C, d in cases:
        keep = ex._touching_rows_reference(C, d)
        poly = _polygon(C, d)
        if poly is None:
            continue  # empty or thin: no polygon to check the pruning on
        V, _ = poly
        assert keep is not None
        top = (C[:, :2] @ V.T).max(axis=1) + C[:, 2]
        scale = np.abs(C[:, 2]) + (np.abs(C[:, 0]) + np.abs(C[:, 1])) * d
        drop = -ex.PRUNE_RTOL * scale
        band = 1e-7 * scale  # far above the intersection's rounding
        kept = np.zeros(C.shape[0], dtype=bool)
        kept[keep] = True
        assert np.all(kept[top >= drop + band])
        assert not np.any(kept[top < drop - band])
        decided += int(np.count_nonzero(np.abs(top - drop) > band))
    assert decided > 500


def test_law_builds_are_the_same_bits(recorded: tuple[list[Cert], list[Build]]) -> None:
    builds = recorded[1]
    assert len(builds) > 20
    for data, sides in builds:
        with kernels.use("python"):
            want = data.build(sides)
        with kernels.use("numba"):
            got = data.build(sides)
        assert want is not None and got is not None
        for a, b in zip(want, got, strict=True):
            assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def test_certificate_kernel_matches_the_reference_with_non_finite_entries() -> None:
    rng = np.random.default_rng(9)
    laws = kernels.load("laws")
    for trial in range(300):
        m, n, a = int(rng.integers(1, 12)), int(rng.integers(1, 6)), 0
        GY, B = rng.normal(size=(m, 3)) * 1e3, rng.normal(size=(m, 3))
        sign = rng.choice([-1.0, 1.0], m)
        a = int(rng.integers(0, m + 1))
        sides = np.sort(rng.choice(m, a, replace=False)).astype(np.intp)
        lam, Y = rng.normal(size=(a, 3)), rng.normal(size=(n, 3))
        target = (GY, B, lam, Y)[trial % 4]
        if trial % 3 == 0 and target.size:
            target.flat[int(rng.integers(target.size))] = (math.inf, -math.inf, math.nan)[
                trial % 5 % 3
            ]
        want = ex._certificate_reference(GY, B, sign, sides, lam, Y)
        ok, got = laws.certificate(GY, B, sign, sides, lam, Y, ex.PRIMAL_TOL, ex.DUAL_TOL)
        assert ok == (want is not None)
        if want is not None:
            assert got.tobytes() == want.tobytes()


def _episode_bits(backend: str) -> list[bytes]:
    out: list[bytes] = []
    with kernels.use(backend), _fresh_law_memo():  # type: ignore[arg-type]
        for k, sc in enumerate(_scenarios(4)):
            ep = encircle.simulate(sc, "egp-tmpc", "widest-gap", seed=k, max_steps=150)
            for a in (ep.pursuers, ep.evader, ep.pursuer_inputs, ep.evader_inputs):
                out.append(np.ascontiguousarray(a).tobytes())
            out.append(repr((ep.capture_step, ep.solver_failures)).encode())
    return out


def test_whole_episodes_are_the_same_bits_in_both_backends() -> None:
    assert _episode_bits("python") == _episode_bits("numba")
