"""The fast paths of :mod:`encircle.capture_bound` give the original values, bit for bit.

Each fast path (issue 14) is compared with the original computation written out here (the
masked closed forms of :func:`~encircle.capture_bound.reach_times`, the grid cover test,
the candidate-by-candidate disk search) on random and degenerate inputs, and the level
answers are also checked against a direct evaluation of the capture condition.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from encircle.capture_bound import (
    _BoxOffsets,
    _crosses_cover,
    _Level,
    _phi_box,
    _project,
    _tolerance,
    capture_time_bound_at,
    reach_times,
)
from encircle.errors import ValidationError
from encircle.scenario import Limits, Scenario
from encircle.sets import InputSet

NORMS = ("inf", "2")


def _reach_times_original(d, w, up, rc, norm):
    """The closed forms with every division masked (the code before the fast paths)."""
    d = np.asarray(d, dtype=float)
    w = np.asarray(w, dtype=float)
    if norm == "2":
        A = np.maximum(up * up - (w[:, 0] * w[:, 0] + w[:, 1] * w[:, 1]), 0.0)[None, :]
        B = up * rc + d[:, 0:1] * w[None, :, 0] + d[:, 1:2] * w[None, :, 1]
        C = (d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] - rc * rc)[:, None]
        den = B + np.sqrt(np.maximum(B * B + A * C, 0.0))
        pos = den > 0.0
        return np.where(pos, C / np.where(pos, den, 1.0), np.inf)
    al = np.abs(d).T[:, :, None]
    v = np.maximum(up + np.sign(d).T[:, :, None] * w.T[:, None, :], 0.0)
    pos = v > 0.0
    vm = np.where(pos, v, 1.0)
    r1 = np.where(pos, (al - rc) / vm, np.where(al > rc, np.inf, -np.inf))
    z = np.where(pos, al / vm, np.where(al > 0.0, np.inf, 0.0))
    V = v[0] * v[0] + v[1] * v[1]
    P = al[0] * v[0] + al[1] * v[1]
    Q = al[0] * al[0] + al[1] * al[1] - rc * rc
    den = P + np.sqrt(np.maximum(P * P - V * Q, 0.0))
    ok = den > 0.0
    r2 = np.where(ok, Q / np.where(ok, den, 1.0), np.inf)
    out = np.maximum(np.maximum(r1[0], r1[1]), np.minimum(r2, np.minimum(z[0], z[1])))
    return np.maximum(out, 0.0)


def _crosses_cover_original(d, R, h, rc):
    """The cover test on the grid of the cross edges, one list per coordinate."""
    ext = h + rc
    cx, cy = d[:, 0], d[:, 1]
    x0 = np.maximum(np.concatenate([cx - ext, cx - h]), -R)
    x1 = np.minimum(np.concatenate([cx + ext, cx + h]), R)
    y0 = np.maximum(np.concatenate([cy - h, cy - ext]), -R)
    y1 = np.minimum(np.concatenate([cy + h, cy + ext]), R)
    keep = (x0 < x1) & (y0 < y1)
    if not np.any(keep):
        return False
    x0, x1, y0, y1 = x0[keep], x1[keep], y0[keep], y1[keep]
    xs = np.sort(np.concatenate([[-R, R], x0, x1]))
    ys = np.sort(np.concatenate([[-R, R], y0, y1]))
    mx = 0.5 * (xs[:-1] + xs[1:])[xs[1:] > xs[:-1]]
    my = 0.5 * (ys[:-1] + ys[1:])[ys[1:] > ys[:-1]]
    for x in mx:  # cell by cell, in plain Python
        for y in my:
            if not any(
                a <= x <= b and c <= y <= e for a, b, c, e in zip(x0, x1, y0, y1, strict=True)
            ):
                return False
    return True


def _velocities(rng, ue, norm, m):
    """Random velocities of W', with its boundary and corners (``v = 0`` at ``ue = up``)."""
    u = rng.uniform(-1.0, 1.0, size=(m, 2))
    edge = np.array([[1.0, 1.0], [-1.0, 1.0], [1.0, -1.0], [-1.0, -1.0], [1.0, 0.0], [0.0, 0.0]])
    u = np.vstack([u, edge])
    if norm == "2":
        n = np.hypot(u[:, 0], u[:, 1])
        u = np.where((n > 1.0)[:, None], u / np.where(n > 1.0, n, 1.0)[:, None], u)
        u[-6:-2] *= math.sqrt(0.5)
    return ue * u


