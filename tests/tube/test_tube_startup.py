"""The start-up shortcuts of the tube: the same bits as the plain computations.

Each shortcut of :class:`~encircle.tube.controller.SectorTube` construction is checked
against an independent evaluation written out here with plain numpy (the operations the
construction used before the shortcut), byte for byte, on random rows including zeros,
signed zeros, subnormals and huge entries; and the shared memos from several threads.
"""

from __future__ import annotations

import math
import struct
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from tests.references import condensed_qp

import encircle.tube.controller as ctl
import encircle.tube.qp as qpm
from encircle.scenario import Limits, TubeSettings
from encircle.sets import InputSet
from encircle.tube.qp import ParametricQP, build_condensed_qp
from encircle.tube.sets import tightened_halfplanes

_SCALES = [0.0, -0.0, 1.0, -1.0, 1e-300, -1e300, 5e-324]


def _rows(rng: np.random.Generator, k: int) -> np.ndarray:
    return rng.standard_normal((k, 2)) * rng.choice(_SCALES, size=(k, 2))


def _weights() -> bytes:
    return np.stack([np.eye(2), np.zeros((2, 2)), 3.0 * np.eye(2)]).tobytes()


def _reference_qp(
    A: np.ndarray, b: np.ndarray, K: int, QRP: bytes, r: float, room: float
) -> tuple[np.ndarray, ...]:
    """The box-norm slack-mode condensed QP built from scratch (:mod:`tests.references`)."""
    weights = np.frombuffer(QRP, dtype=float).reshape(3, 2, 2)
    return condensed_qp(A, b, K, weights, ("box", r), ("box", room))


def _same(a: ParametricQP, b: tuple[np.ndarray, ...]) -> None:
    for name, y in zip(("H", "f", "G", "bu0", "Eu", "bl0", "El"), b, strict=True):
        x = getattr(a, name)
        assert x.shape == y.shape, name
        assert x.tobytes() == y.tobytes(), name
    assert a.n_simple == a.n_vars == b[0].shape[0]


@pytest.mark.parametrize("K", [1, 9])
def test_condensed_qp_matches_the_plain_construction(K: int) -> None:
    rng = np.random.default_rng(K)
    QRP = _weights()
    for _ in range(200):
        A = _rows(rng, 2)
        b = rng.standard_normal(2)
        got = build_condensed_qp(A.tobytes(), b.tobytes(), K, QRP, ("box", 1.1), ("box", 0.1))
        _same(got, _reference_qp(A, b, K, QRP, 1.1, 0.1))
    # non-finite rows: the same NaNs as the plain construction
    A = np.array([[np.inf, 1.0], [-1.0, 0.5]])
    b = np.zeros(2)
    with np.errstate(invalid="ignore"):
        got = build_condensed_qp(A.tobytes(), b.tobytes(), K, QRP, ("box", 1.1), ("box", 0.1))
        want = _reference_qp(A, b, K, QRP, 1.1, 0.1)
    _same(got, want)


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_tightened_rows_are_the_support_function(norm: str) -> None:
    rng = np.random.default_rng(7)
    for _ in range(500):
        k = int(rng.integers(1, 5))
        A = _rows(rng, k)
        off = -np.abs(rng.standard_normal(k)) * rng.choice([0.0, 1.0], size=k)
        r, eps = float(rng.uniform(0.0, 3.0)), float(rng.choice([0.0, 1e-7]))
        got = ctl._tightened_rows(A.tobytes(), off.tobytes(), struct.pack("<2d", r, eps), norm)
        with np.errstate(over="ignore", invalid="ignore"):
            want = off + tightened_halfplanes(A, InputSet(r, norm), eps)  # type: ignore[arg-type]
        assert got.tobytes() == want.tobytes()
        assert not got.flags.writeable


def test_input_set_memo_keys_by_bytes() -> None:
    assert ctl._input_set(1.5, "inf") == InputSet(1.5, "inf")
    pos, neg = ctl._input_set(0.0, "2"), ctl._input_set(-0.0, "2")
    assert math.copysign(1.0, pos.radius) == 1.0
    assert math.copysign(1.0, neg.radius) == -1.0


def test_guided_rows_box_are_the_concatenations() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        k = int(rng.integers(1, 5))
        A = _rows(rng, k)
        b = rng.standard_normal(k)
        r = float(rng.uniform(0.5, 2.0))
        g_A, g_lo, g_up = ctl._guided_rows(
            A.tobytes(), b.tobytes(), struct.pack("<d", r), 16, False
        )
        assert g_A.tobytes() == np.ascontiguousarray(A.copy()).tobytes()
        assert g_lo.tobytes() == np.concatenate([[-r, -r], np.full(k, -1e30)]).tobytes()
        assert g_up.tobytes() == np.concatenate([[r, r], b]).tobytes()


def test_tube_data_match_the_plain_construction() -> None:
    """A first-step box tube's QP data: the reference QP of its tightened rows."""
    limits = Limits(pursuer=InputSet(1.1, "inf"), evader=InputSet(1.0, "inf"), capture_radius=5.0)
    settings = TubeSettings()
    rng = np.random.default_rng(11)
    for _ in range(50):
        t = rng.uniform(0.0, 2.0 * math.pi)
        w = rng.uniform(0.3, 2.0)
        A = np.array([[math.sin(t), -math.cos(t)], [-math.sin(t + w), math.cos(t + w)]])
        tube = ctl.SectorTube(A, limits, settings, formulation="first-step")
        fs = tube.sets_first_step
        W = InputSet(fs.r_true, "inf")
        b = np.zeros(2) + tightened_halfplanes(A, W, tube.eps)
        assert tube._b_x.tobytes() == b.tobytes()
        K = settings.horizon - 1
        ref = _reference_qp(A, b, K, ctl._weights_bytes(settings), 1.1, fs.room)
        _same(tube.parametric_qp, ref)


def test_memos_from_threads_agree() -> None:
    """The shared memos (lru_cache, thread-safe) give every thread the same bits."""
    rng = np.random.default_rng(5)
    jobs = [(_rows(rng, 2), rng.standard_normal(2)) for _ in range(64)]
    QRP = _weights()
    qpm._fixed_parts.cache_clear()
    build_condensed_qp.cache_clear()

    def build(job: tuple[np.ndarray, np.ndarray]) -> bytes:
        A, b = job
        qp = build_condensed_qp(A.tobytes(), b.tobytes(), 9, QRP, ("box", 1.1), ("box", 0.1))
        rows = ctl._tightened_rows(
            A.tobytes(), np.zeros(2).tobytes(), struct.pack("<2d", 1.0, 1e-7), "inf"
        )
        return qp.G.tobytes() + qp.bu0.tobytes() + rows.tobytes()

    with ThreadPoolExecutor(8) as pool:
        first = list(pool.map(build, jobs * 4))
    for i, (A, b) in enumerate(jobs):
        ref = _reference_qp(A, b, 9, QRP, 1.1, 0.1)
        with np.errstate(over="ignore", invalid="ignore"):
            rows = np.zeros(2) + tightened_halfplanes(A, InputSet(1.0, "inf"), 1e-7)
        want = ref[2].tobytes() + ref[3].tobytes() + rows.tobytes()  # G, bu0
        for j in range(4):
            assert first[i + j * len(jobs)] == want
