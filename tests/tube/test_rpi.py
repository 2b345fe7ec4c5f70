"""The RPI error set of the double-integrator tube against independent computations."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from encircle.dynamics.double_integrator import di_matrices
from encircle.errors import EncircleError, ValidationError
from encircle.sets import InputSet
from encircle.tube.rpi import (
    ancillary_gain,
    choose_poles,
    closed_loop,
    disturbance_generators,
    error_set,
    minkowski_support,
    place_poles,
)

NORMS = ("inf", "2")


def unit_rows(rng: np.random.Generator, n: int, dim: int = 4) -> np.ndarray:
    c = rng.normal(size=(n, dim))
    return c / np.linalg.norm(c, axis=1)[:, None]


def polygon_vertices(W: InputSet, sides: int) -> np.ndarray:
    """Vertices of {A w <= b} (InputSet.halfplanes_outer) by intersecting adjacent facets."""
    A, b = W.halfplanes_outer(sides)
    verts = [
        np.linalg.solve(A[[i, (i + 1) % sides]], b[[i, (i + 1) % sides]]) for i in range(sides)
    ]
    return np.array(verts)


def set_vertices(W: InputSet, sides: int = 16) -> np.ndarray:
    """Vertices of the (polygonal stand-in of the) disturbance set, from halfplanes."""
    if W.norm == "inf":
        return W.extreme_points()
    return polygon_vertices(W, sides)


def vertex_support(points: np.ndarray, c: np.ndarray) -> np.ndarray:
    return (c @ points.T).max(axis=1)


def zonotope_points(gens: np.ndarray) -> np.ndarray:
    """All sign combinations sum_i (+-1) gens_i: a superset of the zonotope's vertices."""
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=gens.shape[0])))
    return signs @ gens


def four_d_generators(F) -> np.ndarray:
    """Generators of F in R^4: gamma_i (x) g_j, laid out as (q, v)."""
    rows = []
    for g in F.disturbance_generators:
        for gam in F.scalar_generators:
            rows.append(np.concatenate([gam[0] * g, gam[1] * g]))
    return np.array(rows)