@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize("seed", range(6))
def test_reach_times_fast_path_is_the_masked_formula(norm, seed):
    rng = np.random.default_rng(seed)
    up, rc = rng.uniform(0.5, 2.0), rng.uniform(0.1, 3.0)
    ue = up if seed % 2 else rng.uniform(0.1, 1.0) * up  # equal speeds: zero closing speeds
    d = rng.uniform(-30.0, 30.0, size=(7, 2))
    d = np.vstack([d, [[25.0, 0.0], [0.0, -12.0]]])  # on an axis: sign(d_k) = 0
    d = d[np.hypot(d[:, 0], d[:, 1]) > rc]
    w = _velocities(rng, ue, norm, 60)
    got = reach_times(d, w, up, rc, norm)
    want = _reach_times_original(d, w, up, rc, norm)
    assert got.shape == want.shape
    assert np.array_equal(got, want)  # bit for bit, infinities included
    assert got.tobytes() == want.tobytes()


@pytest.mark.parametrize("seed", range(30))
def test_phi_box_is_the_min_of_the_written_out_reach_times(seed):
    rng = np.random.default_rng(100 + seed)
    up, rc = rng.uniform(0.5, 1.5), rng.uniform(0.2, 4.0)
    # u'_e well below, just below (closing speeds ~1e-12 u_p) and equal to u_p
    ue = (rng.uniform(0.1, 0.99) * up, up * (1.0 - 1e-12), up)[seed % 3]
    d = rng.uniform(-30.0, 30.0, size=(int(rng.integers(1, 7)), 2))
    d = np.vstack([d, [[25.0, 0.0], [-0.0, -12.0]]])  # on an axis: sign(d_k) = 0
    d = d[np.hypot(d[:, 0], d[:, 1]) > rc]
    w = _velocities(rng, ue, "inf", 60)
    w[:4] = [[ue, ue], [-ue, ue], [ue, -0.0], [0.0, -ue]]  # corners and edges of W'
    dl = [(float(x), float(y)) for x, y in d]
    pre = _BoxOffsets(None if seed % 2 else d, dl, rc)  # (None: built on first use)
    want = _reach_times_original(d, w, up, rc, "inf").min(axis=0)
    for positive in (False, True) if ue < up else (False,):
        got = _phi_box(pre, w, up, rc, positive)
        assert got.shape == want.shape
        assert got.tobytes() == want.tobytes()  # bit for bit, infinities included


def test_reach_times_zero_denominator_is_infinite():
    # equal speeds, running straight away along an axis: closing speed 0 on one gap
    for norm in NORMS:
        a = reach_times([[10.0, 0.0]], [[-1.0, 0.0]], 1.0, 2.0, norm)
        want = _reach_times_original([[10.0, 0.0]], [[-1.0, 0.0]], 1.0, 2.0, norm)
        assert np.array_equal(a, want) and np.isinf(a).all()


@pytest.mark.parametrize("seed", range(40))
def test_crosses_cover_is_the_cell_by_cell_test(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 7))
    t = int(rng.integers(1, 40))
    up, rc = rng.uniform(0.5, 1.5), rng.uniform(0.2, 4.0)
    ue = rng.uniform(0.1, 1.0) * up
    d = rng.uniform(-1.5, 1.5, size=(n, 2)) * t * up
    if seed % 5 == 0:  # snapped to a grid: coinciding edges and zero-width cells
        d = np.round(d)
    R, h = t * ue, t * up
    assert _crosses_cover(d, R, h, rc) == _crosses_cover_original(d, R, h, rc)


