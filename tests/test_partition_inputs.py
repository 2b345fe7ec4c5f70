"""Argument checks of :func:`encircle.partition.egp_feasible` and :func:`solve_egp_qp`."""

from __future__ import annotations

import math

import numpy as np
import pytest

from encircle.errors import ValidationError
from encircle.geometry import TWO_PI, wrap_angle
from encircle.partition import ANGLE_MARGIN, _egp_qp, egp_feasible, solve_egp_qp

SQUARE = np.radians([0.0, 90.0, 180.0, 270.0])

BAD_ALPHAS = [
    ("abc", "alphas must be a 1-D array of numbers", "'abc'"),
    (np.zeros((2, 2)), "alphas must be a 1-D array (M,)", "(2, 2)"),
    (SQUARE[:, None], "alphas must be a 1-D array (M,)", "(4, 1)"),
    (1.0, "alphas must be a 1-D array (M,)", "()"),
    ([0.0, 1.5, math.nan, 4.5], "alphas must be finite", "nan"),
    ([0.0, 1.5, math.inf, 4.5], "alphas must be finite", "inf"),
    ([True, False, True, False], "alphas must be a 1-D array of numbers", "True"),
    ([[0.0, 1.0], [2.0]], "alphas must be a 1-D array of numbers", "[[0.0, 1.0], [2.0]]"),
    (None, "alphas must be a 1-D array of numbers", "None"),
]
BAD_MARGINS = [
    (-1.0, "margin must be >= 0", "-1.0"),
    (-1e-12, "margin must be >= 0", "-1e-12"),
    (math.nan, "margin must be finite", "nan"),
    (math.inf, "margin must be finite", "inf"),
    (True, "margin must be a number", "True"),
    ("0.1", "margin must be a number", "'0.1'"),
    (None, "margin must be a number", "None"),
]
FUNCTIONS = (egp_feasible, solve_egp_qp)


@pytest.mark.parametrize("fn", FUNCTIONS)
@pytest.mark.parametrize(("alphas", "field", "value"), BAD_ALPHAS)
def test_bad_alphas_are_refused(fn, alphas, field, value):
    with pytest.raises(ValidationError) as info:
        fn(alphas)
    msg = str(info.value)
    assert field in msg and value in msg, msg


@pytest.mark.parametrize("fn", FUNCTIONS)
@pytest.mark.parametrize(("margin", "field", "value"), BAD_MARGINS)
def test_bad_margins_are_refused(fn, margin, field, value):
    with pytest.raises(ValidationError) as info:
        fn(SQUARE, margin)
    msg = str(info.value)
    assert field in msg and value in msg, msg


def _gaps_ok(a, margin):
    """The docstring's closed form, written out independently."""
    s = sorted(x % TWO_PI for x in a)
    if len(s) < 4:
        return False
    g = [b - x for x, b in zip(s, [*s[1:], s[0] + TWO_PI], strict=True)]
    return all(2 * margin <= x <= math.pi - 2 * margin for x in g)


@pytest.mark.parametrize("margin", (0, 0.0, ANGLE_MARGIN, 0.05, np.float64(0.05), 1))
def test_valid_margins_follow_the_closed_form(margin):
    rng = np.random.default_rng(3)
    for _ in range(200):
        a = rng.uniform(-TWO_PI, 2 * TWO_PI, int(rng.integers(0, 8)))
        assert egp_feasible(a, margin) is _gaps_ok(a.tolist(), float(margin))


def test_fewer_than_four_angles_are_an_answer_not_an_error():
    for a in ([], [0.0], [0.0, 2.0, 4.0]):
        assert egp_feasible(a) is False
        res = solve_egp_qp(a)
        assert res.status == "infeasible" and res.partition is None
        assert "at least 4 sectors" in res.message


def test_negative_margin_was_feasible_before():
    # the reviewer's case: every gap is in [-2, pi + 2], which a margin of -1 used to accept
    with pytest.raises(ValidationError, match="margin"):
        egp_feasible(np.radians([0.0, 10.0, 20.0, 30.0]), margin=-1.0)


@pytest.mark.parametrize("margin", (ANGLE_MARGIN, 0.05))
def test_solve_egp_qp_of_valid_angles_is_the_unchecked_solve(margin):
    rng = np.random.default_rng(5)
    seen = set()
    for _ in range(60):
        a = rng.uniform(0.0, TWO_PI, int(rng.integers(4, 8)))
        got = solve_egp_qp(a[::-1].tolist(), margin)  # any order, a list
        want = _egp_qp(np.sort(wrap_angle(np.asarray(a, dtype=float))), margin)
        assert (got.status, got.message) == (want.status, want.message)
        seen.add(got.status)
        if want.partition is not None:
            assert got.partition is not None
            assert got.partition.start == want.partition.start
            assert got.partition.widths.tobytes() == want.partition.widths.tobytes()
    assert seen == {"optimal", "infeasible"}


def test_square_is_solved():
    res = solve_egp_qp(SQUARE.astype(np.float32), 0)  # float32 angles and margin 0 accepted
    assert res.status == "optimal"
    assert res.partition is not None
    np.testing.assert_allclose(res.partition.widths, np.full(4, math.pi / 2), rtol=1e-9)
