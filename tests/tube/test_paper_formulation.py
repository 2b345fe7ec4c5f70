"""The paper's tube QP, eq. (TMPCOp), against an independent formulation (box norm).

The test writes eq. (TMPCOp) out in its own variables, ``z_0 .. z_K`` and
``v_0 .. v_{K-1}`` with the dynamics ``z_{k+1} = z_k + v_k`` as equality constraints (not the
library's condensed QP), with the sets of the controller's module docstring computed here
from the support functions of the box: ``x - z_0 in S (+) eps*B`` (``|x - z_0|_inf <= u_e +
eps``), ``z_k in X (-) (W (+) eps*B)`` for ``k = 0..K`` (``a_i . z <= -(u_e + eps)
||a_i||_1``) and ``v_k in U (-) (S (+) eps*B)`` (``|v_k|_inf <= u_p - u_e - eps``), cost
``sum_{k<K} z_k' Q z_k + v_k' R v_k + z_K' P z_K`` with the paper's ``Q = I, R = 0, P = 3I``.
quadprog solves it; the input of eq. (rtmpc_ctrl_law), ``u = v_0 + z_0 - x``, must equal the
controller's to 1e-9, a hundred times below the margin ``eps = 1e-7 u_e``, so a formulation
without the margin (or with another index range, another set) fails: the test counts the
steps where the same formulation without the margin is farther than that.
"""

from __future__ import annotations

import math

import numpy as np
import quadprog

from encircle import InputSet, Limits, TubeSettings
from encircle.partition import AnglePartition
from encircle.tube import TUBE_MARGIN, SectorTube


def _sector(start: float, width: float) -> np.ndarray:
    rest = (2 * math.pi - width) / 3
    return AnglePartition(start, np.array([width, rest, rest, rest])).halfplanes(0)


def _independent_input(
    A: np.ndarray, x: np.ndarray, up: float, ue: float, K: int, eps: float
) -> np.ndarray:
    """``u = v_0 + z_0 - x`` of eq. (TMPCOp) in the box norm with margin ``eps``, from quadprog."""
    nz, nv = 2 * (K + 1), 2 * K
    n = nz + nv  # [z_0 .. z_K, v_0 .. v_{K-1}]

    def z(k: int) -> slice:
        return slice(2 * k, 2 * k + 2)

    def v(k: int) -> slice:
        return slice(nz + 2 * k, nz + 2 * k + 2)

    H = np.zeros((n, n))
    for k in range(K):
        H[z(k), z(k)] = 2.0 * np.eye(2)  # Q = I
    H[z(K), z(K)] = 2.0 * 3.0 * np.eye(2)  # P = 3I
    # R = 0: the v's are fixed by the equalities; a 1e-12 ridge keeps quadprog's H definite
    H[nz:, nz:] += 1e-12 * np.eye(nv)
    eq_rows, eq_rhs = [], []
    for k in range(K):  # z_{k+1} - z_k - v_k = 0
        for c in range(2):
            row = np.zeros(n)
            row[2 * (k + 1) + c] = 1.0
            row[2 * k + c] = -1.0
            row[nz + 2 * k + c] = -1.0
            eq_rows.append(row)
            eq_rhs.append(0.0)
    le_rows, le_rhs = [], []  # G y <= g
    h = (ue + eps) * np.abs(A).sum(axis=1)  # support of W (+) eps*B in the box norm
    for k in range(K + 1):
        for i in range(A.shape[0]):
            row = np.zeros(n)
            row[z(k)] = A[i]
            le_rows.append(row)
            le_rhs.append(-h[i])
    for c in range(2):  # |x - z_0|_inf <= ue + eps
        for s in (1.0, -1.0):
            row = np.zeros(n)
            row[c] = -s
            le_rows.append(row)
            le_rhs.append(ue + eps - s * x[c])
    room = up - ue - eps
    for k in range(K):
        for c in range(2):
            for s in (1.0, -1.0):
                row = np.zeros(n)
                row[nz + 2 * k + c] = s
                le_rows.append(row)
                le_rhs.append(room)
    # quadprog: min 1/2 y'Hy - a'y  s.t.  C'y >= b, the first meq rows as equalities
    C = np.vstack([np.array(eq_rows), -np.array(le_rows)]).T
    b = np.concatenate([np.array(eq_rhs), -np.array(le_rhs)])
    sol = quadprog.solve_qp(H, np.zeros(n), C, b, len(eq_rows))
    # polish: the KKT system of quadprog's active set, solved exactly (quadprog's own
    # answer carries ~1e-9 of its iterations' rounding)
    act = np.array(sorted(set(range(len(eq_rows))) | {int(i) - 1 for i in sol[5] if i > 0}))
    Ca = C[:, act].T
    kkt = np.block([[H, Ca.T], [Ca, np.zeros((act.size, act.size))]])
    rhs = np.concatenate([np.zeros(n), b[act]])
    y = np.linalg.lstsq(kkt, rhs, rcond=None)[0][:n]
    assert np.max(np.abs(y - sol[0])) <= 1e-6  # the polish stays at quadprog's optimum
    assert np.all(C.T @ y >= b - 1e-9)  # and feasible
    u: np.ndarray = y[v(0)] + y[z(0)] - x
    return u


def test_paper_box_qp_agrees_with_an_independent_formulation() -> None:
    rng = np.random.default_rng(21)
    up, ue = 1.1, 1.0
    lim = Limits(InputSet(up, "inf"), InputSet(ue, "inf"), capture_radius=5.0)
    checked = sensitive = 0
    for trial in range(12):
        width = float(rng.uniform(0.6, 2.4))
        A = _sector(float(rng.uniform(0, 2 * math.pi)), width)
        K = int(rng.integers(1, 11))
        tube = SectorTube(A, lim, TubeSettings(horizon=K), max_laws=0 if trial % 2 else 256)
        start = math.atan2(A[0, 0], -A[0, 1])
        ang = start + float(rng.uniform(0.05, 0.95)) * width
        x = float(rng.uniform(8, 90)) * np.array([math.cos(ang), math.sin(ang)])
        tube.reset(x)
        for _ in range(25):
            step = tube.control(x)
            ref = _independent_input(A, x, up, ue, K, TUBE_MARGIN * ue)
            assert np.max(np.abs(step.u - ref)) <= 1e-9, (trial, step.u, ref)
            checked += 1
            # the comparison can tell the margin: without it the optimum moves by ~eps
            bare = _independent_input(A, x, up, ue, K, 0.0)
            sensitive += int(np.max(np.abs(step.u - bare)) > 1e-9)
            # an adversarial evader: the extreme point of W pushing against the nearer ray
            i = int(np.argmax(A @ x))
            w = -ue * np.sign(A[i])
            x = x + step.u - w
    assert checked == 12 * 25
    assert sensitive > checked // 4
