"""The tube QP, eq. (TMPCOp), condensed and parametric in the state.

eq. (TMPCOp) is condensed to the variables ``y = (z_0, v_0, ..., v_{K-1})`` ("slack"
mode; ``z_k = z_0 + sum_{l<k} v_l``) or ``y = z_0`` ("hold" mode, ``v == 0``);
``||z||_Q`` is read as ``z' Q z``. Everything constant (Hessian, constraint matrix,
tightened bounds from :mod:`encircle.tube.sets`) is built once per sector and shared by
tubes of identical data; only the bounds of the error constraint ``x - z_0 in S`` depend on
the state ``x``, and affinely: the QP is a :class:`ParametricQP` in ``x``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle.errors import ValidationError
from encircle.sets import InputSet
from encircle.tube.sets import error_set_polygon, input_set_polygon, tightened_halfplanes

__all__ = ["ParametricQP", "build_qp", "build_condensed_qp", "ErrorSpec"]


def _readonly(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class ParametricQP:
    """A QP whose bounds are affine in a parameter ``x in R^2`` (DAQP's form).

    minimise ``0.5 y'Hy + f'y`` subject to ``bl(x) <= G y <= bu(x)`` with
    ``bu(x) = bu0 + Eu x`` and ``bl(x) = bl0 + El x``; infinite entries of ``bu0``/``bl0``
    are absent sides. The first ``n_simple`` rows of ``G`` are the identity (DAQP's simple
    bounds); DAQP's constraint matrix is ``G[n_simple:]``.

    Attributes
    ----------
    H : ndarray, shape (n, n)
        Positive definite Hessian.
    f : ndarray, shape (n,)
    G : ndarray, shape (m, n)
    bu0, bl0 : ndarray, shape (m,)
    Eu, El : ndarray, shape (m, 2)
    n_simple : int
    """

    H: NDArray[np.float64]
    f: NDArray[np.float64]
    G: NDArray[np.float64]
    bu0: NDArray[np.float64]
    Eu: NDArray[np.float64]
    bl0: NDArray[np.float64]
    El: NDArray[np.float64]
    n_simple: int

    def __post_init__(self) -> None:
        n = self.H.shape[0]
        m = self.G.shape[0]
        shapes = {
            "H": (self.H.shape, (n, n)),
            "f": (self.f.shape, (n,)),
            "G": (self.G.shape, (m, n)),
            "bu0": (self.bu0.shape, (m,)),
            "bl0": (self.bl0.shape, (m,)),
            "Eu": (self.Eu.shape, (m, 2)),
            "El": (self.El.shape, (m, 2)),
        }
        for name, (got, want) in shapes.items():
            if got != want:
                raise ValidationError(f"ParametricQP.{name} must have shape {want}, got {got}")
        if not 0 <= self.n_simple <= min(n, m):
            raise ValidationError(f"ParametricQP.n_simple must be in [0, {n}], got {self.n_simple}")
        for name in ("H", "f", "G", "bu0", "Eu", "bl0", "El"):
            _readonly(np.asarray(getattr(self, name)))

    @property
    def n_vars(self) -> int:
        """Number of variables ``n``."""
        return int(self.H.shape[0])

    def bounds(self, x: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(bu(x), bl(x))`` for one parameter ``x``."""
        xv = np.asarray(x, dtype=float)
        with np.errstate(invalid="ignore"):
            return self.bu0 + self.Eu @ xv, self.bl0 + self.El @ xv


#: The set ``x - y_0 in E`` of the state-dependent constraint: ``("box", r)`` for the box of
#: radius ``r`` (simple bounds), or ``("poly", C, d)`` for ``{e : C e <= d}`` (bytes).
ErrorSpec = tuple[Any, ...]


@lru_cache(maxsize=32)
def _eye(n: int) -> NDArray[np.float64]:
    """``np.eye(n)`` (read-only, shared)."""
    return _readonly(np.eye(n))


def _kron_eye(n: int, A: NDArray[np.float64]) -> NDArray[np.float64]:
    """``np.kron(np.eye(n), A)`` for a 2-D ``A``: the same elementwise products, reshaped.

    ``np.kron`` multiplies ``eye(n)[:, None, :, None]`` by ``A[None, :, None, :]`` and
    reshapes; this does exactly that, without its dispatch and ``expand_dims`` calls.
    """
    r, c = A.shape
    prod: NDArray[np.float64] = np.multiply(_eye(n)[:, None, :, None], A[None, :, None, :])
    return prod.reshape(n * r, n * c)


class _SectorFree(NamedTuple):
    """The part of a condensed QP that does not depend on the state set ``A z <= b``.

    ``T`` maps ``y`` to the stacked ``z_k`` (None in hold mode); ``rows``/``up``/``dep``
    are the constraint blocks after the state-set rows (error set, input set), in order.
    """

    n: int
    H: NDArray[np.float64]
    f: NDArray[np.float64]
    T: NDArray[np.float64] | None
    rows: tuple[NDArray[np.float64], ...]
    up: tuple[NDArray[np.float64], ...]
    dep: tuple[NDArray[np.float64], ...]
    s_up: NDArray[np.float64]
    s_lo: NDArray[np.float64]
    s_E: NDArray[np.float64]
    eye_n: NDArray[np.float64]


@lru_cache(maxsize=32)
def _sector_free(K: int, QRP_bytes: bytes, err: ErrorSpec, inp: ErrorSpec | None) -> _SectorFree:
    """The sector-independent blocks of :func:`build_condensed_qp` (read-only), cached.

    A pure function of its hashable arguments (exact bytes): every sector of every episode
    with the same horizon, weights and sets shares one copy. The operations are those the
    uncached construction performs, in the same order.
    """
    Q, R, P = np.frombuffer(QRP_bytes, dtype=float).reshape(3, 2, 2)
    I2 = np.eye(2)
    inf = math.inf
    T: NDArray[np.float64] | None
    rows: list[NDArray[np.float64]] = []
    up_b: list[NDArray[np.float64]] = []
    dep_u: list[NDArray[np.float64]] = []
    if inp is not None:
        n = 2 + 2 * K
        # z_k = T_k y: T = [1 ... 1]' (x) I for y_0, lower-triangular (x) I for the v's
        T = np.hstack([np.kron(np.ones((K + 1, 1)), I2), np.kron(np.tri(K + 1, K, -1), I2)])
        Qbig = np.zeros((2 * (K + 1), 2 * (K + 1)))
        Qbig[: 2 * K, : 2 * K] = np.kron(np.eye(K), Q)
        Qbig[2 * K :, 2 * K :] = P
        H = T.T @ Qbig @ T
        H[2:, 2:] += np.kron(np.eye(K), R)
        H = 2.0 * H
        s_up = np.full(n, inf)
        s_lo = np.full(n, -inf)
        s_E = np.zeros((n, 2))
        if err[0] == "poly":
            # x - y0 in {C e <= d}:  -C y0 <= d - C x
            Cn = np.frombuffer(err[1], dtype=float).reshape(-1, 2)
            d_err = np.frombuffer(err[2], dtype=float)
            e_rows = np.zeros((Cn.shape[0], n))
            e_rows[:, 0:2] = -Cn
            rows.append(e_rows)
            up_b.append(d_err)
            dep_u.append(-Cn)
        else:
            r = float(err[1])
            s_up[0:2] = r
            s_lo[0:2] = -r
            s_E[0:2] = I2
        if inp[0] == "poly":
            Cu = np.frombuffer(inp[1], dtype=float).reshape(-1, 2)
            bu = np.frombuffer(inp[2], dtype=float)
            rows.append(np.hstack([np.zeros((Cu.shape[0] * K, 2)), np.kron(np.eye(K), Cu)]))
            up_b.append(np.tile(bu, K))
            dep_u.append(np.zeros((Cu.shape[0] * K, 2)))
        else:
            room = float(inp[1])
            s_up[2:] = room
            s_lo[2:] = -room
    else:
        n = 2
        T = None
        H = 2.0 * (K * Q + P)
        if err[0] == "poly":
            Cn = np.frombuffer(err[1], dtype=float).reshape(-1, 2)
            rows.append(-Cn)
            up_b.append(np.frombuffer(err[2], dtype=float).copy())
            dep_u.append(-Cn)
            s_up = np.full(n, inf)
            s_lo = np.full(n, -inf)
            s_E = np.zeros((n, 2))
        else:
            r = float(err[1])
            s_up = np.full(2, r)
            s_lo = np.full(2, -r)
            s_E = I2.copy()
    ro = _readonly
    return _SectorFree(
        n,
        ro(H),
        ro(np.zeros(n)),
        None if T is None else ro(T),
        tuple(ro(a) for a in rows),
        tuple(ro(a) for a in up_b),
        tuple(ro(a) for a in dep_u),
        ro(s_up),
        ro(s_lo),
        ro(s_E),
        _eye(n),
    )


class _Fixed(NamedTuple):
    """The parts of a condensed QP that depend on the state set's row count only.

    ``bu_head``/``bu_tail`` are the finite upper bounds before and after the state-set rows
    (``s_up`` and the error and input bounds); ``bl0``, ``Eu`` and ``El`` are complete
    (their state-set entries are ``-inf`` and zeros whatever the rows are).
    """

    fx: _SectorFree
    bu_tail: tuple[NDArray[np.float64], ...]
    bl0: NDArray[np.float64]
    Eu: NDArray[np.float64]
    El: NDArray[np.float64]


@lru_cache(maxsize=64)
def _fixed_parts(
    K: int, QRP_bytes: bytes, err: ErrorSpec, inp: ErrorSpec | None, k_rows: int
) -> _Fixed:
    """The blocks of :func:`build_condensed_qp` that do not depend on the rows' values.

    A pure function of its hashable arguments (read-only results), built by the same
    concatenations as the per-sector construction did: with ``k_rows`` fixed, ``bl0``,
    ``Eu`` and ``El`` hold ``-inf`` and zeros at the state-set rows whatever ``A`` and
    ``b`` are, so every sector with that many rows shares one copy.
    """
    fx = _sector_free(K, QRP_bytes, err, inp)
    n_a = k_rows * (K + 1) if fx.T is not None else k_rows
    m_rows = sum(r.shape[0] for r in fx.rows)
    mA = n_a + m_rows
    bl0 = np.concatenate((fx.s_lo, np.full(mA, -math.inf)))
    Eu = np.concatenate((fx.s_E, np.zeros((n_a, 2)), *fx.dep))
    El = np.concatenate((fx.s_E, np.zeros((mA, 2))))
    return _Fixed(fx, fx.up, _readonly(bl0), _readonly(Eu), _readonly(El))


@lru_cache(maxsize=128)
def build_condensed_qp(
    A_bytes: bytes,
    b_bytes: bytes,
    K: int,
    QRP_bytes: bytes,
    err: ErrorSpec,
    inp: ErrorSpec | None,
) -> ParametricQP:
    """The condensed tube QP over ``y = (y_0, v_1.., v_K)`` (or ``y_0`` alone), parametric in ``x``.

    ``y_0`` is the first nominal state of the plan (``z_0`` in eq. (TMPCOp); ``z_1`` in the
    first-step formulation), ``z_k = y_0 + sum_{l<k} v_l`` for ``k = 0..K``. Constraints:
    ``A z_k <= b`` for every ``k``, ``x - y_0 in E`` (``err``; the only part that depends
    on ``x``), and ``v_k in V`` (``inp``; None: no ``v``, "hold" mode, ``y = y_0``). Cost
    ``sum_{k<K} z_k'Q z_k + z_K'P z_K + sum_k v_k'R v_k`` (hold mode: ``y_0'(KQ + P) y_0``).
    A pure function of its hashable arguments, cached. Only the rows of ``A z_k <= b`` and
    their bounds are built here; the rest (Hessian, error and input rows, the lower bounds
    and the state dependence) is shared by every ``(A, b)`` with as many rows
    (:func:`_sector_free`, :func:`_fixed_parts`), so those arrays may be shared between
    QPs.
    """
    A = np.frombuffer(A_bytes, dtype=float).reshape(-1, 2)
    b_x = np.frombuffer(b_bytes, dtype=float)
    k_rows = A.shape[0]
    fixed = _fixed_parts(K, QRP_bytes, err, inp, k_rows)
    fx = fixed.fx
    if fx.T is not None:
        a_rows = _kron_eye(K + 1, A) @ fx.T
        a_up = (b_x,) * (K + 1)  # np.tile(b_x, K + 1), joined below
    else:
        a_rows = A
        a_up = (b_x,)
    G = _readonly(np.concatenate((fx.eye_n, a_rows, *fx.rows)))
    bu0 = _readonly(np.concatenate((fx.s_up, *a_up, *fixed.bu_tail)))
    return ParametricQP(fx.H, fx.f, G, bu0, fixed.Eu, fixed.bl0, fixed.El, n_simple=fx.n)


def _poly(C: NDArray[np.float64], d: NDArray[np.float64]) -> ErrorSpec:
    return ("poly", np.ascontiguousarray(C, dtype=float).tobytes(), np.asarray(d, float).tobytes())


@lru_cache(maxsize=64)
def build_qp(
    A_bytes: bytes,
    up: float,
    ue: float,
    norm: str,
    K: int,
    QRP_bytes: bytes,
    sides: int,
    eps: float,
    room: float,
    slack: bool,
) -> ParametricQP:
    """The condensed QP of eq. (TMPCOp) for one sector as a :class:`ParametricQP` in ``x``.

    The paper's formulation: ``y = (z_0, v_0, ..., v_{K-1})``, ``x - z_0 in S (+) eps*B``,
    ``z_k in X_bar`` for ``k = 0..K``, ``v_k in U_bar`` (slack mode); ``y = z_0`` with
    ``x - z_0 in S`` (hold mode). The sets are those of :mod:`encircle.tube.sets`. A pure
    function of its (hashable) arguments, cached: tubes of identical data (the same sector
    of the same scenario in every episode of a sweep) share one copy.
    """
    A = np.frombuffer(A_bytes, dtype=float).reshape(-1, 2)
    W = InputSet(ue, norm)  # type: ignore[arg-type]
    disk = norm == "2"
    b_x = tightened_halfplanes(A, W, eps)
    err: ErrorSpec
    inp: ErrorSpec | None
    if slack:
        if disk:
            # error set x - z0 in the circumscribed polygon of radius W+eps
            err = _poly(*error_set_polygon(W, sides, eps, slack=True))
            # U_bar: the polygon inscribed in the disk of radius `room`, for every v_k
            inp = _poly(*input_set_polygon(room, sides))
        else:
            err = ("box", ue + eps)
            inp = ("box", room)
    else:
        inp = None
        err = _poly(*error_set_polygon(W, sides, eps, slack=False)) if disk else ("box", ue)
    return build_condensed_qp(
        np.ascontiguousarray(A).tobytes(), b_x.tobytes(), K, QRP_bytes, err, inp
    )
