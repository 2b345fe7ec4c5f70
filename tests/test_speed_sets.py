"""Float fast paths of InputSet, Game and geometry against their array formulations.

Each fast path must give the same bits as the array computation it replaces: the
references here are those array formulations, written out with numpy.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from encircle.evaders.basic import WidestGap, _unit, _widest_gap_heading
from encircle.game import Game, read_only_copy
from encircle.geometry import TWO_PI, angles, wrap_angle
from encircle.observation import Observation
from encircle.scenario import Scenario
from encircle.sets import InputSet


def array_norm(U: InputSet, v: np.ndarray) -> np.ndarray:
    if U.norm == "inf":
        return np.max(np.abs(v), axis=-1)
    return np.hypot(v[..., 0], v[..., 1])


def array_full_speed(U: InputSet, d: np.ndarray) -> np.ndarray:
    m = np.max(np.abs(d), axis=-1)
    unit = d / np.where(m > 0, m, 1.0)[..., None]
    n = np.where(m > 0, array_norm(U, unit), 1.0)
    return np.where((m > 0)[..., None], unit * (U.radius / n)[..., None], 0.0)


def array_toward(U: InputSet, d: np.ndarray) -> np.ndarray:
    n = array_norm(U, d)
    return np.where((n <= U.radius)[..., None], d, array_full_speed(U, d))


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.all(a.view(np.int64) == b.view(np.int64)))


def vectors(rng: np.random.Generator, n: int, radius: float) -> np.ndarray:
    """Offsets inside, outside, on the boundary, tiny, huge, zero and signed zeros."""
    kind = rng.integers(0, 7, size=n)
    v = rng.standard_normal((n, 2)) * radius * rng.choice([0.3, 1.0, 3.0, 100.0], size=(n, 1))
    v[kind == 0] *= 1e-300
    v[kind == 1] *= 1e140
    v[kind == 2] = 0.0
    v[kind == 3] = -0.0
    on = kind == 4  # exactly on the box boundary, or on an axis
    v[on, 0] = radius
    v[kind == 5, 1] = 0.0
    return v


@pytest.mark.parametrize("norm", ["inf", "2"])
@pytest.mark.parametrize("radius", [0.0, 1.0, 1.1, 7.3])
def test_toward_equals_the_array_formulation(norm, radius):
    U = InputSet(radius, norm)
    rng = np.random.default_rng(int(radius * 10) + len(norm))
    for n in [1, 2, 5, 9, 64, 65, 200]:
        for _ in range(20):
            d = vectors(rng, n, max(radius, 1.0))
            assert same_bits(U.toward(d), array_toward(U, d))
            flat = U.toward_flat(d.ravel().tolist())
            assert same_bits(np.array(flat).reshape(-1, 2), array_toward(U, d))
        one = vectors(rng, 1, max(radius, 1.0))[0]
        assert same_bits(U.toward(one), array_toward(U, one))


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_toward_of_non_finite_input_takes_the_array_path(norm):
    U = InputSet(1.0, norm)
    d = np.array([[math.inf, 1.0], [0.5, 0.5], [math.nan, 0.0]])
    with np.errstate(invalid="ignore"):
        got, want = U.toward(d), array_toward(U, d)
    assert np.array_equal(got, want, equal_nan=True)


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_full_speed_xy_equals_the_array_formulation(norm):
    U = InputSet(1.3, norm)
    rng = np.random.default_rng(3)
    for d in vectors(rng, 2000, 1.0):
        assert same_bits(np.array(U.full_speed_xy(*d.tolist())), array_full_speed(U, d[None])[0])


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_widest_gap_evader_equals_the_array_path(norm):
    sc = Scenario.paper(norm)
    ev = WidestGap()
    obs = Observation.make(0, sc.evader, sc.pursuers)
    ev.reset(obs, sc.limits, np.random.default_rng(0))
    W = sc.limits.evader
    rng = np.random.default_rng(4)
    for _ in range(300):
        P = rng.uniform(-50, 50, size=(int(rng.integers(1, 9)), 2))
        e = rng.uniform(-5, 5, size=2)
        o = Observation.make(0, e, P)
        heading = _widest_gap_heading(o)
        assert heading is not None
        want = array_full_speed(W, _unit(heading)[None])[0]
        assert same_bits(ev(o), want)


@pytest.mark.parametrize("rc", [5.0, 0.1, 1e-3])
def test_capture_test_equals_the_hypot_rule(rc):
    sc = Scenario.paper().with_(capture_radius=rc)
    game = Game(sc)
    rng = np.random.default_rng(5)
    e = rng.uniform(-10, 10, size=2)
    for _ in range(3000):
        P = rng.uniform(-10, 10, size=(5, 2))
        # put some pursuers at (about) the capture radius, on either side of it
        k = int(rng.integers(0, 5))
        ang = rng.uniform(0, TWO_PI)
        r = rc * (1.0 + rng.choice([-1e-9, -1e-15, 0.0, 1e-16, 1e-12, 1e-9, 2e-9, 1e-3]))
        P[k] = e + r * np.array([math.cos(ang), math.sin(ang)])
        d = P - e
        want = bool(np.hypot(d[:, 0], d[:, 1]).min() <= rc)
        assert game.captured(P, e) == want
    far = np.array([[1e200, 0.0], [-1e200, 5.0]])
    assert game.captured(far, e) is False


def test_read_only_copy_cannot_be_made_writeable():
    a = np.array([[1.0, 2.0], [3.0, 4.0]])
    v = read_only_copy(a)
    assert np.array_equal(v, a) and not v.flags.writeable
    with pytest.raises(ValueError):
        v.setflags(write=True)
    a[0, 0] = 9.0
    assert v[0, 0] == 1.0
    assert read_only_copy([1, 2]).dtype == np.float64


def test_angles_with_the_default_origin_equal_the_general_path():
    rng = np.random.default_rng(6)
    for shape in [(2,), (1, 2), (7, 2), (3, 4, 2)]:
        for scale in (1e-300, 1.0, 1e12):
            p = rng.standard_normal(shape) * scale
            p.reshape(-1)[::3] = -0.0
            general = wrap_angle(np.arctan2((p - 0.0)[..., 1], (p - 0.0)[..., 0]))
            assert same_bits(angles(p), general)
            assert same_bits(angles(p), angles(p, np.zeros(2)))
    strided = rng.standard_normal((6, 4))[:, 1:3]
    assert same_bits(angles(strided), angles(np.ascontiguousarray(strided), np.zeros(2)))
    with pytest.raises(Exception, match="finite"):
        angles(np.array([[math.nan, 0.0]]))
