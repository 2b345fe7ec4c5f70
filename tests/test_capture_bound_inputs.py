"""Argument checks of :func:`encircle.capture_bound.reach_times` (public, in ``__all__``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from encircle.capture_bound import MAX_MAGNITUDE, _reach_times, reach_times
from encircle.errors import ValidationError
from encircle.scenario import Limits
from encircle.sets import InputSet

NORMS = ("inf", "2")
D = [[10.0, 0.0], [-3.0, 7.0]]
W = [[0.0, 0.0], [0.5, -0.25]]


@pytest.mark.parametrize(
    ("args", "field", "value"),
    [
        (([[math.nan, 0.0]], W, 1.0, 2.0, "2"), "offsets must be finite", "nan"),
        (([[10.0, math.inf]], W, 1.0, 2.0, "inf"), "offsets must be finite", "inf"),
        (([[10.0, 0.0, 1.0]], W, 1.0, 2.0, "2"), "offsets must have shape", "(1, 3)"),
        (([10.0, 0.0], W, 1.0, 2.0, "2"), "offsets must have shape", "(2,)"),
        ((np.zeros((0, 2)), W, 1.0, 2.0, "2"), "offsets needs at least 1", "0"),
        (("abc", W, 1.0, 2.0, "2"), "offsets must be", "'abc'"),
        ((D, 0.5, 1.0, 2.0, "2"), "velocities must have shape", "()"),
        ((D, [[0.0, math.nan]], 1.0, 2.0, "inf"), "velocities must be finite", "nan"),
        ((D, [[0.0, 0.0, 0.0]], 1.0, 2.0, "inf"), "velocities must have shape", "(1, 3)"),
        ((D, W, 1.0, 2.0, "1"), "norm must be one of", "'1'"),
        ((D, W, 1.0, 2.0, 2), "norm must be one of", "2"),
        ((D, W, 1.0, 2.0, ["2"]), "norm must be one of", "['2']"),
        ((D, W, math.nan, 2.0, "2"), "pursuer_speed must be finite", "nan"),
        ((D, W, 0.0, 2.0, "2"), "pursuer_speed must be > 0", "0.0"),
        ((D, W, -1.0, 2.0, "2"), "pursuer_speed must be > 0", "-1.0"),
        ((D, W, True, 2.0, "2"), "pursuer_speed must be a number", "True"),
        ((D, W, "1", 2.0, "2"), "pursuer_speed must be a number", "'1'"),
        ((D, W, 1e200, 2.0, "2"), "pursuer_speed must be at most", "1e+200"),
        ((D, W, 1.0, -1.0, "2"), "capture_radius must be >= 0", "-1.0"),
        ((D, W, 1.0, math.inf, "inf"), "capture_radius must be finite", "inf"),
        ((D, W, 1.0, 1e200, "inf"), "capture_radius must be at most", "1e+200"),
        (([[1e200, 0.0]], W, 1.0, 2.0, "inf"), "offsets coordinates must be within", "1e+200"),
        # the docstring's preconditions: each offset farther than r_c, ||w|| <= u_p
        (([[10.0, 0.0], [1.0, 1.0]], W, 1.0, 2.0, "2"), "offsets[1]", "[1.0, 1.0]"),
        (([[2.0, 0.0]], W, 1.0, 2.0, "inf"), "farther than capture_radius", "[2.0, 0.0]"),
        ((D, [[0.0, 0.0], [1.5, 0.0]], 1.0, 2.0, "2"), "velocities[1]", "[1.5, 0.0]"),
        ((D, [[0.8, 0.8]], 1.0, 2.0, "2"), "2-norm at most pursuer_speed", "[0.8, 0.8]"),
        ((D, [[1.0, -1.01]], 1.0, 2.0, "inf"), "inf-norm at most pursuer_speed", "-1.01"),
    ],
)
def test_bad_arguments_are_refused_naming_the_field(args, field, value):
    with pytest.raises(ValidationError) as info:
        reach_times(*args)
    msg = str(info.value)
    assert field in msg and value in msg, msg


def test_nan_offset_is_no_longer_capture_at_time_zero():
    # the reviewer's case: before, [[0.], [0.]] ("capture at time 0")
    with pytest.raises(ValidationError, match="offsets"):
        reach_times([[math.nan, 0.0], [math.nan, 1.0]], [[0.0, 0.0]], 1.0, 2.0, "2")


@pytest.mark.parametrize("norm", NORMS)
def test_standing_evader_is_the_closed_form(norm):
    # w = 0: the pursuer closes its gap |d| - r_c at speed u_p along an axis (both norms)
    a = reach_times([[10.0, 0.0], [0.0, -7.0]], [[0.0, 0.0]], 2.0, 1.0, norm)
    assert a.shape == (2, 1)
    assert a[:, 0].tolist() == [(10.0 - 1.0) / 2.0, (7.0 - 1.0) / 2.0]


@pytest.mark.parametrize("norm", NORMS)
def test_zero_capture_radius_is_accepted(norm):
    # r_c = 0 (point capture): the closed forms hold, a = |d| / u_p for a standing evader
    a = reach_times([[8.0, 0.0]], [[0.0, 0.0]], 2.0, 0, norm)
    assert a.tolist() == [[4.0]]


@pytest.mark.parametrize("norm", NORMS)
def test_equal_speed_running_away_is_inf(norm):
    a = reach_times([[10.0, 0.0]], [[-1.0, 0.0]], 1.0, 2.0, norm)
    assert a.tolist() == [[math.inf]]


@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize("seed", range(3))
def test_valid_input_gives_the_unchecked_values_bit_for_bit(norm, seed):
    rng = np.random.default_rng(seed)
    up, rc = 1.3, 2.0
    d = rng.uniform(-30.0, 30.0, (8, 2))
    d = d[np.hypot(d[:, 0], d[:, 1]) > rc]
    w = InputSet(up, norm).project(rng.uniform(-2.0, 2.0, (25, 2)))  # on and in the boundary
    got = reach_times(d.tolist(), w, up, rc, norm)  # (a list: the same values)
    want = _reach_times(d, w, up, rc, norm)
    assert got.tobytes() == want.tobytes()


def test_rounding_above_the_speed_bound_is_tolerated():
    # a projection can leave ||w|| a few ulps above u_p: accepted (relative 1e-9)
    up = 1.1
    w = np.array([[up * (1.0 + 1e-12), 0.0], [0.6 * up, 0.8 * up]])
    for norm in NORMS:
        got = reach_times(D, w, up, 0.5, norm)
        assert got.tobytes() == _reach_times(np.array(D), w, up, 0.5, norm).tobytes()


def test_integer_and_numpy_scalars_are_accepted():
    a = reach_times([[10, 0]], [[0, 0]], np.float64(2.0), np.int64(1), "2")
    assert a.tolist() == [[4.5]]
    assert MAX_MAGNITUDE == 1e150


def test_overflowing_reach_times_are_inf_without_a_warning() -> None:
    """A found case (hypothesis): offsets of 1e-300 next to ones of 1e3 and u_p = u_e make a
    closing speed or denominator tiny but positive; the quotient is inf, not a warning."""
    import warnings

    from encircle import Observation
    from encircle.evaders import make_evader

    P = np.array(
        [
            [3.04752327e3, 3.90282760e3],
            [1e-300, -5.24361401e3],
            [9.79910373e-138, 5.51473995e3],
            [-1e-9, 1e-300],
            [0.0, 1e2],
            [-8.42028622e3, -1e-9],
        ]
    )
    e = np.array([-4627.02042019, 0.0])
    limits = Limits(InputSet(0.5, "inf"), InputSet(0.5, "inf"), capture_radius=1e-6)
    ev = make_evader("dominance")
    obs = Observation.make(0, e, P)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ev.reset(obs, limits, np.random.default_rng(0))
        u = ev(obs)
    assert np.all(np.isfinite(u)) and limits.evader.contains(u)
    w = np.array([[0.5, 0.0], [0.0, -0.5], [-0.5, 0.5]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        a = reach_times(P - e, w, 0.5, 1e-6, "inf")
    assert a.shape == (6, 3) and not np.isnan(a).any()