@pytest.mark.parametrize("seed", range(60))
def test_rounded_cover_is_sufficient_and_agrees_with_the_search(seed):
    """Covered with the rounded corners: a superset of the crosses, and no survivor."""
    rng = np.random.default_rng(500 + seed)
    n = int(rng.integers(2, 7))
    t = int(rng.integers(1, 30))
    up, rc = rng.uniform(0.5, 1.5), rng.uniform(0.5, 6.0)
    ue = rng.uniform(0.3, 0.95) * up
    d = rng.uniform(-1.2, 1.2, size=(n, 2)) * (t * up + rc)
    d = d[np.hypot(d[:, 0], d[:, 1]) > rc]
    if len(d) == 0:
        return
    pts = [(float(x), float(y)) for x, y in d]
    R, h = t * ue, t * up
    crosses = _crosses_cover(pts, R, h, rc)
    rounded = _crosses_cover(pts, R, h, rc, True)
    assert rounded or not crosses
    if rounded:  # the full search (without the shortcut) finds no survivor either
        dmax = float(np.hypot(d[:, 0], d[:, 1]).max())
        level = _Level(pts, t, up, ue, rc, "inf", _tolerance(dmax, rc, t, up))
        assert level.search() is None


def test_rounded_cover_agrees_with_the_search_near_the_bound():
    """Around the bound of random states (where the crosses often miss): same answers."""
    rng = np.random.default_rng(41)
    gained = 0
    for _ in range(40):
        n = int(rng.integers(3, 7))
        up, ue, rc = 1.1, rng.uniform(0.5, 1.0), rng.uniform(1.0, 6.0)
        lim = Limits(InputSet(up, "inf"), InputSet(ue, "inf"), rc)
        d = rng.uniform(-60.0, 60.0, size=(n, 2))
        steps = capture_time_bound_at(d, np.zeros(2), lim).steps
        pts = [(float(x), float(y)) for x, y in d]
        dmax = float(np.hypot(d[:, 0], d[:, 1]).max())
        for t in range(max(1, steps - 1), steps + 2):
            R, h = t * ue, t * up
            rounded = _crosses_cover(pts, R, h, rc, True)
            if rounded:
                level = _Level(pts, t, up, ue, rc, "inf", _tolerance(dmax, rc, t, up))
                assert level.search() is None
                gained += not _crosses_cover(pts, R, h, rc)
            else:
                assert not _crosses_cover(pts, R, h, rc)
    assert gained >= 3  # the rounded corners decide some levels the crosses leave open


def test_rounded_cover_sees_the_rounded_corners():
    # the corners of [-5, 5]^2 lie off the crosses of the core [-4, 4]^2, in its rounded
    # corners when r_c = 3 (at distance sqrt(2) from the core), not when r_c = 1.2
    pts = [(0.0, 0.0)]
    assert not _crosses_cover(pts, 5.0, 4.0, 3.0)
    assert _crosses_cover(pts, 5.0, 4.0, 3.0, True)
    assert not _crosses_cover(pts, 5.0, 4.0, 1.2, True)


def test_crosses_cover_both_answers_occur():
    d = np.array([[10.0, 0.0], [-10.0, 0.0], [0.0, 10.0], [0.0, -10.0]])
    assert _crosses_cover(d, 5.0, 10.0, 1.0) and _crosses_cover_original(d, 5.0, 10.0, 1.0)
    assert not _crosses_cover(d, 5.0, 2.0, 1.0) and not _crosses_cover_original(d, 5.0, 2.0, 1.0)


def test_project_box_is_clip():
    rng = np.random.default_rng(3)
    u = rng.uniform(-3.0, 3.0, size=(200, 2))
    u[:4] = [[1.5, -1.5], [-1.5, 1.5], [0.0, -0.0], [-0.0, 2.0]]
    for r in (1.5, 0.25):
        got = _project(u, r, "inf")
        assert got.tobytes() == np.clip(u, -r, r).tobytes()


