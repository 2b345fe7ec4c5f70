"""Geometry of encirclement: hulls, signed margins, angles and gaps, with property tests."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull, Delaunay

from encircle.errors import ValidationError
from encircle.geometry import (
    GEOM_RTOL,
    TWO_PI,
    angles,
    convex_hull,
    geom_tol,
    hull_margin,
    is_captured,
    is_encircled,
    max_angular_gap,
    nearest_distance,
    segment_distance,
    wrap_angle,
)

PROPS = settings(max_examples=200, deadline=None)

SQUARE = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]])

coord = st.floats(-100.0, 100.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord)
point_sets = st.lists(point, min_size=1, max_size=9).map(np.array)


def signed_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def min_turn(poly: np.ndarray) -> float:
    """Smallest sine of the turning angle at a vertex of a polygon (0 for collinear)."""
    a = np.roll(poly, -1, axis=0) - poly
    b = np.roll(poly, -2, axis=0) - np.roll(poly, -1, axis=0)
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return float(np.min(cross / (np.hypot(*a.T) * np.hypot(*b.T))))


# -- hull_margin / is_encircled: hand-computed cases ----------------------------------------
@pytest.mark.parametrize(
    ("evader", "margin"),
    [
        ((2.0, 2.0), 2.0),  # centre
        ((1.0, 2.5), 1.0),  # nearest edge x = 0
        ((3.5, 0.25), 0.25),  # nearest edge y = 0
        ((2.0, 3.9), 0.1),
    ],
)
def test_margin_strictly_inside_square(evader, margin):
    assert hull_margin(SQUARE, evader) == pytest.approx(margin, rel=1e-15)
    assert is_encircled(SQUARE, evader)


@pytest.mark.parametrize("evader", [(2.0, 0.0), (4.0, 1.0), (0.5, 4.0), (0.0, 3.0)])
def test_margin_on_an_edge_is_zero(evader):
    assert hull_margin(SQUARE, evader) == 0.0
    assert is_encircled(SQUARE, evader, tol=0.0)  # the hull is closed


@pytest.mark.parametrize("evader", [tuple(v) for v in SQUARE])
def test_margin_at_a_vertex_is_zero(evader):
    assert hull_margin(SQUARE, evader) == 0.0
    assert is_encircled(SQUARE, evader, tol=0.0)


@pytest.mark.parametrize(
    ("evader", "distance"),
    [
        ((5.0, 2.0), 1.0),  # beside an edge
        ((2.0, -3.0), 3.0),
        ((7.0, 8.0), 5.0),  # beyond the vertex (4, 4): a 3-4-5 triangle
        ((-1.0, -1.0), math.sqrt(2.0)),
    ],
)
def test_margin_outside_is_minus_distance_to_hull(evader, distance):
    assert hull_margin(SQUARE, evader) == pytest.approx(-distance, rel=1e-15)
    assert not is_encircled(SQUARE, evader)


def test_margin_of_a_triangle():
    tri = [[0.0, 0.0], [3.0, 0.0], [0.0, 4.0]]
    # incircle radius of the 3-4-5 triangle is (3 + 4 - 5) / 2 = 1, centred at (1, 1)
    assert hull_margin(tri, [1.0, 1.0]) == pytest.approx(1.0, rel=1e-15)
    # beyond the hypotenuse 4x + 3y = 12 along its normal
    assert hull_margin(tri, [3.0 + 0.8, 0.6]) == pytest.approx(-1.0, rel=1e-14)


def test_margin_ignores_interior_and_repeated_pursuers():
    extra = np.concatenate([SQUARE, SQUARE, [[2.0, 2.0], [1.0, 3.0], [2.0, 0.0]]])
    for e in ([1.0, 2.5], [5.0, 2.0], [2.0, 0.0]):
        assert hull_margin(extra, e) == hull_margin(SQUARE, e)


def test_collinear_pursuers_encircle_only_the_segment():
    seg = [[0.0, 0.0], [1.0, 0.0], [3.0, 0.0]]
    assert np.array_equal(convex_hull(seg), [[0.0, 0.0], [3.0, 0.0]])
    assert hull_margin(seg, [2.0, 0.0]) == 0.0
    assert is_encircled(seg, [2.0, 0.0])
    assert is_encircled(seg, [0.0, 0.0])
    assert hull_margin(seg, [4.0, 0.0]) == -1.0
    assert hull_margin(seg, [1.5, 2.0]) == -2.0
    assert not is_encircled(seg, [1.5, 1e-3])
    diagonal = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [-1.0, -1.0]]
    assert len(convex_hull(diagonal)) == 2
    assert hull_margin(diagonal, [0.0, 1.0]) == pytest.approx(-math.sqrt(0.5), rel=1e-15)
    assert is_encircled(diagonal, [0.5, 0.5])


def test_coincident_pursuers_are_one_point():
    same = [[1.0, 1.0]] * 4
    assert np.array_equal(convex_hull(same), [[1.0, 1.0]])
    assert hull_margin(same, [1.0, 1.0]) == 0.0
    assert is_encircled(same, [1.0, 1.0], tol=0.0)
    assert hull_margin(same, [4.0, 5.0]) == -5.0
    assert not is_encircled(same, [1.0, 1.0 + 1e-6])


def test_a_single_pursuer():
    assert hull_margin([[2.0, 3.0]], [2.0, 3.0]) == 0.0
    assert is_encircled([[2.0, 3.0]], [2.0, 3.0])
    assert hull_margin([[2.0, 3.0]], [5.0, 7.0]) == -5.0
    assert not is_encircled([[2.0, 3.0]], [5.0, 7.0])


def test_is_encircled_tolerance():
    tol = geom_tol(SQUARE, [2.0, -1e-12])
    # size around the evader 4 + 1e-12 (a float), largest coordinate 4: closed form
    assert tol == GEOM_RTOL * (4.0 + 1e-12) + 64.0 * float(np.finfo(float).eps) * 4.0
    assert is_encircled(SQUARE, [2.0, -1e-12])  # rounding-size excursion: still encircled
    assert not is_encircled(SQUARE, [2.0, -1e-12], tol=0.0)
    assert not is_encircled(SQUARE, [2.0, -1e-6])
    assert is_encircled(SQUARE, [2.0, -1e-6], tol=1e-5)


def test_geom_tol_scale():
    ulps = 64.0 * float(np.finfo(float).eps)
    assert geom_tol() == GEOM_RTOL
    assert geom_tol([[0.1, -0.2]]) == GEOM_RTOL + ulps * 0.2
    # size around the evader 300 (|-300 - 0|), largest coordinate 300
    assert geom_tol([[10.0, -300.0]], [5.0, 0.0]) == 300.0 * GEOM_RTOL + ulps * 300.0
    assert geom_tol(np.zeros((0, 2))) == GEOM_RTOL


def test_paper_scenario_is_encircled():
    pursuers = [[10, 90], [-60, 80], [-90, -90], [90, -10], [-90, 30]]
    assert is_encircled(pursuers, [0, 0])
    assert hull_margin(pursuers, [0, 0]) > 40.0


# -- convex_hull --------------------------------------------------------------------------------
def test_convex_hull_square_ccw_without_collinear_points():
    pts = [[4.0, 4.0], [2.0, 0.0], [0.0, 0.0], [0.0, 4.0], [4.0, 0.0], [2.0, 2.0], [0.0, 2.0]]
    hull = convex_hull(pts)
    assert len(hull) == 4
    assert {tuple(v) for v in hull} == {tuple(v) for v in SQUARE}
    assert signed_area(hull) == 16.0


def test_convex_hull_bad_shape_is_a_validation_error():
    # errors.py: every error raised on purpose derives from EncircleError
    for bad in (np.zeros((0, 2)), np.zeros((3, 3)), np.zeros(2)):
        with pytest.raises(ValidationError):
            convex_hull(bad)


@PROPS
@given(pts=point_sets)
def test_convex_hull_is_ccw_strictly_convex_and_contains_all_points(pts):
    hull = convex_hull(pts)
    assert 1 <= len(hull) <= len(pts)
    assert len({tuple(v) for v in hull}) == len(hull)
    assert {tuple(v) for v in hull} <= {tuple(p) for p in pts}
    if len(hull) >= 3:
        nxt, nxt2 = np.roll(hull, -1, axis=0), np.roll(hull, -2, axis=0)
        cross = (nxt[:, 0] - hull[:, 0]) * (nxt2[:, 1] - nxt[:, 1]) - (nxt[:, 1] - hull[:, 1]) * (
            nxt2[:, 0] - nxt[:, 0]
        )
        # counter-clockwise (>= rather than >: for hulls of area ~1e-280 this recomputation
        # can round a tiny positive turn to 0; collinear removal is tested by hand above)
        assert np.all(cross >= 0)
        assert signed_area(hull) >= 0
        for p in pts:
            assert hull_margin(hull, p) >= -geom_tol(pts)


# -- angles, wrap_angle, max_angular_gap ---------------------------------------------------------
def test_angles_by_hand():
    pts = [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [1.0, -1.0], [-1.0, -0.0]]
    expected = [0.0, math.pi / 2, math.pi, 1.5 * math.pi, 1.75 * math.pi, math.pi]
    assert np.allclose(angles(pts), expected, rtol=1e-15, atol=0)
    assert np.allclose(angles([[3.0, 5.0]], origin=[2.0, 4.0]), [math.pi / 4], rtol=1e-15)
    assert angles([[2.0, 4.0]], origin=[2.0, 4.0])[0] == 0.0  # no direction: reported as 0


@PROPS
@given(pts=point_sets, origin=point)
def test_angles_are_in_zero_two_pi(pts, origin):
    a = angles(pts, origin)
    assert a.shape == (len(pts),)
    assert np.all((a >= 0.0) & (a < TWO_PI))


@pytest.mark.parametrize(
    ("raw", "wrapped"),
    [(-math.pi / 2, 1.5 * math.pi), (TWO_PI, 0.0), (5 * math.pi, math.pi), (-1e-18, 0.0)],
)
def test_wrap_angle(raw, wrapped):
    out = float(wrap_angle(raw))
    assert 0.0 <= out < TWO_PI
    assert out == pytest.approx(wrapped, abs=1e-15)


@PROPS
@given(a=st.floats(-1e6, 1e6, allow_nan=False))
def test_wrap_angle_range(a):
    out = float(wrap_angle(a))
    assert 0.0 <= out < TWO_PI
    assert math.isclose(math.cos(out), math.cos(a), abs_tol=1e-9)


@pytest.mark.parametrize(
    ("pts", "gap"),
    [
        ([[1, 0], [0, 1], [-1, 0], [0, -1]], math.pi / 2),
        ([[1, 0], [0, 1], [-1, 0]], math.pi),  # the gap from 180 to 360 degrees
        ([[1, 0], [-1, 0]], math.pi),
        ([[1, 1]], TWO_PI),
        ([[1, 1], [2, 2]], TWO_PI),  # one direction
        ([[1, 0], [math.cos(1.0), math.sin(1.0)], [math.cos(2.0), math.sin(2.0)]], TWO_PI - 2.0),
        ([[1, 0], [math.cos(2.0), math.sin(2.0)], [math.cos(4.5), math.sin(4.5)]], 2.5),
    ],
)
def test_max_angular_gap_by_hand(pts, gap):
    assert max_angular_gap(pts) == pytest.approx(gap, rel=1e-14)


def test_max_angular_gap_about_an_origin():
    assert max_angular_gap(SQUARE, origin=[2.0, 2.0]) == pytest.approx(math.pi / 2)
    assert max_angular_gap(SQUARE, origin=[5.0, 2.0]) > math.pi


# -- properties against independent references -------------------------------------------------
@PROPS
@given(pts=point_sets, e=point)
def test_margin_positive_iff_gap_below_pi(pts, e):
    e = np.array(e)
    assume(nearest_distance(pts, e) > 1e-6)  # the evader is not on a pursuer
    margin = hull_margin(pts, e)
    gap = max_angular_gap(pts, e)
    assume(abs(margin) > 1e-9 * max(1.0, float(np.abs(pts).max())))  # general position
    assume(abs(gap - math.pi) > 1e-9)
    assert (margin > 0) == (gap < math.pi)


@pytest.mark.slow
@PROPS
@given(pts=st.lists(point, min_size=3, max_size=9).map(np.array), e=point)
def test_margin_agrees_with_scipy(pts, e):
    e = np.array(e)
    hull = convex_hull(pts)
    assume(len(hull) >= 3 and signed_area(hull) > 1e-3)  # qhull needs a 2-d hull
    margin = hull_margin(pts, e)
    assume(abs(margin) > 1e-7)
    tri = Delaunay(pts)
    assert (tri.find_simplex(e) >= 0) == (margin > 0)
    qh = ConvexHull(pts)
    # the same polygon: each hull's vertices lie in the other (qhull may merge a vertex with
    # a nearly collinear or coincident neighbour, so vertex sets can differ by rounding)
    tol = geom_tol(pts)
    for v in pts[qh.vertices]:
        assert hull_margin(hull, v) >= -tol
    for v in hull:
        assert hull_margin(pts[qh.vertices], v) >= -tol
    # facet equations n . x + c <= 0 inside, with unit normals n: -(n . e + c) is the
    # signed distance to each facet's line, and its minimum is the margin inside
    dist = -(qh.equations[:, :2] @ e + qh.equations[:, 2])
    if margin > 0:
        assert margin == pytest.approx(float(dist.min()), rel=1e-9, abs=1e-9)
    else:
        assert dist.min() < 0


@PROPS
@given(pts=point_sets, e=point)
def test_margin_is_one_lipschitz_and_matches_is_encircled(pts, e):
    e = np.array(e)
    m = hull_margin(pts, e)
    assert is_encircled(pts, e) == (m >= -geom_tol(pts, e))
    shifted = e + np.array([0.3, -0.4])  # a move of Euclidean length 0.5
    assert abs(hull_margin(pts, shifted) - m) <= 0.5 + 1e-9


# -- distances and capture -----------------------------------------------------------------------
def test_nearest_distance_and_capture():
    pursuers = [[3.0, 4.0], [10.0, 0.0], [-6.0, -8.0]]
    assert nearest_distance(pursuers, [0.0, 0.0]) == 5.0
    assert is_captured(pursuers, [0.0, 0.0], 5.0)  # closed: ||p - e|| <= r_c
    assert not is_captured(pursuers, [0.0, 0.0], 4.999)


def test_segment_distance():
    assert segment_distance([1.0, 1.0], [0.0, 0.0], [2.0, 0.0]) == 1.0
    assert segment_distance([3.0, 0.0], [0.0, 0.0], [2.0, 0.0]) == 1.0
    assert segment_distance([-3.0, 4.0], [0.0, 0.0], [2.0, 0.0]) == 5.0
    assert segment_distance([3.0, 4.0], [0.0, 0.0], [0.0, 0.0]) == 5.0  # degenerate segment


def _exact_cross(o, a, p):
    from fractions import Fraction as F

    ox, oy, ax, ay, px, py = (F(float(v)) for v in (o[0], o[1], a[0], a[1], p[0], p[1]))
    return (ax - ox) * (py - oy) - (ay - oy) * (px - ox)


@pytest.mark.parametrize(
    "points",
    [
        # near a case the fuzz test found (printed to 9 digits): nearly collinear, y far below
        # x; with rounded orientations both chains can keep the middle points
        [
            [-1.14567728e002, -3.87469347e-097],
            [-1.00000000e-009, -2.21991516e-187],
            [-6.03767014e001, -2.04194684e-097],
            [2.50000000e001, 8.45502815e-098],
        ],
        [[0.0, 0.0], [1.0, 1e-300], [2.0, 0.0], [3.0, -1e-300], [1.5, 1e-310]],
        [[1e-9, 1e-9], [1e-9 + 1e-25, 1e-9], [0.1, 0.1 + 1e-17], [0.3, 0.3]],
    ],
)
def test_hull_of_nearly_collinear_points_is_exactly_convex(points):
    """Checked in exact rationals: every turn strictly left, every input point inside."""
    hull = convex_hull(points)
    k = len(hull)
    assert len({tuple(v) for v in hull.tolist()}) == k <= len(points)
    if k >= 3:
        for i in range(k):
            assert _exact_cross(hull[i], hull[(i + 1) % k], hull[(i + 2) % k]) > 0
        for p in points:
            for i in range(k):
                assert _exact_cross(hull[i], hull[(i + 1) % k], p) >= 0
