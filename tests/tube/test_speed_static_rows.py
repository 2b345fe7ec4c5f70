"""The shared, read-only row data of first-step tubes (issue 14), against the formulas.

:class:`~encircle.tube.SectorTube` takes its tightened right-hand sides ``b_bar`` and the
guided QP's rows from memos keyed by the exact bytes of their inputs. Each is compared here,
bit for bit, with the formula written out in numpy (box and disk, random rows, offsets and
speeds), and the tubes are checked to hold writable copies of the guided rows (the solver
needs writable buffers) and read-only shared ``b_bar`` arrays that no caller can change.
"""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from encircle.scenario import Limits, TubeSettings
from encircle.sets import InputSet
from encircle.tube import SectorTube
from encircle.tube.controller import _b_bar, _guided_rows, _weights_bytes
from encircle.tube.sets import input_set_polygon


def _rows(rng: np.random.Generator, k: int) -> np.ndarray:
    t = rng.uniform(-math.pi, math.pi, k)
    return np.column_stack([np.cos(t), np.sin(t)]) * rng.uniform(0.5, 2.0, (k, 1))


def _b_formula(A: np.ndarray, off: np.ndarray, r: float, eps: float, norm: str) -> np.ndarray:
    """``off - (r ||a||_* + eps ||a||_*)``, the dual norm written out."""
    box = norm == "inf"
    dual = np.abs(A[:, 0]) + np.abs(A[:, 1]) if box else np.hypot(A[:, 0], A[:, 1])
    return off + -(r * dual + eps * dual)


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_tightened_rows_match_the_support_formula(norm: str) -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        k = int(rng.choice([2, 4]))
        A = _rows(rng, k)
        off = -rng.uniform(0, 1, k) * rng.choice([0.0, 1.0])
        r, eps = float(rng.uniform(0, 2)), float(rng.uniform(0, 1e-3))
        got = _b_bar(A, off, r, eps, norm)
        np.testing.assert_array_equal(got, _b_formula(A, off, r, eps, norm))
        assert not got.flags.writeable
        # a second call (a memo hit) gives the same bits
        np.testing.assert_array_equal(_b_bar(A.copy(), off.copy(), r, eps, norm), got)


def test_signed_zeros_are_different_keys() -> None:
    A = np.array([[0.0, 1.0], [1.0, 0.0]])
    plus = _b_bar(A, np.array([0.0, 0.0]), 0.0, 0.0, "inf")
    minus = _b_bar(A, np.array([-0.0, -0.0]), 0.0, 0.0, "inf")
    # 0.0 + -0.0 is 0.0, -0.0 + -0.0 is -0.0: a memo keyed by value would mix them up
    assert not np.signbit(plus).any()
    assert np.signbit(minus).all()


@pytest.mark.parametrize("disk", [False, True])
def test_guided_rows_match_the_formula(disk: bool) -> None:
    rng = np.random.default_rng(4)
    for _ in range(100):
        k = int(rng.choice([2, 4]))
        A = _rows(rng, k)
        b = -rng.uniform(0, 1, k)
        r = float(rng.uniform(0.5, 2))
        sides = int(rng.choice([8, 16]))
        g_A, g_lo, g_up = _guided_rows(A.tobytes(), b.tobytes(), struct.pack("<d", r), sides, disk)
        if disk:
            C, d = input_set_polygon(r, sides)
            np.testing.assert_array_equal(g_A, np.concatenate([A, C]))
            np.testing.assert_array_equal(g_lo, np.full(2 + k + sides, -1e30))
            np.testing.assert_array_equal(g_up, np.concatenate([[1e30, 1e30], b, d]))
        else:
            np.testing.assert_array_equal(g_A, A)
            np.testing.assert_array_equal(g_lo, np.concatenate([[-r, -r], np.full(k, -1e30)]))
            np.testing.assert_array_equal(g_up, np.concatenate([[r, r], b]))
        assert not (g_A.flags.writeable or g_lo.flags.writeable or g_up.flags.writeable)


def _tube(norm: str, A: np.ndarray, offsets: np.ndarray | None = None) -> SectorTube:
    limits = Limits(pursuer=InputSet(1.1, norm), evader=InputSet(1.0, norm), capture_radius=5.0)
    return SectorTube(A, limits, TubeSettings(), formulation="first-step", offsets=offsets)


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_tubes_cannot_corrupt_the_shared_rows(norm: str) -> None:
    A = np.array([[0.2, -0.98], [-0.6, 0.8]])
    first = _tube(norm, A)
    b_bar = first.tightened_state_set()[1]
    want = _b_formula(A, np.zeros(2), first.sets_first_step.r_true, first.eps, norm)
    np.testing.assert_array_equal(b_bar, want)
    with pytest.raises(ValueError):
        first._b_x[0] = 0.0  # shared: read-only
    # the guided rows are the tube's own (writable) copies: changing them changes no other tube
    first._g_up[:] = 123.0
    first._g_A[:] = 7.0
    second = _tube(norm, A)
    assert not np.any(second._g_up == 123.0)
    assert not np.any(second._g_A == 7.0)
    np.testing.assert_array_equal(second.tightened_state_set()[1], want)


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_retargeted_rows_equal_the_constructors(norm: str) -> None:
    A = np.array([[0.2, -0.98], [-0.6, 0.8]])
    B = np.array([[0.0, -1.0], [-0.5, 0.9], [0.3, 0.4], [-0.2, -0.3]])
    off = np.array([-0.1, -0.1, -0.2, -0.05])
    base = _tube(norm, A)
    moved = base.retargeted(B, off)
    built = _tube(norm, B, off)
    np.testing.assert_array_equal(moved.tightened_state_set()[1], built.tightened_state_set()[1])
    np.testing.assert_array_equal(
        moved.tightened_state_set()[1],
        _b_formula(B, off, base.sets_first_step.r_true, base.eps, norm),
    )
    np.testing.assert_array_equal(moved._g_up, built._g_up)
    np.testing.assert_array_equal(moved._g_A, built._g_A)


def test_weights_bytes_are_the_stacked_arrays_bytes() -> None:
    rng = np.random.default_rng(5)
    for _ in range(50):
        mats = []
        for _ in range(3):
            m = rng.normal(size=(2, 2))
            mats.append(m @ m.T + np.eye(2))
        s = TubeSettings(Q=mats[0], R=mats[1], P=mats[2])
        want = np.stack([np.asarray(m, dtype=float) for m in (s.Q, s.R, s.P)]).tobytes()
        assert _weights_bytes(s) == want

    # transposed (Fortran-ordered) blocks: still C-order bytes
    class Loose:
        Q = np.asfortranarray(np.array([[2.0, 0.5], [0.25, 3.0]]))
        R = np.array([[1.0, 0.0], [0.0, 1.0]]).T
        P = np.array([[4.0, 1.0], [1.0, 5.0]])[:, ::-1][:, ::-1]

    want = np.stack([Loose.Q, Loose.R, Loose.P]).tobytes()
    assert _weights_bytes(Loose) == want  # type: ignore[arg-type]
