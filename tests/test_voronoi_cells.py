"""The evader's Voronoi cell: hand-checked cells, degenerate input, scipy cross-check."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import Voronoi

from encircle.errors import ValidationError
from encircle.geometry import angles, hull_margin
from encircle.voronoi_cells import BOUNDARY, DEFAULT_BOX_HALF_SIZE, EvaderCell, evader_cell

ATOL = 1e-12


def edges_by_owner(cell: EvaderCell) -> dict[int, list[tuple[float, float]]]:
    V = cell.vertices
    out: dict[int, list[tuple[float, float]]] = {}
    for k, owner in enumerate(cell.owners):
        a, b = V[k], V[(k + 1) % len(V)]
        out.setdefault(int(owner), []).append((tuple(a), tuple(b)))
    return out


def same_polygon(a: np.ndarray, b: np.ndarray, atol: float = 1e-9) -> bool:
    """Same vertex set (any starting vertex)."""
    if a.shape != b.shape:
        return False
    for shift in range(len(b)):
        if np.allclose(a, np.roll(b, shift, axis=0), rtol=0, atol=atol):
            return True
    return False


def check_invariants(cell: EvaderCell, evader, pursuers, box: float) -> None:
    """What every cell must satisfy, whatever the configuration."""
    e = np.asarray(evader, float)
    P = np.asarray(pursuers, float)
    V = cell.vertices
    K = len(V)
    scale = max(1.0, float(np.abs(P).max()), float(np.abs(e).max()), box)
    tol = 1e-7 * scale
    assert K >= 3 and cell.owners.shape == (K,)
    assert cell.area > 0
    # convex, counter-clockwise, evader strictly inside
    rel = V - e
    nxt = np.roll(rel, -1, axis=0)
    cross = rel[:, 0] * nxt[:, 1] - rel[:, 1] * nxt[:, 0]
    assert np.all(cross > 0)
    edge = nxt - rel
    turn = (
        edge[:, 0] * np.roll(edge, -1, axis=0)[:, 1] - edge[:, 1] * np.roll(edge, -1, axis=0)[:, 0]
    )
    assert np.all(turn >= -tol * scale)
    # inside the box and every bisector half-plane: no point is closer to a pursuer
    assert np.all(np.abs(rel) <= box + tol)
    for p in P:
        d_e = np.hypot(*(V - e).T)
        d_p = np.hypot(*(V - p).T)
        assert np.all(d_e <= d_p + tol)
    # each owned edge lies on its owner's bisector (or on the box)
    for k, owner in enumerate(cell.owners):
        a, b = V[k], V[(k + 1) % K]
        if owner == BOUNDARY:
            on_box = [
                np.isclose(abs(a[c] - e[c]), box, atol=tol) and np.isclose(a[c], b[c], atol=tol)
                for c in (0, 1)
            ]
            assert any(on_box)
        else:
            p = P[owner]
            for v in (a, b):
                assert math.isclose(np.hypot(*(v - e)), np.hypot(*(v - p)), abs_tol=tol)
    # shared edges are on the bisectors, and their midpoints too
    for i, p in enumerate(P):
        if cell.neighbours[i]:
            for v in (*cell.shared_edges[i], cell.midpoints[i]):
                assert math.isclose(np.hypot(*(v - e)), np.hypot(*(v - p)), abs_tol=tol)
            assert np.hypot(*(cell.shared_edges[i, 1] - cell.shared_edges[i, 0])) > 0
        else:
            assert np.all(np.isnan(cell.shared_edges[i]))
    assert set(cell.owners[cell.owners >= 0]) <= set(np.flatnonzero(cell.neighbours))
    # canonical start: the vertex of smallest angle (the package's [0, 2*pi) convention)
    assert int(np.argmin(angles(rel))) == 0


# -- hand-checked cells -------------------------------------------------------------------
def test_bounded_triangle_by_hand():
    # bisectors x <= 2, y <= 3, x + y >= -2: the triangle (2, 3), (-5, 3), (2, -4)
    P = [[4.0, 0.0], [0.0, 6.0], [-2.0, -2.0]]
    cell = evader_cell([0.0, 0.0], P, box_half_size=100.0)
    np.testing.assert_allclose(cell.vertices, [[2, 3], [-5, 3], [2, -4]], rtol=0, atol=ATOL)
    assert cell.owners.tolist() == [1, 2, 0]
    assert not cell.clipped
    assert cell.neighbours.tolist() == [True, True, True]
    np.testing.assert_allclose(
        cell.midpoints, [[2.0, -0.5], [-1.5, 3.0], [-1.5, -0.5]], rtol=0, atol=ATOL
    )
    # counter-clockwise endpoints: pursuer 0's edge x = 2 runs upward
    np.testing.assert_allclose(cell.shared_edges[0], [[2, -4], [2, 3]], rtol=0, atol=ATOL)
    assert cell.area == pytest.approx(24.5, abs=1e-12)  # 7 * 7 / 2
    np.testing.assert_allclose(cell.centroid, [-1.0 / 3.0, 2.0 / 3.0], rtol=0, atol=ATOL)
    np.testing.assert_allclose(cell.farthest_vertex(), [-5, 3], rtol=0, atol=ATOL)
    check_invariants(cell, [0, 0], P, 100.0)


def test_non_neighbour_has_no_edge():
    # (10, 10): bisector x + y <= 10 passes outside the triangle (its corner (2, 3) has 5)
    P = [[4.0, 0.0], [0.0, 6.0], [-2.0, -2.0], [10.0, 10.0]]
    cell = evader_cell([0.0, 0.0], P, box_half_size=100.0)
    assert cell.neighbours.tolist() == [True, True, True, False]
    assert np.all(np.isnan(cell.midpoints[3]))
    check_invariants(cell, [0, 0], P, 100.0)


def test_translation_moves_the_cell():
    P = np.array([[4.0, 0.0], [0.0, 6.0], [-2.0, -2.0]])
    shift = np.array([-30.5, 17.25])
    a = evader_cell([0.0, 0.0], P, 100.0)
    b = evader_cell(shift, P + shift, 100.0)
    np.testing.assert_allclose(b.vertices, a.vertices + shift, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.midpoints, a.midpoints + shift, rtol=0, atol=1e-12)
    assert b.owners.tolist() == a.owners.tolist()


def test_unbounded_cell_is_cut_by_the_box():
    # evader outside the hull of (2, 1), (2, -1): bisectors 2x + y <= 2.5 and 2x - y <= 2.5
    P = [[2.0, 1.0], [2.0, -1.0]]
    cell = evader_cell([0.0, 0.0], P, box_half_size=10.0)
    assert hull_margin(P, [0.0, 0.0]) < 0
    expected = [[1.25, 0.0], [-3.75, 10.0], [-10.0, 10.0], [-10.0, -10.0], [-3.75, -10.0]]
    np.testing.assert_allclose(cell.vertices, expected, rtol=0, atol=ATOL)
    assert cell.owners.tolist() == [0, BOUNDARY, BOUNDARY, BOUNDARY, 1]
    assert cell.clipped
    np.testing.assert_allclose(cell.midpoints, [[-1.25, 5.0], [-1.25, -5.0]], rtol=0, atol=ATOL)
    check_invariants(cell, [0, 0], P, 10.0)


def test_box_size_moves_the_midpoints_of_an_unbounded_cell():
    P = [[2.0, 1.0], [2.0, -1.0]]
    small = evader_cell([0.0, 0.0], P, box_half_size=10.0)
    large = evader_cell([0.0, 0.0], P, box_half_size=20.0)
    # the edge of pursuer 0 runs from (1.25, 0) to the top side y = b at x = (2.5 - b) / 2
    np.testing.assert_allclose(large.midpoints[0], [0.5 * (1.25 - 8.75), 10.0], atol=ATOL)
    assert not np.allclose(small.midpoints, large.midpoints)


def test_bounded_cell_inside_the_box_is_independent_of_the_box():
    P = [[4.0, 0.0], [0.0, 6.0], [-2.0, -2.0]]
    a = evader_cell([0.0, 0.0], P, 10.0)
    b = evader_cell([0.0, 0.0], P, 1e4)
    np.testing.assert_allclose(a.vertices, b.vertices, rtol=0, atol=1e-11)
    assert not a.clipped and not b.clipped


def test_bounded_cell_larger_than_the_box_is_clipped():
    # the triangle reaches x = -5: a box of half-side 4 cuts it
    cell = evader_cell([0.0, 0.0], [[4.0, 0.0], [0.0, 6.0], [-2.0, -2.0]], 4.0)
    assert cell.clipped
    assert np.all(np.abs(cell.vertices) <= 4.0 + 1e-12)
    check_invariants(cell, [0, 0], [[4.0, 0.0], [0.0, 6.0], [-2.0, -2.0]], 4.0)


def test_paper_scenario_initial_cell_fits_the_default_box():
    from encircle import Scenario

    s = Scenario.paper()
    cell = evader_cell(s.evader, s.pursuers)
    assert cell.box_half_size == DEFAULT_BOX_HALF_SIZE
    assert not cell.clipped
    assert cell.neighbours.all()  # all five pursuers are Voronoi neighbours at t = 0
    np.testing.assert_allclose(cell.farthest_vertex(), [32.0, -122.0], rtol=0, atol=1e-9)


# -- degenerate input ---------------------------------------------------------------------
def test_collinear_points_give_a_strip():
    P = [[2.0, 0.0], [4.0, 0.0], [-3.0, 0.0]]
    cell = evader_cell([0.0, 0.0], P, 10.0)
    np.testing.assert_allclose(
        cell.vertices, [[1, 10], [-1.5, 10], [-1.5, -10], [1, -10]], rtol=0, atol=ATOL
    )
    assert cell.neighbours.tolist() == [True, False, True]  # (4, 0) is hidden behind (2, 0)
    np.testing.assert_allclose(cell.midpoints[[0, 2]], [[1, 0], [-1.5, 0]], rtol=0, atol=ATOL)
    check_invariants(cell, [0, 0], P, 10.0)


def test_collinear_on_one_side_gives_a_half_plane():
    cell = evader_cell([0.0, 0.0], [[2.0, 0.0], [4.0, 0.0]], 10.0)
    np.testing.assert_allclose(
        cell.vertices, [[1, 10], [-10, 10], [-10, -10], [1, -10]], rtol=0, atol=ATOL
    )
    np.testing.assert_allclose(cell.midpoints[0], [1, 0], rtol=0, atol=ATOL)


@pytest.mark.parametrize("first", [True, False], ids=["clipped-first", "clipped-last"])
def test_zero_length_edge_is_no_neighbour(first):
    # x + y <= 2 (from (2, 2)) touches the square |x|, |y| <= 1 only at its corner (1, 1)
    square = [[2.0, 0.0], [0.0, 2.0], [-2.0, 0.0], [0.0, -2.0]]
    P = [[2.0, 2.0], *square] if first else [*square, [2.0, 2.0]]
    cell = evader_cell([0.0, 0.0], P, 10.0)
    corner = 0 if first else 4
    np.testing.assert_allclose(cell.vertices, [[1, 1], [-1, 1], [-1, -1], [1, -1]], atol=ATOL)
    assert not cell.neighbours[corner]
    assert cell.neighbours.sum() == 4
    assert corner not in cell.owners.tolist()
    check_invariants(cell, [0, 0], P, 10.0)


def test_pursuer_on_the_evader_owns_nothing():
    P = [[0.0, 0.0], [2.0, 0.0], [2.0, 0.0], [-2.0, 0.0]]
    cell = evader_cell([0.0, 0.0], P, 10.0)
    assert cell.neighbours.tolist() == [False, True, True, True]
    # coincident pursuers 1 and 2 share the edge x = 1; the owner is the lower index
    np.testing.assert_allclose(cell.shared_edges[1], cell.shared_edges[2], rtol=0, atol=0)
    np.testing.assert_allclose(cell.midpoints[1], [1.0, 0.0], atol=ATOL)
    assert 1 in cell.owners.tolist() and 2 not in cell.owners.tolist()
    check_invariants(cell, [0, 0], P, 10.0)


def test_every_pursuer_on_the_evader_leaves_the_box():
    cell = evader_cell([5.0, 5.0], [[5.0, 5.0], [5.0, 5.0]], 10.0)
    np.testing.assert_allclose(cell.vertices, [[15, 15], [-5, 15], [-5, -5], [15, -5]])
    assert cell.owners.tolist() == [BOUNDARY] * 4
    assert not cell.neighbours.any()
    np.testing.assert_allclose(cell.centroid, [5.0, 5.0], atol=ATOL)


def test_pursuer_at_the_mirror_image_shares_the_box_side():
    # (20, 0) mirrors the evader across the side x = 10: its bisector is that side
    cell = evader_cell([0.0, 0.0], [[20.0, 0.0], [-2.0, 0.0]], 10.0)
    assert cell.neighbours.tolist() == [True, True]
    np.testing.assert_allclose(cell.shared_edges[0], [[10, -10], [10, 10]], atol=ATOL)
    assert 0 in cell.owners.tolist()


def test_pursuer_within_rounding_of_the_evader_counts_as_on_it():
    cell = evader_cell([1.0, 1.0], [[1.0 + 1e-14, 1.0], [5.0, 1.0]], 10.0)
    assert cell.neighbours.tolist() == [False, True]
    cell = evader_cell([0.0, 0.0], [[5e-324, 0.0], [10.0, 0.0], [0.0, -10.0]], 10.0)
    assert not cell.neighbours[0]


def test_huge_coordinates():
    e = [1e12, -1e12]
    P = [[1e12 + 10, -1e12], [1e12, -1e12 + 10], [1e12 - 10, -1e12 - 10]]
    cell = evader_cell(e, P, 100.0)
    assert cell.neighbours.all()
    check_invariants(cell, e, P, 100.0)


# -- validation ---------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "big", None, True])
def test_box_size_is_validated(bad):
    with pytest.raises(ValidationError, match="box_half_size"):
        evader_cell([0.0, 0.0], [[1.0, 0.0]], bad)


def test_positions_are_validated():
    with pytest.raises(ValidationError, match="evader"):
        evader_cell([0.0, 0.0, 0.0], [[1.0, 0.0]])
    with pytest.raises(ValidationError, match="pursuers"):
        evader_cell([0.0, 0.0], [[1.0, math.nan]])
    with pytest.raises(ValidationError, match="pursuers"):
        evader_cell([0.0, 0.0], np.zeros((0, 2)))


def test_cell_arrays_are_read_only_and_to_dict():
    cell = evader_cell([0.0, 0.0], [[4.0, 0.0], [0.0, 6.0], [-2.0, -2.0], [10.0, 10.0]], 100.0)
    with pytest.raises(ValueError):
        cell.vertices[0, 0] = 1.0
    d = cell.to_dict()
    assert d["owners"] == [1, 2, 0] and d["shared_edges"][3] is None
    assert d["box_half_size"] == 100.0


# -- cross-check against scipy and properties ---------------------------------------------
def scipy_cell(e: np.ndarray, P: np.ndarray, box: float) -> np.ndarray:
    """The evader's region in scipy's Voronoi diagram with the evader mirrored across the box."""
    mirrors = e + np.array([[2 * box, 0], [-2 * box, 0], [0, 2 * box], [0, -2 * box]])
    vor = Voronoi(np.vstack([e, P, mirrors]))
    region = vor.regions[vor.point_region[0]]
    assert -1 not in region
    return vor.vertices[region]


coords = st.floats(-60.0, 60.0, allow_nan=False, width=64)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(coords, coords), min_size=1, max_size=8),
    st.tuples(coords, coords),
    st.sampled_from([5.0, 40.0, 150.0]),
)
def test_matches_scipy_and_invariants(pursuers, evader, box):
    P = np.array(pursuers, dtype=float)
    e = np.array(evader, dtype=float)
    d = np.hypot(*(P - e).T)
    # scipy (Qhull) needs points in general position and well separated
    if d.min() < 1e-3 or len({(round(x, 6), round(y, 6)) for x, y in pursuers}) < len(pursuers):
        return
    cell = evader_cell(e, P, box)
    check_invariants(cell, e, P, box)
    ref = scipy_cell(e, P, box)
    # same polygon up to vertices merged at a distance (Qhull keeps near-duplicate vertices)
    for v in ref:
        assert np.min(np.hypot(*(cell.vertices - v).T)) <= 1e-6 * max(1.0, box)
    for v in cell.vertices:
        assert np.min(np.hypot(*(ref - v).T)) <= 1e-6 * max(1.0, box)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.tuples(st.integers(-3, 3), st.integers(-3, 3)), min_size=1, max_size=7),
    st.tuples(st.integers(-3, 3), st.integers(-3, 3)),
)
def test_lattice_configurations_never_fail(pursuers, evader):
    # coincident, collinear and cocircular points abound on a small lattice
    P = np.array(pursuers, dtype=float)
    cell = evader_cell(evader, P, 4.0)
    check_invariants(cell, evader, P, 4.0)


def test_exact_bounded_cell_matches_scipy_without_mirrors():
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(20):
        P = rng.uniform(-50, 50, size=(7, 2))
        e = rng.uniform(-5, 5, size=2)
        if hull_margin(P, e) <= 1.0:
            continue
        cell = evader_cell(e, P, 1e6)
        vor = Voronoi(np.vstack([e, P]))
        region = vor.regions[vor.point_region[0]]
        if -1 in region:
            continue
        ref = vor.vertices[region]
        if np.abs(ref - e).max() > 1e6:
            continue
        assert not cell.clipped
        assert same_polygon(cell.vertices, ref[::-1], atol=1e-6) or same_polygon(
            cell.vertices, ref, atol=1e-6
        )
        checked += 1
    assert checked >= 5


def _exact_cell(e, P, b):
    """The clipped cell in rational arithmetic (brute force, independent of the clipping):
    every pairwise intersection of the constraint lines kept if it satisfies all of them
    exactly, then their convex hull (exact monotone chain)."""
    from fractions import Fraction

    ex, ey = Fraction(float(e[0])), Fraction(float(e[1]))
    fb = Fraction(float(b))
    lines = []  # a x + c y <= r
    for px_, py_ in P:
        px, py = Fraction(float(px_)), Fraction(float(py_))
        if (px, py) != (ex, ey):
            lines.append((px - ex, py - ey, (px * px + py * py - ex * ex - ey * ey) / 2))
    one, zero = Fraction(1), Fraction(0)
    lines += [(one, zero, ex + fb), (-one, zero, fb - ex), (zero, one, ey + fb)]
    lines += [(zero, -one, fb - ey)]
    pts = set()
    for i, (a1, c1, r1) in enumerate(lines):
        for a2, c2, r2 in lines[i + 1 :]:
            det = a1 * c2 - a2 * c1
            if det != 0:
                x, y = (r1 * c2 - r2 * c1) / det, (a1 * r2 - a2 * r1) / det
                if all(a * x + c * y <= r for a, c, r in lines):
                    pts.add((x, y))
    pts = sorted(pts)

    def cross(o, p, q):
        return (p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0])

    hull = []
    for chain in (pts, pts[::-1]):
        part = []
        for p in chain:
            while len(part) >= 2 and cross(part[-2], part[-1], p) <= 0:
                part.pop()
            part.append(p)
        hull += part[:-1]
    return np.array([[float(x), float(y)] for x, y in hull])


def _to_boundary(points: np.ndarray, poly: np.ndarray) -> float:
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    worst = 0.0
    for p in points:
        t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
        worst = max(worst, float(np.hypot(*(a + t[:, None] * ab - p).T).min()))
    return worst


def test_matches_the_exact_rational_cell():
    rng = np.random.default_rng(7)
    scenes = []
    for n in (5, 10, 20):
        for outside in (False, True):
            e = rng.uniform(-50, 50, 2)
            ang = rng.uniform(0, 0.8 * np.pi if outside else 2 * np.pi, n)
            r = rng.uniform(20, 140, n)
            scenes.append((e, e + np.column_stack([r * np.cos(ang), r * np.sin(ang)]), 150.0))
    for _ in range(12):  # lattices: coincident, collinear, cocircular, on the evader
        P = rng.integers(-3, 4, size=(int(rng.integers(1, 8)), 2)).astype(float)
        scenes.append((rng.integers(-3, 4, size=2).astype(float), P, 4.0))
    for e, P, b in scenes:
        cell = evader_cell(e, P, b)
        ref = _exact_cell(e, P, b)
        scale = max(1.0, b, float(np.abs(P - e).max()))
        err = max(_to_boundary(ref, cell.vertices), _to_boundary(cell.vertices, ref))
        assert err <= 1e-14 * scale
        ref_area = 0.5 * abs(
            float(np.sum(ref[:, 0] * np.roll(ref[:, 1], -1) - np.roll(ref[:, 0], -1) * ref[:, 1]))
        )
        assert cell.area == pytest.approx(ref_area, rel=1e-12)
