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

import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle.errors import ValidationError
from encircle.sets import InputSet
from encircle.tube.sets import error_set_polygon, input_set_polygon, tightened_halfplanes

__all__ = ["ParametricQP", "build_qp"]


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
    """The condensed QP of one sector as a :class:`ParametricQP` in ``x`` (read-only).

    A pure function of its (hashable) arguments, cached: tubes of identical data (the same
    sector of the same scenario in every episode of a sweep) share one copy.
    """
    A = np.frombuffer(A_bytes, dtype=float).reshape(2, 2)
    Q, R, P = np.frombuffer(QRP_bytes, dtype=float).reshape(3, 2, 2)
    W = InputSet(ue, norm)  # type: ignore[arg-type]
    disk = norm == "2"
    I2 = np.eye(2)
    b_x = tightened_halfplanes(A, W, eps)
    inf = math.inf
    if slack:
        n = 2 + 2 * K
        # z_k = T_k y: T = [1 ... 1]' (x) I for z_0, lower-triangular (x) I for the v's
        T = np.hstack([np.kron(np.ones((K + 1, 1)), I2), np.kron(np.tri(K + 1, K, -1), I2)])
        Qbig = np.zeros((2 * (K + 1), 2 * (K + 1)))
        Qbig[: 2 * K, : 2 * K] = np.kron(np.eye(K), Q)
        Qbig[2 * K :, 2 * K :] = P
        H = T.T @ Qbig @ T
        H[2:, 2:] += np.kron(np.eye(K), R)
        H = 2.0 * H
        rows = [np.kron(np.eye(K + 1), A) @ T]
        up_b = [np.tile(b_x, K + 1)]
        dep_u = [np.zeros((2 * (K + 1), 2))]
        if disk:
            # error set x - z0 in the circumscribed polygon of radius W+eps:
            # -C z0 <= r - C x
            Cn, d_err = error_set_polygon(W, sides, eps, slack=True)
            err = np.zeros((sides, n))
            err[:, 0:2] = -Cn
            rows.append(err)
            up_b.append(d_err)
            dep_u.append(-Cn)
            # U_bar: the polygon inscribed in the disk of radius `room`, for every v_k
            Cu, bu = input_set_polygon(room, sides)
            rows.append(np.hstack([np.zeros((sides * K, 2)), np.kron(np.eye(K), Cu)]))
            up_b.append(np.tile(bu, K))
            dep_u.append(np.zeros((sides * K, 2)))
            s_up = np.full(n, inf)
            s_lo = np.full(n, -inf)
            s_E = np.zeros((n, 2))
        else:
            r = ue + eps
            s_up = np.concatenate([[r, r], np.full(2 * K, room)])
            s_lo = np.concatenate([[-r, -r], np.full(2 * K, -room)])
            s_E = np.zeros((n, 2))
            s_E[0:2] = I2
    else:
        n = 2
        H = 2.0 * (K * Q + P)
        rows = [A.copy()]
        up_b = [b_x]
        dep_u = [np.zeros((2, 2))]
        if disk:
            Cn, r_in = error_set_polygon(W, sides, eps, slack=False)
            rows.append(-Cn)
            up_b.append(r_in)
            dep_u.append(-Cn)
            s_up = np.full(n, inf)
            s_lo = np.full(n, -inf)
            s_E = np.zeros((n, 2))
        else:
            s_up = np.full(2, ue)
            s_lo = np.full(2, -ue)
            s_E = I2.copy()
    Amat = np.vstack(rows)
    mA = Amat.shape[0]
    G = np.vstack([np.eye(n), Amat])
    bu0 = np.concatenate([s_up, *up_b])
    bl0 = np.concatenate([s_lo, np.full(mA, -inf)])
    Eu = np.vstack([s_E, *dep_u])
    El = np.vstack([s_E, np.zeros((mA, 2))])
    H, f, G, bu0, Eu, bl0, El = (_readonly(a) for a in (H, np.zeros(n), G, bu0, Eu, bl0, El))
    return ParametricQP(H, f, G, bu0, Eu, bl0, El, n_simple=n)