# -- the feedback --------------------------------------------------------------------------
@pytest.mark.parametrize("poles", [(0.5, 0.5), (0.3, 0.9), (0.82, 0.82), (0.95, 0.6)])
def test_pole_placement_gives_the_characteristic_polynomial(poles):
    k = place_poles(poles)
    A1K = closed_loop(k)
    # independent: (A_1 + B_1 k) assembled from the dynamics, and its char. polynomial
    A, B = di_matrices()
    A1, B1 = A[::2, ::2], B[::2, ::1][:, :1]
    np.testing.assert_allclose(A1 + B1 @ k[None, :], A1K, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.poly(A1K), np.poly(poles), rtol=0, atol=1e-14)
    K = ancillary_gain(poles)
    A_K = A + B @ K
    np.testing.assert_allclose(np.poly(A_K), np.poly(list(poles) * 2), rtol=0, atol=1e-13)
    F = error_set(InputSet(1.0, "inf"), poles, terms=3)
    np.testing.assert_allclose(F.A_K, A_K, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(F.G, np.vstack([-np.eye(2), np.zeros((2, 2))]))


@pytest.mark.parametrize("sides", [4, 8, 16, 32])
def test_disturbance_zonogon_is_the_circumscribed_polygon(sides):
    rng = np.random.default_rng(sides)
    W = InputSet(1.3, "2")
    g = disturbance_generators(W, sides)
    c = unit_rows(rng, 500, 2)
    zonogon = np.abs(c @ g.T).sum(axis=1)
    np.testing.assert_allclose(zonogon, vertex_support(polygon_vertices(W, sides), c), rtol=1e-13)
    box = InputSet(0.7, "inf")
    np.testing.assert_allclose(
        np.abs(c @ disturbance_generators(box).T).sum(axis=1), box.support(c), rtol=1e-15
    )


# -- support functions vs vertex enumeration ------------------------------------------------
@pytest.mark.parametrize("terms", [1, 2, 3, 5])
def test_minkowski_support_matches_vertex_enumeration(terms):
    rng = np.random.default_rng(terms)
    W = InputSet(1.0, "inf")
    F = error_set(W, (0.6, 0.75), terms=terms)
    pieces = [
        (np.linalg.matrix_power(F.A_K, i) @ F.G @ W.extreme_points().T).T for i in range(terms)
    ]
    points = np.zeros((1, 4))
    for piece in pieces:  # every combination of one vertex per term
        points = (points[:, None, :] + piece[None, :, :]).reshape(-1, 4)
    assert points.shape[0] == 4**terms
    c = unit_rows(rng, 300)
    got = minkowski_support(F.A_K, F.G, W.support, terms, c)
    np.testing.assert_allclose(got, vertex_support(points, c), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(("norm", "sides"), [("inf", 16), ("2", 4)])
def test_error_set_support_matches_vertex_enumeration(norm, sides):
    """h_F against the brute-force max over all sign combinations of F's R^4 generators."""
    rng = np.random.default_rng(7)
    F = error_set(InputSet(1.0, norm), (0.7, 0.8), terms=2, disk_sides=sides)
    gens = four_d_generators(F)
    assert gens.shape[0] == 12
    c = unit_rows(rng, 400)
    np.testing.assert_allclose(F.support(c), vertex_support(zonotope_points(gens), c), rtol=1e-12)
    # the tail part alone, the same way
    tail = np.array(
        [
            np.concatenate([t[0] * g, t[1] * g])
            for g in F.disturbance_generators
            for t in F.tail_generators
        ]
    )
    np.testing.assert_allclose(
        F.tail_support(c), vertex_support(zonotope_points(tail), c), rtol=1e-12
    )


@pytest.mark.parametrize("norm", NORMS)
def test_support_is_the_s_term_sum_plus_the_tail(norm):
    """h_F = sum_{i<s} h_W~(G'A_K^i'c) + h_tail, with h_W~ from the polygon's vertices."""
    rng = np.random.default_rng(3)
    W = InputSet(1.0, norm)
    F = error_set(W, choose_poles(W, 0.3))
    verts = set_vertices(W)
    c = unit_rows(rng, 300)
    head = minkowski_support(F.A_K, F.G, lambda d: vertex_support(verts, d), F.terms, c)
    np.testing.assert_allclose(F.support(c) - F.tail_support(c), head, rtol=1e-11)


# -- invariance ----------------------------------------------------------------------------
def dense_directions(F, rng: np.random.Generator) -> np.ndarray:
    """Random directions plus F_1's facet normals lifted along every axis and generator."""
    dirs = [unit_rows(rng, 3000)]
    axes = [np.array([1.0, 0.0]), np.array([0.0, 1.0])]
    axes += [g / np.linalg.norm(g) for g in F.disturbance_generators]
    for n in F.normals:
        for e in axes:
            dirs.append(np.concatenate([n[0] * e, n[1] * e])[None, :])
    return np.vstack(dirs)


@pytest.mark.parametrize("norm", NORMS)
def test_error_set_is_robust_positively_invariant(norm):
    """h_F(A_K' c) + h_W(G' c) <= h_F(c): A_K F (+) G W is inside F (true W and W~)."""
    rng = np.random.default_rng(11)
    W = InputSet(1.0, norm)
    F = error_set(W, choose_poles(W, 0.3))
    c = dense_directions(F, rng)
    hF = F.support(c)
    image = F.support(c @ F.A_K)
    for hW in (W.support(c @ F.G), vertex_support(set_vertices(W), c @ F.G)):
        assert np.all(image + hW <= hF * (1.0 + 1e-12))
    # the planar set is strictly invariant on its own facets (what the QP relies on)
    assert F.invariance_slack > 1e-7
    n = F.normals
    lhs = F.scalar_support(n @ F.A1K) + np.abs(n @ np.array([-1.0, 0.0]))
    assert np.all(F.scalar_support(n) - lhs >= F.invariance_slack * (1 - 1e-9))


@pytest.mark.parametrize("norm", NORMS)
def test_monte_carlo_errors_stay_in_the_set(norm):
    """s(t+1) = A_K s + G w under vertex and adversarial disturbances stays in F."""
    rng = np.random.default_rng(5 if norm == "inf" else 6)
    u_e = 1.0
    W = InputSet(u_e, norm)
    F = error_set(W, choose_poles(W, 0.3))
    c = unit_rows(rng, 400)
    hF = F.support(c)
    phase, steps = 60, 4000
    # G' (A_K')^k for the adversary's look-ahead
    look = [F.G.T @ np.linalg.matrix_power(F.A_K, k).T for k in range(phase)]
    states = np.empty((steps, 4))
    s = np.zeros(4)
    reached = []
    for t in range(steps):
        if (t // phase) % 2 == 0:  # random extreme points
            if norm == "inf":
                w = u_e * rng.choice((-1.0, 1.0), size=2)
            else:
                th = rng.uniform(0.0, 2.0 * math.pi)
                w = u_e * np.array([math.cos(th), math.sin(th)])
        else:  # adversarial: steer target . s to its maximum at the end of the phase
            if t % phase == 0:
                target = c[rng.integers(c.shape[0])]
            left = phase - 1 - t % phase
            d = look[left] @ target
            w = u_e * (np.sign(d) if norm == "inf" else d / np.linalg.norm(d))
        s = F.A_K @ s + F.G @ w
        states[t] = s
        if (t // phase) % 2 == 1 and t % phase == phase - 1:
            reached.append(float(target @ s) / float(F.support(target)))
    assert np.all(states @ c.T <= hF * (1.0 + 1e-9))
    if norm == "inf":
        assert np.all(F.contains(states))
    # the adversary gets close to the support: the check above is not vacuous
    assert min(reached) > 0.95


@pytest.mark.parametrize("norm", NORMS)
def test_contains_agrees_with_support_functions(norm):
    rng = np.random.default_rng(21)
    F = error_set(InputSet(1.0, norm), (0.8, 0.8), terms=8, disk_sides=8)
    c = unit_rows(rng, 2000)
    hF = F.support(c)
    for _ in range(4):
        d = unit_rows(rng, 1)[0]
        h = float(F.support(d))
        # the support point of direction d, from the generators (an extreme point of F)
        gens = four_d_generators(F)
        p = np.sign(gens @ d) @ gens
        assert float(d @ p) == pytest.approx(h, rel=1e-12)
        assert F.contains(0.999 * p)
        assert not F.contains(1.001 * p)
        assert np.all(c @ (0.999 * p) <= hF)


# -- the approximation certificate -----------------------------------------------------------
@pytest.mark.parametrize("norm", NORMS)
def test_certified_error_against_a_much_finer_sum(norm):
    rng = np.random.default_rng(2)
    W = InputSet(1.0, norm)
    F = error_set(W, choose_poles(W, 0.3))
    assert F.hausdorff_bound <= 1e-4 * W.radius
    c = unit_rows(rng, 300)
    verts = set_vertices(W)
    # 800 terms: the rest of the series is below 800 * 0.82**800 ~ 1e-66
    fine = minkowski_support(F.A_K, F.G, lambda d: vertex_support(verts, d), 800, c)
    gap = F.support(c) - fine
    assert np.all(gap >= -1e-12)  # F contains the mRPI set of W~
    assert np.all(gap <= F.tail_support(c) + 1e-12)
    assert np.all(gap <= F.hausdorff_bound + 1e-12)
    if norm == "2":  # against the true disk: W~ is within 1/cos(pi/16) of it
        true = minkowski_support(F.A_K, F.G, W.support, 800, c)
        assert np.all(F.support(c) >= true)
        assert np.all(F.support(c) <= true / math.cos(math.pi / 16) + F.tail_support(c) + 1e-12)


def test_extents_have_their_closed_forms():
    """Box, double pole l: velocity extent u_e (the impulse response is one-signed and
    sums to 1) and position extent u_e (3 + l) / (2 (1 - l)) (= |e_q' (I - A_1K)^-1 g_1|)."""
    for lam in (0.5, 0.7, 0.816, 0.9):
        F = error_set(InputSet(2.0, "inf"), (lam, lam))
        assert 2.0 <= F.velocity_extent <= 2.0 + F.hausdorff_bound
        pos = 2.0 * (3.0 + lam) / (2.0 * (1.0 - lam))
        assert pos * (1 - 1e-12) <= F.position_extent <= pos + F.hausdorff_bound


# -- tightened sets --------------------------------------------------------------------------
@pytest.mark.parametrize(("norm", "sides"), [("inf", 16), ("2", 4)])
def test_tightened_sets_match_brute_force(norm, sides):
    F = error_set(InputSet(1.0, norm), (0.7, 0.75), terms=3, disk_sides=sides)
    pts = zonotope_points(four_d_generators(F))
    ang = np.deg2rad([10.0, 100.0])
    A_sec = np.array([[math.sin(ang[0]), -math.cos(ang[0])], [-math.sin(ang[1]), math.cos(ang[1])]])
    b = F.sector_bounds(A_sec, eps=1e-7)
    np.testing.assert_allclose(b, -(pts[:, 0:2] @ A_sec.T).max(axis=0) - 1e-7, rtol=1e-12)
    W = F.W
    v_ext = float(W.norm_of(pts[:, 2:4]).max())
    a_ext = float(W.norm_of(pts @ F.K.T).max())
    assert F.velocity_room(1.2, 1e-7) == pytest.approx(1.2 - v_ext - 1e-7, rel=1e-12)
    assert F.input_room(0.3, 1e-7) == pytest.approx(0.3 - a_ext - 1e-7, rel=1e-12)


# -- choice of the poles and validation --------------------------------------------------------
@pytest.mark.parametrize("norm", NORMS)
def test_choose_poles_uses_the_budget(norm):
    W = InputSet(1.0, norm)
    lam, lam2 = choose_poles(W, 0.3, share=0.5)
    assert lam == lam2
    assert error_set(W, (lam, lam)).feedback_accel <= 0.15
    faster = lam - 1e-4
    assert error_set(W, (faster, faster)).feedback_accel > 0.15


def test_too_small_acceleration_says_what_works():
    W = InputSet(1.0, "inf")
    with pytest.raises(ValidationError, match=r"accel_limit must be >= ([0-9.e-]+)") as info:
        choose_poles(W, 0.01)
    assert "\n" not in str(info.value)
    need = float(str(info.value).split(">= ")[1].split(" ")[0])
    lam = choose_poles(W, need * 1.001)
    assert lam[0] == pytest.approx(0.95, abs=1e-3)


@pytest.mark.parametrize(
    ("poles", "match"),
    [
        ((1.2, 0.5), "poles must lie in"),
        ((0.0, 0.5), "poles must lie in"),
        ("ab", "poles must"),
        ((0.5,), "two real numbers"),
        ((np.nan, 0.5), "two real numbers"),
    ],
)
def test_bad_poles(poles, match):
    with pytest.raises(ValidationError, match=match):
        error_set(InputSet(1.0, "inf"), poles)


def test_bad_arguments():
    W = InputSet(1.0, "2")
    with pytest.raises(ValidationError, match="disk_sides"):
        error_set(W, (0.5, 0.5), disk_sides=7)
    with pytest.raises(ValidationError, match="rpi tol"):
        error_set(W, (0.5, 0.5), tol=0.0)
    with pytest.raises(ValidationError, match="evader_speed must be > 0"):
        error_set(InputSet(0.0, "inf"), (0.5, 0.5))
    with pytest.raises(ValidationError, match="feedback_share"):
        choose_poles(W, 0.3, share=1.5)
    with pytest.raises(EncircleError):
        error_set(W, (0.5, 0.5)).support(np.zeros(3))


def test_same_arguments_same_bits():
    a = error_set(InputSet(1.0, "2"), (0.8, 0.8))
    b = _fresh(InputSet(1.0, "2"), (0.8, 0.8))
    np.testing.assert_array_equal(a.scalar_generators, b.scalar_generators)
    np.testing.assert_array_equal(a.offsets, b.offsets)


def _fresh(W, poles):
    from encircle.tube import rpi

    return rpi._build(W, poles, None, rpi.RPI_TOL, 16)


# -- certificates along a trajectory -------------------------------------------------------------
@pytest.mark.parametrize("norm", NORMS)
def test_propagated_certificates_follow_extreme_disturbances(norm):
    """y_j' = A_1K y_j + xi_j g_1 certifies A_K s + G w at every step of an extreme run.

    Independent checks: the certificate reconstructs the error computed by the 4-D
    recursion s(t+1) = A_K s + G w, every facet of F_1 holds, and the support functions of
    F bound the error in 200 directions.
    """
    rng = np.random.default_rng(31)
    W = InputSet(1.0, norm)
    F = error_set(W, choose_poles(W, 0.3))
    c = unit_rows(rng, 200)
    hF = F.support(c)
    m = F.disturbance_generators.shape[0]
    s = np.zeros(4)
    y = np.zeros((m, 2))
    for t in range(150):
        if norm == "inf":
            w = rng.choice((-1.0, 1.0), size=2)
        else:
            th = rng.uniform(0.0, 2.0 * math.pi) if t % 30 < 15 else 0.3 * (t // 30)
            w = np.array([math.cos(th), math.sin(th)])
        xi = F.disturbance_coordinates(w)
        assert xi is not None and np.all(np.abs(xi) <= 1.0 + 1e-12)
        np.testing.assert_allclose(F.disturbance_generators.T @ xi, w, atol=1e-10)
        y = F.propagate_certificate(y, w)
        s = F.A_K @ s + F.G @ w
        assert F.certificate_violation(s, y) <= 1e-9
        assert np.all(c @ s <= hF * (1 + 1e-12))


@pytest.mark.parametrize("norm", NORMS)
def test_certificates_agree_with_the_linear_program(norm):
    """A state outside F has no verifying certificate, and the linear program agrees."""
    F = error_set(InputSet(1.0, norm), (0.8, 0.8), terms=8, disk_sides=8)
    # a propagated certificate of a state outside F cannot verify
    y = np.zeros((F.disturbance_generators.shape[0], 2))
    y[0] = 2.0 * F.offsets.max() * F.normals[0]
    s = F.lift_matrix @ y.reshape(-1)
    assert F.certificate_violation(s, y) > 1e-9 and not F.contains(s)
    with pytest.raises(ValidationError):
        F.propagate_certificate(np.zeros((1, 2)), np.zeros(2))
    with pytest.raises(ValidationError):
        F.disturbance_coordinates([np.nan, 0.0])
    # outside the zonogon W~: no coordinates
    assert F.disturbance_coordinates([5.0, 5.0]) is None
