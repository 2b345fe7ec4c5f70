"""The first-step tube: recursive feasibility under extreme disturbances and noise, and the QP
checked against an independent formulation solved by another solver (quadprog)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import quadprog

from encircle.errors import InfeasibleError, ValidationError
from encircle.partition import AnglePartition
from encircle.scenario import Limits, TubeSettings
from encircle.sets import InputSet
from encircle.tube import SectorTube


def sector(start: float, width: float) -> np.ndarray:
    rest = (2 * math.pi - width) / 3
    return AnglePartition(start, np.array([width, rest, rest, rest])).halfplanes(0)


def limits(up: float, norm: str, **kw: float) -> Limits:
    return Limits(InputSet(up, norm), InputSet(1.0, norm), 5.0, **kw)  # type: ignore[arg-type]


def inside_norm(u: np.ndarray, r: float, norm: str) -> bool:
    """Inside U up to the rounding of the final scaling (a few ulps; the game projects)."""
    n = float(np.abs(u).max()) if norm == "inf" else float(np.hypot(u[0], u[1]))
    return n <= r * (1 + 4e-16)


def worst_push(A: np.ndarray, b: np.ndarray, x: np.ndarray, W: InputSet) -> np.ndarray:
    """The evader input that pushes the guardian hardest across its tightest face."""
    j = int(np.argmax(A @ x - b))
    return W.full_speed(A[j]) if W.norm == "2" else W.radius * np.sign(A[j])


@pytest.mark.parametrize("norm", ["inf", "2"])
@pytest.mark.parametrize("up", [1.0, 1.05, 1.1, 1.5])
def test_sector_kept_against_extreme_disturbances(norm: str, up: float) -> None:
    rng = np.random.default_rng(7)
    lim = limits(up, norm)
    W = lim.evader
    ext = W.extreme_points(32)
    for trial in range(4):
        width = rng.uniform(0.4, 2.6)
        A = sector(rng.uniform(0, 2 * math.pi), width)
        tube = SectorTube(A, lim, TubeSettings(), formulation="first-step")
        start = math.atan2(A[0, 0], -A[0, 1])  # the start ray's angle
        ang = start + rng.uniform(0.2, 0.8) * width
        x = rng.uniform(20, 90) * np.array([math.cos(ang), math.sin(ang)])
        tube.reset(x)
        for _ in range(200):
            step = tube.control(x)
            assert inside_norm(step.u, up, norm)
            push = rng.random() < 0.6
            w = worst_push(A, np.zeros(2), x, W) if push else ext[rng.integers(len(ext))]
            x = x + step.u + w
            assert np.all(A @ x <= 0.0), (trial, A @ x)  # the closed sector, no tolerance
        assert tube.failures == 0


@pytest.mark.parametrize("norm", ["inf", "2"])
@pytest.mark.parametrize("adversarial", [False, True])
def test_margin_and_noise_kept(norm: str, adversarial: bool) -> None:
    """Measured state with error <= 2 nu_p, applied input with error <= nu_u: x in X^delta."""
    rng = np.random.default_rng(3)
    nu_p, nu_u, delta = 0.02, 0.02, 1.0
    lim = limits(1.2, norm, position_noise=nu_p, input_noise=nu_u)
    W = lim.evader
    A = sector(0.3, math.pi / 2)
    offsets = np.full(2, -delta)
    tube = SectorTube(
        A,
        lim,
        TubeSettings(),
        formulation="first-step",
        offsets=offsets,
        position_noise=nu_p,
        input_noise=nu_u,
    )
    x = 60 * np.array([math.cos(0.3 + math.pi / 4), math.sin(0.3 + math.pi / 4)])
    ball = InputSet(1.0, norm)
    for _ in range(300):
        n = (
            2
            * nu_p
            * (
                ball.full_speed(rng.normal(size=2))
                if adversarial
                else ball.project(rng.uniform(-1, 1, size=2))
            )
        )
        step = tube.control(x + n)
        draw = ball.full_speed(-step.u) if adversarial else ball.project(rng.uniform(-1, 1, 2))
        d = nu_u * draw
        w = worst_push(A, offsets, x, W)
        x = x + step.u + d + w
        assert np.all(A @ x <= -delta), A @ x
    assert tube.failures == 0


def test_noise_needs_speed() -> None:
    with pytest.raises(ValidationError, match=r"pursuer_speed >= evader_speed \+ input_noise"):
        SectorTube(
            sector(0.0, 1.5),
            limits(1.05, "inf"),
            TubeSettings(),
            formulation="first-step",
            position_noise=0.02,
        )


def test_paper_formulation_rejects_margin_and_noise() -> None:
    with pytest.raises(ValidationError, match="first-step"):
        SectorTube(sector(0.0, 1.5), limits(1.1, "inf"), TubeSettings(), offsets=[-1.0, -1.0])
    with pytest.raises(ValidationError, match="first-step"):
        SectorTube(sector(0.0, 1.5), limits(1.1, "inf"), TubeSettings(), input_noise=0.1)


def test_a_guardian_that_cannot_reach_the_tightened_sector_is_refused() -> None:
    A = sector(0.0, 1.5)
    tube = SectorTube(A, limits(1.1, "inf"), TubeSettings(), formulation="first-step")
    with pytest.raises(InfeasibleError):
        tube.reset(np.array([0.0, 0.0]))  # at the apex: X_bar is >= u_e from both rays


def _independent_first_step(
    A: np.ndarray, b: np.ndarray, x: np.ndarray, up: float, ue: float, K: int
) -> np.ndarray:
    """The box-norm first-step QP written from scratch, solved by quadprog: returns u.

    Variables u, v_1..v_{K-1}; z_k = x + u + sum_{1<=l<k} v_l (k = 1..K); cost
    sum_{k<K} |z_k|^2 + 3 |z_K|^2 (Q = I, P = 3I, R = 0); constraints |u|_inf <= up,
    |v_k|_inf <= up - ue - eps, A z_k <= b - h_W(A) - eps ||A||_1 with eps = 1e-7 ue.
    """
    eps = 1e-7 * ue
    n = 2 * K
    L = []  # z_k = x + L_k y
    for k in range(1, K + 1):
        Lk = np.zeros((2, n))
        Lk[:, 0:2] = np.eye(2)
        for j in range(1, k):
            Lk[:, 2 * j : 2 * j + 2] = np.eye(2)
        L.append(Lk)
    H = np.zeros((n, n))
    f = np.zeros(n)
    for k, Lk in enumerate(L, start=1):
        w = 3.0 if k == K else 1.0
        H += 2 * w * Lk.T @ Lk
        f += 2 * w * Lk.T @ x
    h = ue * np.abs(A).sum(axis=1) + eps * np.abs(A).sum(axis=1)
    G_rows, g = [], []
    for Lk in L:  # A (x + L y) <= b - h
        G_rows.append(A @ Lk)
        g.append(b - h - A @ x)
    room = up - ue - eps
    for j in range(n):
        e = np.zeros(n)
        e[j] = 1.0
        bound = up if j < 2 else room
        G_rows += [e[None, :], -e[None, :]]
        g += [np.array([bound]), np.array([bound])]
    G = np.vstack(G_rows)
    gv = np.concatenate(g)
    # quadprog: min 1/2 y'Hy - a'y  s.t.  C'y >= c
    y = quadprog.solve_qp(H + 1e-12 * np.eye(n), -f, -G.T, -gv)[0]
    return y[0:2]


def test_box_qp_agrees_with_an_independent_formulation() -> None:
    rng = np.random.default_rng(11)
    for _ in range(40):
        width = rng.uniform(0.5, 2.5)
        A = sector(rng.uniform(0, 2 * math.pi), width)
        lim = limits(1.3, "inf")
        tube = SectorTube(A, lim, TubeSettings(), formulation="first-step", max_laws=0)
        start = math.atan2(A[0, 0], -A[0, 1])
        ang = start + rng.uniform(0.1, 0.9) * width
        x = rng.uniform(3, 80) * np.array([math.cos(ang), math.sin(ang)])
        step = tube.reset(x)
        ref = _independent_first_step(A, np.zeros(2), x, 1.3, 1.0, 10)
        assert np.allclose(step.u, ref, atol=1e-7), (step.u, ref)
