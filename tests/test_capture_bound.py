"""The capture-time lower bound: closed forms, brute force, certificates, validation.

Every expected value here is computed independently of :mod:`encircle.capture_bound`: by
direct evaluation of the capture condition of Definition 2 against the pursuers' reachable
sets ``p_i + s U`` (``_clear`` below, a few lines of numpy), by a closed form derived in the
test, or by a branch-and-bound certificate over ``W`` that uses only that direct
evaluation and a Lipschitz constant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from encircle import Scenario
from encircle.capture_bound import (
    CaptureTimeBound,
    capture_time_bound,
    capture_time_bound_at,
    reach_times,
)
from encircle.errors import EncircleError, ValidationError
from encircle.scenario import Limits
from encircle.sets import InputSet

NORMS = ("inf", "2")


# -- independent evaluation of the capture condition --------------------------------------
def _clear(d: np.ndarray, w: np.ndarray, s: float, up: float, rc: float, norm: str) -> np.ndarray:
    """min_i dist_2(s w - d_i, s U) - r_c for each row of w (shape (M,)), directly."""
    d = np.asarray(d, float)
    w = np.atleast_2d(np.asarray(w, float))
    y = s * w[:, None, :] - d[None, :, :]  # e(s) - p_i(0) for an evader at the origin
    if norm == "2":
        dist = np.maximum(np.linalg.norm(y, axis=2) - s * up, 0.0)
    else:  # Euclidean distance to the box [-s u_p, s u_p]^2: clip, then measure
        dist = np.linalg.norm(y - np.clip(y, -s * up, s * up), axis=2)
    return dist.min(axis=1) - rc


def survival(d, w, up, rc, norm, limit=100_000) -> int:
    """First integer s >= 1 at which some pursuer can be within r_c of s w (or limit)."""
    for s in range(1, limit):
        if _clear(d, w, s, up, rc, norm)[0] <= 0:
            return s
    return limit


def certify_covered(d, T, up, ue, rc, norm, max_depth=22, max_cells=400_000) -> bool:
    """Branch and bound: True iff every w in W' is capturable at step T (S_T is empty).

    ``w -> min_i dist_2(T w - d_i, T U) - r_c`` is T-Lipschitz; a square cell of half-side
    ``a`` (circumradius ``a sqrt 2``) is certified when the value at its centre (projected
    onto W', which costs another circumradius) plus ``T`` times the slack is negative.
    Uncertified cells are split in four, up to ``max_depth`` times.
    """
    W = InputSet(ue, norm)
    centres = np.zeros((1, 2))
    a = ue
    for _ in range(max_depth):
        r = a * math.sqrt(2.0)
        proj = W.project(centres)
        gap = np.linalg.norm(centres - proj, axis=1)
        inside = gap <= r  # cells that meet W'
        centres, proj, gap = centres[inside], proj[inside], gap[inside]
        bound = _clear(d, proj, T, up, rc, norm) + T * (r + gap)
        open_ = bound >= 0.0
        if not np.any(open_):
            return True
        a *= 0.5
        c = centres[open_]
        offs = a * np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float)
        centres = (c[:, None, :] + offs[None, :, :]).reshape(-1, 2)
        if centres.shape[0] > max_cells:
            return False
    return False


def check_exact(sc: Scenario, b: CaptureTimeBound, max_cells: int = 400_000) -> None:
    """b.steps is attained (w* survives every step before it) and optimal (S_steps empty)."""
    d = sc.pursuers - sc.evader
    up, rc, norm = sc.pursuer_speed, sc.capture_radius, sc.norm
    ue = min(sc.evader_speed, up)
    w = b.direction
    assert InputSet(ue, norm).contains(w)
    for s in range(1, b.steps):
        assert _clear(d, w, s, up, rc, norm)[0] > 0, f"w* caught at step {s} < {b.steps}"
    if not b.horizon_reached:
        assert _clear(d, w, b.steps, up, rc, norm)[0] <= b.tolerance
        assert certify_covered(d, b.steps, up, ue, rc, norm, max_cells=max_cells), (
            "some w survives longer"
        )
    np.testing.assert_allclose(b.target, sc.evader + b.steps * w)


def random_scenario(rng: np.random.Generator, norm: str, n: int) -> Scenario:
    up = float(rng.uniform(1.0, 2.0))
    return Scenario(
        pursuers=rng.uniform(-25.0, 25.0, (n, 2)),
        evader=rng.uniform(-2.0, 2.0, 2),
        pursuer_speed=up,
        evader_speed=float(rng.uniform(0.2, 0.85)) * up,
        capture_radius=float(rng.uniform(0.5, 4.0)),
        norm=norm,
        max_steps=2000,
    )


# -- brute force ----------------------------------------------------------------------------
@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize("seed", range(6))
def test_exact_against_branch_and_bound(norm, seed):
    rng = np.random.default_rng(100 + seed)
    sc = random_scenario(rng, norm, n=1 + seed % 4)
    b = capture_time_bound(sc)
    # the fixed seeds draw starts that are not yet captured (a seed that did not would be a
    # test that checks nothing: fail rather than skip)
    assert b.steps > 0, "drew a start that is already captured: change the seed"
    check_exact(sc, b)


@pytest.mark.slow
@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize("speeds", [(0.05, 0.95), (0.85, 0.98)])
def test_exact_against_branch_and_bound_campaign(norm, speeds):
    """Many random games (up to 10 pursuers, speed ratios up to 0.98): exact every time."""
    rng = np.random.default_rng(1234 if speeds[1] < 0.97 else 4321)
    for _ in range(40):
        up = float(rng.uniform(1.0, 2.0))
        n = int(rng.integers(1, 11))
        sc = Scenario(
            pursuers=rng.uniform(-30.0, 30.0, (n, 2)),
            evader=rng.uniform(-3.0, 3.0, 2),
            pursuer_speed=up,
            evader_speed=float(rng.uniform(*speeds)) * up,
            capture_radius=float(rng.uniform(0.3, 6.0)),
            norm=norm,
            max_steps=3000,
        )
        b = capture_time_bound(sc)
        if b.steps:
            check_exact(sc, b, max_cells=2_000_000)


@pytest.mark.parametrize("norm", NORMS)
def test_no_grid_velocity_survives_longer_and_w_star_survival_is_direct(norm):
    rng = np.random.default_rng(7)
    sc = random_scenario(rng, norm, n=3)
    b = capture_time_bound(sc)
    d, up, rc = sc.pursuers - sc.evader, sc.pursuer_speed, sc.capture_radius
    ue = sc.evader_speed
    g = np.linspace(-ue, ue, 61)
    W = np.array(np.meshgrid(g, g)).reshape(2, -1).T
    W = W[InputSet(ue, norm).contains(W)]
    alive = np.ones(len(W), bool)
    for s in range(1, b.steps + 1):  # every grid velocity is caught by step b.steps
        alive &= _clear(d, W, s, up, rc, norm) > 0
    assert not alive.any()
    assert survival(d, b.direction, up, rc, norm) == b.steps


@pytest.mark.parametrize("norm", NORMS)
def test_paper_scenario_is_exact(norm):
    sc = Scenario.paper(norm)
    b = capture_time_bound(sc)
    check_exact(sc, b)
    assert not b.horizon_reached and not b.reduced and b.method == "arrangement"
    # the binding pursuers are exactly those within r_c of the target at that step
    d = sc.pursuers - sc.evader
    per = [_clear(d[i : i + 1], b.direction, b.steps, 1.1, 5.0, norm)[0] for i in range(5)]
    assert set(b.binding) == {i for i, c in enumerate(per) if c <= b.tolerance}


# -- closed forms -------------------------------------------------------------------------
@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize("seed", range(8))
def test_one_pursuer_closed_form(norm, seed):
    """One pursuer at distance D: T* = max(1, ceil((D - r_c) / (u_p - u_e))).

    Disk norm: |s w - d| <= D + s |w| <= D + s u_e with equality iff w runs straight away
    at full speed, so capture (|s w - d| <= s u_p + r_c) is first possible at
    (D - r_c) / (u_p - u_e) for that w and no later for any other. Box norm with the
    pursuer on an axis, d = (D, 0): the squared distance to s U is
    max(0, D - s (u_p + w_x))^2 (the y gap is zero), largest for w_x = -u_e.
    """
    rng = np.random.default_rng(seed)
    up = float(rng.uniform(1.05, 2.0))
    ue = float(rng.uniform(0.1, 0.95)) * up
    rc = float(rng.uniform(0.5, 5.0))
    D = float(rng.uniform(rc + 1.0, 60.0))
    angle = float(rng.uniform(0, 2 * math.pi)) if norm == "2" else math.pi * (seed % 4) / 2
    p = D * np.array([math.cos(angle), math.sin(angle)])
    value = (D - rc) / (up - ue)
    # fixed seeds: none draws an integer critical time, where ceil is ill-conditioned
    assert abs(value - round(value)) >= 1e-6, "integer critical time: change the seed"
    sc = Scenario(
        pursuers=[p],
        evader=[0, 0],
        pursuer_speed=up,
        evader_speed=ue,
        capture_radius=rc,
        norm=norm,
        max_steps=100_000,
    )
    b = capture_time_bound(sc)
    assert b.steps == max(1, math.ceil(value))
    assert b.binding == (0,)
    assert b.reach_time == pytest.approx(value, rel=1e-9)
    if norm == "2":  # straight away from the pursuer, at full speed
        np.testing.assert_allclose(b.direction, -ue * p / D, atol=1e-6 * ue)


@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize("seed", range(4))
def test_reach_times_are_the_first_capturable_real_times(norm, seed):
    """a_i(w) against a bisection on the direct capture condition (monotone in s)."""
    rng = np.random.default_rng(50 + seed)
    up, rc = 1.3, 2.0
    d = rng.uniform(-30, 30, (6, 2))
    d = d[np.linalg.norm(d, axis=1) > rc + 0.5]
    w = InputSet(up, norm).project(rng.uniform(-1.5, 1.5, (20, 2)))
    a = reach_times(d, w, up, rc, norm)
    D = np.repeat(d, len(w), axis=0)  # every (pursuer, velocity) pair, row-major like a
    V = np.tile(w, (len(d), 1))

    def clear(s):  # the direct condition of each pair at its own time s
        y = s[:, None] * V - D
        if norm == "2":
            dist = np.maximum(np.linalg.norm(y, axis=1) - s * up, 0.0)
        else:
            box = (s * up)[:, None]
            dist = np.linalg.norm(y - np.clip(y, -box, box), axis=1)
        return dist - rc

    lo, hi = np.zeros(len(D)), np.ones(len(D))
    for _ in range(30):  # bracket: double hi until the pair is capturable (or give up)
        hi = np.where(clear(hi) > 0, 2.0 * hi, hi)
    never = clear(hi) > 0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        ok = clear(mid) > 0
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    a = a.ravel()
    assert np.all(a[never] > 1e8)
    np.testing.assert_allclose(a[~never], hi[~never], rtol=1e-9, atol=1e-9)


def test_reach_times_at_equal_speeds_running_straight_away_is_never_caught():
    # |s w - d| = s u + D >= s u + r_c: the gap never closes, in either norm
    for norm in NORMS:
        a = reach_times([[10.0, 0.0]], [[-1.0, 0.0]], 1.0, 2.0, norm)
        assert a[0, 0] == math.inf


def test_stationary_evader():
    sc = Scenario(
        pursuers=[[30.0, 40.0], [-70.0, 0.0]],
        evader=[0, 0],
        pursuer_speed=2.0,
        evader_speed=0.0,
        capture_radius=5.0,
        norm="2",
    )
    b = capture_time_bound(sc)
    assert b.method == "stationary" and np.array_equal(b.direction, np.zeros(2))
    assert b.steps == math.ceil((50.0 - 5.0) / 2.0)  # the nearest pursuer walks straight in
    sc_box = sc.with_(norm="inf")
    assert capture_time_bound(sc_box).steps == survival(
        sc_box.pursuers, np.zeros(2), 2.0, 5.0, "inf"
    )


# -- cases at the edges of the theorem ----------------------------------------------------
def test_captured_at_start():
    sc = Scenario(pursuers=[[3.0, 0.0], [0.0, 20.0], [1.0, 1.0]], evader=[0, 0])
    b = capture_time_bound(sc)
    assert b.steps == 0 and b.binding == (0, 2) and b.method == "captured-at-start"
    assert b.clearance == pytest.approx(math.sqrt(2.0) - 5.0)
    np.testing.assert_array_equal(b.target, sc.evader)
    assert "captured" in b.summary()


@pytest.mark.parametrize("norm", NORMS)
def test_escape_beyond_the_horizon(norm):
    # equal speeds, all pursuers on one side: running away is never caught
    sc = Scenario(
        pursuers=[[20.0, 0.0], [20.0, 10.0], [25.0, -5.0]],
        evader=[0, 0],
        pursuer_speed=1.0,
        evader_speed=1.0,
        capture_radius=1.0,
        norm=norm,
        max_steps=300,
    )
    b = capture_time_bound(sc)
    assert b.horizon_reached and b.steps == 301 and b.binding == ()
    d = sc.pursuers
    assert all(_clear(d, b.direction, s, 1.0, 1.0, norm)[0] > 0 for s in (1, 100, 300))
    assert "horizon" in b.summary()
    assert capture_time_bound(sc, horizon=40).steps == 41


def test_evader_faster_than_pursuers_is_reduced_to_u_p():
    sc = Scenario(
        pursuers=[[10.0, 0.0], [-10.0, 0.0], [0.0, 10.0], [0.0, -10.0]],
        evader=[0, 0],
        pursuer_speed=1.0,
        evader_speed=1.5,
        capture_radius=1.0,
        norm="2",
        max_steps=500,
    )
    b = capture_time_bound(sc)
    assert b.reduced and b.speed == 1.0
    assert np.linalg.norm(b.direction) <= 1.0 + 1e-12
    for s in range(1, min(b.steps, 200)):
        assert _clear(sc.pursuers, b.direction, s, 1.0, 1.0, "2")[0] > 0


@pytest.mark.parametrize("norm", NORMS)
def test_coincident_pursuers_count_once_but_all_bind(norm):
    # (generic numbers: with integer ones the optimum can touch a capture set exactly)
    sc = Scenario(
        pursuers=[[12.3, 3.1], [12.3, 3.1], [-15.2, 1.3]],
        evader=[0, 0],
        capture_radius=1.37,
        norm=norm,
    )
    b = capture_time_bound(sc)
    check_exact(sc, b)
    assert {0, 1} <= set(b.binding) or 2 in b.binding


def test_collinear_edges_in_the_box_norm():
    # pursuers sharing coordinates: their capture boxes have collinear edges
    sc = Scenario(
        pursuers=[[10.3, 20.7], [-10.3, 20.7], [10.3, -19.1], [-9.2, -19.1]],
        evader=[0, 0],
        capture_radius=2.1,
        norm="inf",
    )
    check_exact(sc, capture_time_bound(sc))


# -- determinism, the state form, validation ------------------------------------------------
@pytest.mark.parametrize("norm", NORMS)
def test_deterministic_bit_for_bit(norm):
    sc = Scenario.paper(norm)
    a, b = capture_time_bound(sc), capture_time_bound(sc)
    assert a.steps == b.steps and a.direction.tobytes() == b.direction.tobytes()
    assert a.clearance == b.clearance and a.reach_time == b.reach_time


@pytest.mark.parametrize("norm", NORMS)
def test_state_form_agrees_and_a_hint_never_changes_the_bound(norm):
    sc = Scenario.paper(norm)
    b = capture_time_bound(sc, horizon=10_000)
    at = capture_time_bound_at(sc.pursuers, sc.evader, sc.limits)
    assert at.steps == b.steps
    for hint in ([0.0, 0.0], [1.0, 1.0], [-0.3, 0.9]):
        assert (
            capture_time_bound_at(
                sc.pursuers, sc.evader, sc.limits, hint=hint, refine_iters=0
            ).steps
            == b.steps
        )
    # shifting the whole picture shifts the target only
    moved = capture_time_bound_at(sc.pursuers + 7.0, sc.evader + 7.0, sc.limits)
    assert moved.steps == b.steps
    np.testing.assert_allclose(moved.target, b.target + 7.0, atol=1e-9)


def test_result_is_read_only():
    b = capture_time_bound(Scenario.paper())
    with pytest.raises(ValueError):
        b.direction[0] = 5.0
    with pytest.raises(AttributeError):
        b.steps = 3  # type: ignore[misc]


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: capture_time_bound("paper"), "scenario"),  # type: ignore[arg-type]
        (lambda: capture_time_bound(Scenario.paper(), horizon=0), "horizon"),
        (lambda: capture_time_bound(Scenario.paper(), horizon=2.5), "horizon"),
        (lambda: capture_time_bound_at([[1.0, 2.0]], [0, 0], "limits"), "limits"),
        (
            lambda: capture_time_bound_at([[1.0, np.nan]], [0, 0], Scenario.paper().limits),
            "pursuers",
        ),
        (lambda: capture_time_bound_at([[1.0, 2.0]], [0, 0, 0], Scenario.paper().limits), "evader"),
        (
            lambda: capture_time_bound_at(
                [[9.0, 2.0]], [0, 0], Scenario.paper().limits, hint=[1.0]
            ),
            "hint",
        ),
        (
            lambda: capture_time_bound_at(
                [[9.0, 2.0]], [0, 0], Limits(InputSet(1.0, "2"), InputSet(0.5, "inf"), 1.0)
            ),
            "norm",
        ),
        (
            lambda: capture_time_bound_at(
                [[9.0, 2.0]], [0, 0], Scenario.paper().limits, refine_iters=-1
            ),
            "refine_iters",
        ),
    ],
)
def test_validation(call, field):
    with pytest.raises(ValidationError, match=field) as info:
        call()
    assert isinstance(info.value, EncircleError) and isinstance(info.value, ValueError)
