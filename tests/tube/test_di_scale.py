"""The double-integrator egp-tmpc at extreme scales of length (1e-6 and 1e6).

The paper's scenario with every length and speed times ``s`` is the same game in another
unit; the tubes work in units scaled by a power of two outside ``1/8 .. 8``
(:func:`encircle.strategies.egp_tmpc_di.tube_scale`), so it plays to capture, keeping the
encirclement, where absolute tolerances once made it hang (1e-6) or refuse (1e6).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

import encircle
from encircle.strategies.egp_tmpc_di import TUBE_SCALE_BAND, tube_scale

PAPER = np.array([[10, 90], [-60, 80], [-90, -90], [90, -10], [-90, 30]], dtype=float)


def _scenario(s: float, norm: str) -> encircle.Scenario:
    return encircle.Scenario(
        pursuers=PAPER * s,
        evader=[0.0, 0.0],
        norm=norm,
        dynamics="double-integrator",
        accel_limit=0.3 * s,
        pursuer_speed=1.2 * s,
        evader_speed=s,
        capture_radius=5 * s,
    )


def _hull_margin(P: np.ndarray, e: np.ndarray) -> float:
    """Signed distance of ``e`` inside the convex hull of ``P`` (independent of the library).

    The minimum over the hull's edges (Andrew's monotone chain) of the distance of ``e``
    to the edge's line, positive on the inner side; -inf for a degenerate hull.
    """
    pts = sorted(map(tuple, P.tolist()))

    def cross(o: tuple, a: tuple, b: tuple) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[tuple] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    hull = lower[:-1] + upper[:-1]  # counter-clockwise
    if len(hull) < 3:
        return -np.inf
    best = np.inf
    for a, b in zip(hull, hull[1:] + hull[:1], strict=True):
        edge = np.subtract(b, a)
        normal = np.array([-edge[1], edge[0]]) / np.hypot(*edge)  # inward for CCW
        best = min(best, float(normal @ (e - np.asarray(a))))
    return best


def test_tube_scale_is_one_inside_the_band_and_a_power_of_two_outside() -> None:
    assert TUBE_SCALE_BAND == 3
    for u in (0.125, 0.5, 1.0, 3.0, 8.0, 2.0**TUBE_SCALE_BAND, 2.0**-TUBE_SCALE_BAND, 0.0):
        assert tube_scale(u) == 1.0
    for u in (1e-6, 3e-5, 1e-3, 0.1, 10.0, 700.0, 1e3, 1e5, 1e6, 1e12):
        c = tube_scale(u)
        assert c != 1.0
        assert np.frexp(c)[0] == 0.5  # an exact power of two
        assert 2.0**-0.5 <= u * c <= 2.0**0.5


@functools.cache
def _reference(norm: str) -> encircle.Episode:
    return encircle.simulate(_scenario(1.0, norm), "egp-tmpc", "widest-gap", seed=0)


@pytest.mark.parametrize(
    ("s", "norm"),
    [
        (1e-6, "inf"),
        (1e6, "inf"),
        pytest.param(1e-6, "2", marks=pytest.mark.slow),
        pytest.param(1e6, "2", marks=pytest.mark.slow),
    ],
)
def test_extreme_scale_plays_to_capture_with_the_guarantee(s: float, norm: str) -> None:
    ep = encircle.simulate(_scenario(s, norm), "egp-tmpc", "widest-gap", seed=0)
    assert ep.captured
    # the same game as at scale 1 (in another unit): captured at the same step
    ref = _reference(norm)
    assert ep.capture_step == ref.capture_step
    # the encirclement is kept at every step, measured here with our own half-planes
    P, E = np.asarray(ep.pursuers), np.asarray(ep.evader)
    assert P.shape[0] == E.shape[0] >= ep.capture_step
    margins = [_hull_margin(P[t], E[t]) / s for t in range(P.shape[0])]
    assert min(margins) >= 0.0
    # and the tube's own checks saw nothing wrong, without rescues or fallbacks
    info = ep.info
    assert info["rpi_violations"] == info["shift_violations"] == info["state_violations"] == 0
    assert ep.solver_failures == 0
    assert info["rejected"] == 0
    # the info's sizes are in the world's units: the scale-1 ones times s
    assert info["tube"]["velocity_extent"] == pytest.approx(
        ref.info["tube"]["velocity_extent"] * s, rel=1e-6
    )


@pytest.mark.parametrize("k", [-6, 4, 9, 10])
def test_a_power_of_two_scale_is_the_unit_game_times_that_power_bit_for_bit(k: int) -> None:
    """Disk norm, where the unscaled tubes needed rescues from u_e = 16 and refused ~650."""
    s = 2.0**k
    ep = encircle.simulate(_scenario(s, "2"), "egp-tmpc", "widest-gap", seed=0, max_steps=120)
    ref = encircle.simulate(_scenario(1.0, "2"), "egp-tmpc", "widest-gap", seed=0, max_steps=120)
    assert ep.steps == ref.steps
    assert ep.pursuers.tobytes() == (ref.pursuers * s).tobytes()
    assert ep.evader.tobytes() == (ref.evader * s).tobytes()
    assert ep.info["rescued"] == ref.info["rescued"] == 0


@pytest.mark.parametrize("s", [700.0, 1000.0])
def test_disk_norm_starts_that_were_refused_play_to_capture(s: float) -> None:
    ep = encircle.simulate(_scenario(s, "2"), "egp-tmpc", "widest-gap", seed=0)
    ref = _reference("2")
    assert ep.captured and abs(ep.capture_step - ref.capture_step) <= 1
    # no solve failed for the game: a DAQP answer the exact second backend replaced is an
    # answered solve (at s = 1000 one is, on some CPUs: OpenBLAS's kernels, chosen by CPU,
    # round the tube's products differently)
    assert ep.solver_failures == 0
    P, E = np.asarray(ep.pursuers), np.asarray(ep.evader)
    assert min(_hull_margin(P[t], E[t]) for t in range(P.shape[0])) >= 0.0
