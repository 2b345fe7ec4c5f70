"""theorem1_holds takes the widths of a partition (Definition 3) and a valid tolerance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from encircle import theorem1_holds
from encircle.errors import ValidationError
from encircle.partition import ANGLE_TOL, AnglePartition


@pytest.mark.parametrize(
    ("widths", "match"),
    [
        ([-1, 1, 1, 1], "> 0"),
        ([0.0, math.pi, math.pi / 2, math.pi / 2], "> 0"),  # theta_m > 0: zero is no sector
        ([0.1] * 4, r"sum to 2\*pi.*0\.4"),
        ([[1, 1], [1, 1]], "1-D"),
        (np.full((2, 2), math.pi / 2), "1-D"),
        (1.0, "1-D"),
        ([], r"sum to 2\*pi"),
        ([math.nan, 1, 1, 1], "finite"),
        ([math.inf, 1, 1, 1], "finite"),
        ("ab", "numbers"),
        ([True, True, True, True], "numbers"),
        ([None, 1, 1, 1], "numbers"),
    ],
)
def test_widths_that_are_no_partition_are_refused(widths: object, match: str) -> None:
    with pytest.raises(ValidationError, match=match):
        theorem1_holds(widths)  # type: ignore[arg-type]


@pytest.mark.parametrize("tol", [math.nan, -5, -1e-12, math.inf, "x", None, True])
def test_bad_tolerances_are_refused(tol: object) -> None:
    with pytest.raises(ValidationError, match="tol must be a finite number >= 0"):
        theorem1_holds([math.pi / 2] * 4, tol)  # type: ignore[arg-type]


def test_valid_partitions_are_judged_by_theorem1() -> None:
    q = math.pi / 2
    assert theorem1_holds([q, q, q, q]) is True
    assert theorem1_holds(np.array([q, q, q, q]), 0) is True
    # 1 + (2 pi - 3) > pi: the pair (theta_0, theta_1) breaks the condition
    assert theorem1_holds([1.0, 2 * math.pi - 3.0, 1.0, 1.0]) is False
    assert theorem1_holds([2 * math.pi]) is False  # M = 1: no pair
    assert theorem1_holds([math.pi, math.pi]) is False  # M < 4 (Corollary 1)
    third = 2 * math.pi / 3
    assert theorem1_holds([third] * 3) is False


def test_the_sum_tolerance_is_angle_tol_as_for_angle_partition() -> None:
    q = math.pi / 2
    ok = [q, q, q, q + 0.5 * ANGLE_TOL]
    assert theorem1_holds(ok) is True
    AnglePartition(0.0, ok)  # the same widths are a partition there
    off = [q, q, q, q + 10 * ANGLE_TOL]
    with pytest.raises(ValidationError, match=r"sum to 2\*pi"):
        theorem1_holds(off)
    with pytest.raises(ValidationError, match=r"sum to 2\*pi"):
        AnglePartition(0.0, off)


def test_pair_tolerance_decides_at_pi() -> None:
    # theta_0 + theta_1 a hair above pi; the rest fill 2 pi
    a = math.pi / 2 + 1e-10
    b = math.pi / 2
    c = 2 * math.pi - a - b - (math.pi / 2 - 1e-10)
    w = [a, b, c, math.pi / 2 - 1e-10]
    assert abs(sum(w) - 2 * math.pi) < 1e-12
    assert theorem1_holds(w, 0.0) is (a + b <= math.pi and b + c <= math.pi)
    assert theorem1_holds(w, 1e-9) is True


@pytest.mark.parametrize("tol", [float("nan"), -1e-9, float("inf"), "0", True, None])
def test_the_partitions_own_test_refuses_a_bad_tol(tol: object) -> None:
    part = AnglePartition(0.0, [math.pi / 2] * 4)
    assert part.is_encirclement_guaranteed() and part.is_encirclement_guaranteed(0.0)
    with pytest.raises(ValidationError, match="tol must be a finite number >= 0"):
        part.is_encirclement_guaranteed(tol)  # type: ignore[arg-type]
