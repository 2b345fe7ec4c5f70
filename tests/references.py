"""Plain reference computations shared by several test modules (no test collected here).

Each is the straightforward formulation a fast path of the package is compared with, bit
for bit: written once here so that the tests of different shortcuts check against one
reference, not near-copies of it.

* :func:`condensed_qp` -- the tube's condensed QP built from scratch (``np.kron`` rows,
  the Hessian by matrix products), for :func:`encircle.tube.qp.build_condensed_qp`.
* :func:`clip` -- Sutherland-Hodgman clipping of a convex polygon emitting every vertex,
  then a separate pass removing edges not longer than ``tol``, for the Voronoi cells.
* :func:`scaled` -- a scenario with every length and speed multiplied by ``k`` (the same
  game in another unit), for the tests of scale invariance.
* :func:`one_error_line` -- the command line's error output is one line, no traceback.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

Vertex = tuple[float, float, int]


def condensed_qp(
    A: np.ndarray,
    b_x: np.ndarray,
    K: int,
    QRP: np.ndarray,
    err: tuple[object, ...],
    inp: tuple[object, ...] | None,
) -> tuple[np.ndarray, ...]:
    """The condensed QP built from scratch: ``(H, f, G, bu0, Eu, bl0, El)``."""
    Q, R, P = QRP
    I2 = np.eye(2)
    inf = math.inf
    k_rows = A.shape[0]
    if inp is not None:
        n = 2 + 2 * K
        T = np.hstack([np.kron(np.ones((K + 1, 1)), I2), np.kron(np.tri(K + 1, K, -1), I2)])
        Qbig = np.zeros((2 * (K + 1), 2 * (K + 1)))
        Qbig[: 2 * K, : 2 * K] = np.kron(np.eye(K), Q)
        Qbig[2 * K :, 2 * K :] = P
        H = T.T @ Qbig @ T
        H[2:, 2:] += np.kron(np.eye(K), R)
        H = 2.0 * H
        rows = [np.kron(np.eye(K + 1), A) @ T]
        up_b = [np.tile(b_x, K + 1)]
        dep_u = [np.zeros((k_rows * (K + 1), 2))]
        s_up, s_lo, s_E = np.full(n, inf), np.full(n, -inf), np.zeros((n, 2))
        if err[0] == "poly":
            Cn = np.frombuffer(err[1], dtype=float).reshape(-1, 2)  # type: ignore[arg-type]
            e_rows = np.zeros((Cn.shape[0], n))
            e_rows[:, 0:2] = -Cn
            rows.append(e_rows)
            up_b.append(np.frombuffer(err[2], dtype=float))  # type: ignore[arg-type]
            dep_u.append(-Cn)
        else:
            r = float(err[1])  # type: ignore[arg-type]
            s_up[0:2], s_lo[0:2], s_E[0:2] = r, -r, I2
        if inp[0] == "poly":
            Cu = np.frombuffer(inp[1], dtype=float).reshape(-1, 2)  # type: ignore[arg-type]
            bu = np.frombuffer(inp[2], dtype=float)  # type: ignore[arg-type]
            rows.append(np.hstack([np.zeros((Cu.shape[0] * K, 2)), np.kron(np.eye(K), Cu)]))
            up_b.append(np.tile(bu, K))
            dep_u.append(np.zeros((Cu.shape[0] * K, 2)))
        else:
            room = float(inp[1])  # type: ignore[arg-type]
            s_up[2:], s_lo[2:] = room, -room
    else:
        n = 2
        H = 2.0 * (K * Q + P)
        rows, up_b, dep_u = [A.copy()], [b_x.copy()], [np.zeros((k_rows, 2))]
        if err[0] == "poly":
            Cn = np.frombuffer(err[1], dtype=float).reshape(-1, 2)  # type: ignore[arg-type]
            rows.append(-Cn)
            up_b.append(np.frombuffer(err[2], dtype=float).copy())  # type: ignore[arg-type]
            dep_u.append(-Cn)
            s_up, s_lo, s_E = np.full(n, inf), np.full(n, -inf), np.zeros((n, 2))
        else:
            r = float(err[1])  # type: ignore[arg-type]
            s_up, s_lo, s_E = np.full(2, r), np.full(2, -r), I2.copy()
    Amat = np.vstack(rows)
    mA = Amat.shape[0]
    G = np.vstack([np.eye(n), Amat])
    bu0 = np.concatenate([s_up, *up_b])
    bl0 = np.concatenate([s_lo, np.full(mA, -inf)])
    Eu = np.vstack([s_E, *dep_u])
    El = np.vstack([s_E, np.zeros((mA, 2))])
    return H, np.zeros(n), G, bu0, Eu, bl0, El


def _dedupe(poly: list[Vertex], tol: float) -> list[Vertex]:
    """Merge the ends of edges not longer than ``tol`` (and the last vertex into the first)."""
    out: list[Vertex] = []
    for x, y, owner in poly:
        if out and math.hypot(x - out[-1][0], y - out[-1][1]) <= tol:
            out[-1] = (out[-1][0], out[-1][1], owner)
        else:
            out.append((x, y, owner))
    while len(out) > 3 and math.hypot(out[-1][0] - out[0][0], out[-1][1] - out[0][1]) <= tol:
        out.pop()
    return out


def clip(
    poly: list[Vertex], a0: float, a1: float, b: float, label: int, tol: float
) -> list[Vertex]:
    """Clip by ``a0 x + a1 y <= b`` (new edge owned by ``label``), then the short edges removed."""
    tol_s = tol * math.hypot(a0, a1)
    s = [a0 * x + a1 * y - b for x, y, _ in poly]
    if max(s) <= tol_s:
        return poly
    out: list[Vertex] = []
    K = len(poly)
    for k in range(K):
        x0, y0, owner = poly[k]
        x1, y1, _ = poly[(k + 1) % K]
        sc, sn = s[k], s[(k + 1) % K]
        if sc <= tol_s:
            if sn <= tol_s:
                out.append((x0, y0, owner))
            elif sc >= -tol_s:
                out.append((x0, y0, label))
            else:
                t = sc / (sc - sn)
                out.append((x0, y0, owner))
                out.append((x0 + t * (x1 - x0), y0 + t * (y1 - y0), label))
        elif sn < -tol_s:
            t = sc / (sc - sn)
            out.append((x0 + t * (x1 - x0), y0 + t * (y1 - y0), owner))
    return _dedupe(out, tol)


def scaled(scenario: Any, k: float) -> Any:
    """``scenario`` with every position, speed and the capture radius multiplied by ``k``."""
    return scenario.with_(
        pursuers=np.asarray(scenario.pursuers) * k,
        evader=np.asarray(scenario.evader) * k,
        pursuer_speed=scenario.pursuer_speed * k,
        evader_speed=scenario.evader_speed * k,
        capture_radius=scenario.capture_radius * k,
    )


def one_error_line(err: str, prefix: str = "encircle: error: ") -> str:
    """The one line of a command's error output (standard error), which starts with
    ``prefix`` and holds no traceback; fails the test otherwise."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(prefix) and "Traceback" not in err
    return lines[0]