def _disk_level(rng, t):
    n = int(rng.integers(2, 7))
    up, rc = 1.0, rng.uniform(0.5, 3.0)
    ue = rng.uniform(0.3, 0.95)
    ang = np.sort(rng.uniform(0.0, 2.0 * np.pi, n))
    rad = rng.uniform(0.8, 1.6, n) * t * up + rc
    d = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])
    dmax = float(np.hypot(d[:, 0], d[:, 1]).max())
    pts = [(float(x), float(y)) for x, y in d]
    return pts, _Level(pts, t, up, ue, rc, "2", _tolerance(dmax, rc, t, up)), (up, ue, rc)


@pytest.mark.parametrize("seed", range(30))
def test_fused_disk_search_is_the_candidate_by_candidate_search(seed):
    rng = np.random.default_rng(seed)
    t = int(rng.integers(1, 30))
    pts, level, (up, ue, rc) = _disk_level(rng, t)
    fused = level._disk_search()
    reference = None
    for cand in level._disk_crossings():  # the original loop of the search
        reference = level.candidate(*cand)
        if reference is not None:
            break
    assert fused == reference
    if fused is not None:  # a survivor: direct check of the capture condition at step t
        wx, wy = fused
        assert math.hypot(wx, wy) <= ue * (1 + 1e-12)
        for cx, cy in pts:
            assert max(math.hypot(t * wx - cx, t * wy - cy) - t * up, 0.0) - rc > 0.0


def test_fused_disk_search_finds_both_answers():
    seen = set()
    for seed in range(60):
        rng = np.random.default_rng(seed)
        t = int(rng.integers(1, 30))
        _, level, _ = _disk_level(rng, t)
        seen.add(level._disk_search() is None)
    assert seen == {True, False}


# -- the validator is skipped only for arrays it would return unchanged --------------------
def _key(b):
    return (
        b.steps,
        b.direction.tobytes(),
        b.target.tobytes(),
        b.binding,
        b.clearance,
        b.reach_time,
        b.tolerance,
        b.tests,
        b.method,
    )


@pytest.mark.parametrize("norm", NORMS)
def test_clean_arrays_give_the_result_of_validated_lists(norm):
    lim = Limits(InputSet(1.1, norm), InputSet(1.0, norm), 5.0)
    rng = np.random.default_rng(7)
    for _ in range(5):
        P = rng.uniform(-60.0, 60.0, size=(5, 2))
        e = rng.uniform(-5.0, 5.0, size=2)
        hint = rng.uniform(-0.7, 0.7, size=2)
        fast = capture_time_bound_at(P, e, lim, hint=hint)
        slow = capture_time_bound_at(P.tolist(), e.tolist(), lim, hint=hint.tolist())
        assert _key(fast) == _key(slow)
        swapped = capture_time_bound_at(P.astype(">f8"), e.astype(">f8"), lim, hint=hint)
        assert _key(swapped) == _key(slow)


@pytest.mark.parametrize(
    ("pursuers", "evader", "field"),
    [
        (np.array([[1.0, np.nan]]), np.zeros(2), "pursuers"),
        (np.array([[1.0, np.inf]]), np.zeros(2), "pursuers"),
        (np.zeros((0, 2)), np.zeros(2), "pursuers"),
        (np.zeros((3, 3)), np.zeros(2), "pursuers"),
        (np.zeros(2), np.zeros(2), "pursuers"),
        (np.array([[9.0, 2.0]]), np.array([np.nan, 0.0]), "evader"),
        (np.array([[9.0, 2.0]]), np.zeros((1, 2)), "evader"),
        (np.array([[9.0, 2.0]]), np.zeros(3), "evader"),
        (np.array([["a", "b"]]), np.zeros(2), "pursuers"),
    ],
)
def test_unclean_arrays_still_reach_the_validator(pursuers, evader, field):
    with pytest.raises(ValidationError, match=field):
        capture_time_bound_at(pursuers, evader, Scenario.paper().limits)


def test_unclean_hint_still_reaches_the_validator():
    for hint in (np.array([np.nan, 0.0]), np.zeros(3), np.zeros((1, 2))):
        with pytest.raises(ValidationError, match="hint"):
            capture_time_bound_at([[9.0, 2.0]], [0.0, 0.0], Scenario.paper().limits, hint=hint)
