"""Scalar arguments of the public geometry functions: validated, named, and unchanged results."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from encircle.errors import ValidationError
from encircle.geometry import GEOM_RTOL, hull_margin, is_captured, is_encircled, nearest_distance

# a triangle around the origin; the evader at (0, 0) is inside, at distance sqrt(2) from (1, 1)
P = np.array([[1.0, 1.0], [-2.0, 1.0], [0.5, -3.0]])
E = np.array([0.0, 0.0])


@pytest.mark.parametrize(
    ("bad", "words"),
    [
        (math.nan, "finite"),
        (math.inf, "finite"),
        (-1, ">= 0"),
        (-1e-300, ">= 0"),
        (True, "number"),
        (np.bool_(False), "number"),
        ("5", "number"),
        (1j, "number"),
        (None, "number"),
        ([5.0], "number"),
    ],
)
def test_capture_radius_is_validated(bad: object, words: str) -> None:
    with pytest.raises(ValidationError, match=rf"capture_radius must .*{words}.*got"):
        is_captured(P, E, bad)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("bad", "words"),
    [
        (math.nan, "finite"),
        (-math.inf, "finite"),
        (-1.0, ">= 0"),
        (True, "number"),
        ("a", "number"),
        (1j, "number"),
    ],
)
def test_tol_is_validated(bad: object, words: str) -> None:
    with pytest.raises(ValidationError, match=rf"tol must .*{words}.*got"):
        is_encircled(P, E, tol=bad)  # type: ignore[arg-type]


def test_valid_scalars_keep_their_results() -> None:
    d = nearest_distance(P, E)
    assert d == math.hypot(1.0, 1.0)
    # the capture test is the closed comparison with the radius, for every real type
    for r in (d, np.float64(d), Fraction(d)):
        assert is_captured(P, E, r) is True  # type: ignore[arg-type]
    assert is_captured(P, E, math.nextafter(d, 0.0)) is False
    assert is_captured(P, E, 0) is False and is_captured(P, E, 0.0) is False
    assert is_captured(P, [1.0, 1.0], 0) is True  # radius 0: capture at coincidence only
    assert is_captured(P, E, np.int64(2)) is True and is_captured(P, E, 1) is False
    # tol: explicit, zero, None (the default: GEOM_RTOL * max(1, size around the evader)
    # plus 64 ulps of the largest coordinate)
    outside = np.array([0.0, -3.5])
    m = hull_margin(P, outside)
    assert m < 0
    assert is_encircled(P, outside, tol=-m) and not is_encircled(P, outside, tol=0)
    assert is_encircled(P, outside, tol=np.float64(-m))
    assert is_encircled(P, E, tol=0) and is_encircled(P, E, tol=None) and is_encircled(P, E)
    square = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    # outside by 3e-9 > the default, 2e-9 (the square is 2 wide around that evader)
    tiny_out = np.array([0.0, -1.0 - 3.0 * GEOM_RTOL])
    assert hull_margin(square, tiny_out) == pytest.approx(-3.0 * GEOM_RTOL, rel=1e-6)
    assert is_encircled(square, np.array([0.0, -1.0 - 1.9 * GEOM_RTOL]))
    assert not is_encircled(square, tiny_out)
    assert is_encircled(square, tiny_out, tol=1e-8)


def test_the_default_tolerance_is_absolute_below_unit_scale() -> None:
    # the documented caveat: for a configuration of size 1e-100, the default tolerance is
    # 1e-9, so a point 1e10 sizes away still counts as encircled; an explicit tol fixes it
    small = P * 1e-100
    far = np.array([1e-90, 0.0])
    assert hull_margin(small, far) < 0
    assert is_encircled(small, far)
    assert not is_encircled(small, far, tol=0.0)
    assert not is_encircled(small, far, tol=GEOM_RTOL * 3e-100)
    assert "absolute" in (is_encircled.__doc__ or "")
    assert "GEOM_RTOL * max(1, size)" in (is_encircled.__doc__ or "")


def test_coordinates_are_still_validated_first() -> None:
    with pytest.raises(ValidationError, match="pursuers"):
        is_captured([[math.nan, 0.0]], E, 1.0)
    with pytest.raises(ValidationError, match="evader"):
        is_encircled(P, [0.0], tol=0.0)
