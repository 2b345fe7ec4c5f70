"""SectorTube's constructor arguments: the wrong type or value is a ValidationError naming it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from encircle.errors import InfeasibleError, ValidationError
from encircle.partition import AnglePartition
from encircle.scenario import Limits, TubeSettings
from encircle.sets import InputSet
from encircle.tube.controller import MAX_MARGIN, ROW_LENGTH_TOL, SectorTube
from encircle.tube.sets import TUBE_MARGIN

WIDTH = 1.5
REST = (2 * math.pi - WIDTH) / 3
A = AnglePartition(0.3, np.array([WIDTH, REST, REST, REST])).halfplanes(0)
S = TubeSettings()


def limits(norm: str = "inf") -> Limits:
    return Limits(InputSet(1.1, norm), InputSet(1.0, norm), capture_radius=5.0)  # type: ignore[arg-type]


def test_limits_and_settings_must_have_their_types() -> None:
    with pytest.raises(ValidationError, match=r"limits must be an encircle\.scenario\.Limits.*int"):
        SectorTube(A, 5, S)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match=r"settings must be .*TubeSettings.*int"):
        SectorTube(A, limits(), 5)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="limits must be"):
        SectorTube(A, {"pursuer": 1.1}, S)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", [-1.0, -1e-12, math.nan, math.inf, -math.inf, 1.5, 1e300])
def test_margin_out_of_range_is_refused(bad: float) -> None:
    with pytest.raises(ValidationError, match=r"margin must be finite and in \[0, 1\].*got"):
        SectorTube(A, limits(), S, margin=bad)


@pytest.mark.parametrize("bad", [True, "1e-7", None, 1j])
def test_margin_of_another_type_is_refused(bad: object) -> None:
    with pytest.raises(ValidationError, match="margin must be a real number"):
        SectorTube(A, limits(), S, margin=bad)  # type: ignore[arg-type]


def test_a_negative_margin_would_have_loosened_the_tube() -> None:
    # what the check prevents: the state set's tightening b = -(h_W(a) + eps ||a||_*) with
    # eps = margin * u_e; a margin of -1 would cancel the W term entirely (b == 0 here)
    tube = SectorTube(A, limits(), S)
    b = tube.tightened_state_set()[1]
    h_w = np.abs(A).sum(axis=1)  # support of the unit box: the 1-norm of the row
    np.testing.assert_allclose(b, -(h_w + TUBE_MARGIN * h_w), rtol=1e-12)


@pytest.mark.parametrize("margin", [0, 0.0, TUBE_MARGIN, np.float32(1e-7), 1e-3, MAX_MARGIN])
def test_valid_margins_are_accepted(margin: float) -> None:
    tube = SectorTube(A, limits(), S, margin=margin)
    assert tube.eps == pytest.approx(float(margin) * 1.0)


def test_margin_keeps_the_results_of_valid_calls() -> None:
    """Default and explicit margins: the same plan, bit for bit, as before the check."""
    mid = -(A[0] + A[1])
    x0 = mid / np.hypot(*mid) * 40
    for norm in ("inf", "2"):
        a = SectorTube(A, limits(norm), S)
        b = SectorTube(A, limits(norm), S, margin=TUBE_MARGIN)
        sa, sb = a.reset(x0), b.reset(x0)
        np.testing.assert_array_equal(sa.u, sb.u)


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((2, 2)),
        2.0 * A,
        0.5 * A,
        np.array([[1.0, 0.0], [0.0, 0.0]]),
        np.array([[1.02, 0.0], [0.0, 1.0]]),
    ],
)
def test_sector_rows_must_be_unit(bad: np.ndarray) -> None:
    with pytest.raises(ValidationError, match=r"sector halfplanes A must have rows of unit length"):
        SectorTube(bad, limits(), S)


def test_sector_shape_and_values_are_still_checked() -> None:
    for bad in (np.ones(2), np.ones((3, 2)), [[math.nan, 0.0], [0.0, 1.0]], "ab"):
        with pytest.raises(ValidationError, match="sector halfplanes A must be a finite 2x2"):
            SectorTube(bad, limits(), S)


def test_nearly_unit_rows_are_accepted() -> None:
    # rows from AnglePartition are unit to rounding; two-decimal normals are within the tolerance
    SectorTube(np.array([[0.71, -0.71], [-0.6, 0.8]]), limits(), S)
    SectorTube(A * (1.0 + 0.9 * ROW_LENGTH_TOL), limits(), S)


def test_first_step_rows_have_a_length_range() -> None:
    ok = np.array([[0.0, -1.0], [-0.5, 0.9], [0.3, 0.4], [-0.2, -0.3]])
    SectorTube(ok, limits(), S, formulation="first-step")
    for bad in (np.zeros((2, 2)), np.array([[1e-3, 0.0], [0.0, 1.0]]), 1e3 * ok):
        with pytest.raises(ValidationError, match=r"rows of Euclidean length in \[0\.01, 100\]"):
            SectorTube(bad, limits(), S, formulation="first-step")


def test_a_valid_tube_still_reports_the_apex() -> None:
    # a state at the apex is infeasible (the error message about the apex is for that case)
    tube = SectorTube(A, limits(), S)
    with pytest.raises(InfeasibleError, match="apex"):
        tube.reset([0.0, 0.0])


@pytest.mark.parametrize("which", ["pursuer", "evader"])
@pytest.mark.parametrize("radius", [1e-300, 1e-9, 9.99e-7])
def test_a_speed_bound_below_the_scenario_floor_is_refused(which: str, radius: float) -> None:
    # Hypothesis found u = (3e-211, -1.7e-166) outside U of radius 1e-300: the tube's
    # absolute tolerances cannot keep so small a set
    up, ue = (radius, 0.0) if which == "pursuer" else (1.1, radius)
    limits = Limits(InputSet(up, "2"), InputSet(ue, "2"), 1.0)
    A = np.array([[0.0, -1.0], [-0.863209367, -0.504846105]])
    with pytest.raises(
        ValidationError, match=rf"limits\.{which}\.radius must be 0 or at least 1e-06"
    ):
        SectorTube(A, limits, TubeSettings(horizon=1))
    ok = Limits(InputSet(1e-6 if which == "pursuer" else 1.1, "2"), InputSet(0.0, "2"), 1.0)
    SectorTube(A, ok, TubeSettings(horizon=1))  # the floor itself is accepted
