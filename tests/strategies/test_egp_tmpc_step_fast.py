"""The per-step shortcuts of ``egp-tmpc`` against independent computations, bit for bit.

* :func:`encircle.strategies.egp_tmpc._blend` (the ``"blend"`` guidance on floats) against
  the array form it replaces (``np.hypot``/``np.maximum``/``np.minimum`` on the columns);
* the disk norm's guided team step (:meth:`EGPTubeMPC.act` with ``"blend"`` guidance and
  ``"guidance"`` re-partitions, whose guardians' angles are computed only past the exit
  for held targets) against the same step assembled on arrays;
* the guided step's early answer (:meth:`SectorTube._guided_disk` returns a feasible target
  at once) against the full KKT enumeration without the shortcut, and against the
  target itself wherever it is feasible.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

import encircle
from encircle.observation import Observation
from encircle.partition import AnglePartition
from encircle.scenario import Limits, TubeSettings
from encircle.sets import InputSet
from encircle.strategies.egp_tmpc import EGPTubeMPC, _blend, intercept_input
from encircle.tube import SectorTube
from encircle.tube.controller import _line_crossings


def _blend_arrays(u: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """The array form of the blend: unit bisector of ``u`` and ``uv`` at the shorter length."""
    u = u.copy()
    a = u / np.maximum(np.hypot(u[:, 0], u[:, 1]), 1e-300)[:, None]
    b = uv / np.maximum(np.hypot(uv[:, 0], uv[:, 1]), 1e-300)[:, None]
    d = a + b
    nd = np.hypot(d[:, 0], d[:, 1])
    full = np.minimum(np.hypot(u[:, 0], u[:, 1]), np.hypot(uv[:, 0], uv[:, 1]))
    ok = nd > 1e-9
    u[ok] = d[ok] / nd[ok, None] * full[ok, None]
    return u


def test_blend_matches_the_array_form_bit_for_bit() -> None:
    rng = np.random.default_rng(5)
    for n in (4, 5, 6, 9, 17):
        for _ in range(300):
            u = rng.normal(size=(n, 2)) * rng.choice([1e-6, 1.0, 1.3, 1e3], size=(n, 1))
            uv = rng.normal(size=(n, 2)) * rng.choice([1e-6, 1.0, 1.3, 1e3], size=(n, 1))
            # the corner cases: a zero input, opposite directions (bisector ~ 0), equal rows
            u[0] = 0.0
            uv[1] = -u[1] * 2.0
            uv[2] = u[2]
            got = np.array(_blend([tuple(r) for r in u.tolist()], uv), dtype=float)
            want = _blend_arrays(u, uv)
            assert got.tobytes() == want.tobytes()


@pytest.mark.parametrize("evader", ["widest-gap", "straight"])
def test_guided_team_step_matches_the_array_form(evader: str) -> None:
    sc = encircle.Scenario.paper("2")
    ep = encircle.simulate(sc, "egp-tmpc", evader, seed=0)
    strat = EGPTubeMPC()
    P, E = ep.pursuers, ep.evader
    strat.reset(Observation.make(0, E[0], P[0]), sc.limits, np.random.default_rng(0))
    assert strat.guidance_used == "blend" and strat.repartition_used == "guidance"
    r = float(sc.limits.pursuer.radius)
    for t in range(len(ep.pursuer_inputs)):
        obs = Observation.make(t, E[t], P[t])
        # the step assembled on arrays, on a copy of the strategy in the same state
        ref = copy.deepcopy(strat)
        hist = [*ref._history, (E[t][0], E[t][1])][-6:]
        k = len(hist) - 1
        w = ((E[t] - np.array(hist[0])) / k) if k else np.zeros(2)
        want = np.array(
            [intercept_input(*(P[t][i] - E[t]), w[0], w[1], r, False) for i in range(len(P[t]))]
        )
        rel = Observation(t, np.zeros(2), (P[t] - E[t]) / ref._unit)
        want = _blend_arrays(want, ref._voronoi.act(rel) * ref._unit)
        ref._repartition_to(obs, want)
        for tube, i in zip(ref.tubes, ref._guardian_list, strict=True):
            x = (P[t][i] - E[t]) / ref._unit
            g = want[i] / ref._unit
            u0, u1, _, _ = tube.guided_xy(x[0], x[1], g[0], g[1])
            want[i] = (u0 * ref._unit, u1 * ref._unit)
        u = strat.act(obs)
        assert u.dtype == np.float64 and u.shape == P[t].shape
        assert u.tobytes() == want.tobytes()


def _disk_tube(start: float, width: float) -> SectorTube:
    rest = (2 * math.pi - width) / 3
    A = AnglePartition(start, np.array([width, rest, rest, rest])).halfplanes(0)
    lim = Limits(InputSet(1.3, "2"), InputSet(1.0, "2"), 1.0)
    tube = SectorTube(A, lim, TubeSettings(), formulation="first-step")
    tube.exact_guided_disk = True
    return tube


def _enumeration(
    tube: SectorTube, x0: float, x1: float, c0: float, c1: float, held: bool
) -> tuple[float, float] | None:
    """The KKT enumeration of the guided disk step with every candidate formed."""
    A, b = tube.A, tube._b_x
    r = tube._u_radius
    rows = [(float(A[j, 0]), float(A[j, 1]), float(b[j])) for j in range(A.shape[0])]
    cands = [(c0, c1)]
    q0, q1 = c0 - x0, c1 - x1
    nq = math.hypot(q0, q1)
    if nq > r:
        cands.append((x0 + q0 * (r / nq), x1 + q1 * (r / nq)))
    for a0, a1, bj in rows:
        nn = a0 * a0 + a1 * a1
        p00, p01 = bj * a0 / nn, bj * a1 / nn
        t = (bj - (a0 * c0 + a1 * c1)) / nn
        cands.append((c0 + t * a0, c1 + t * a1))
        d0, d1 = -a1, a0
        s0, s1 = p00 - x0, p01 - x1
        B = s0 * d0 + s1 * d1
        C = s0 * s0 + s1 * s1 - r * r
        disc = B * B - nn * C
        if disc >= -1e-12 * (B * B + abs(nn * C)):
            sq = math.sqrt(max(disc, 0.0))
            for tt in ((-B - sq) / nn, (-B + sq) / nn):
                cands.append((p00 + tt * d0, p01 + tt * d1))
    cands.extend(_line_crossings(rows))
    if held:
        cands.append((float(tube._head[0]), float(tube._head[1])))
    tol = 1e-12 * max(1.0, math.hypot(x0, x1), r)
    best, best_n = None, math.inf
    for z0, z1 in cands:
        if math.hypot(z0 - x0, z1 - x1) > r + tol:
            continue
        if any(a0 * z0 + a1 * z1 > bj + tol for a0, a1, bj in rows):
            continue
        n2 = (z0 - c0) ** 2 + (z1 - c1) ** 2
        if n2 < best_n:
            best_n, best = n2, (z0, z1)
    return best


def test_guided_disk_early_answer_matches_the_full_enumeration() -> None:
    rng = np.random.default_rng(11)
    tube = _disk_tube(0.4, 1.3)
    mid = 0.4 + 1.3 / 2
    tube.reset(np.array([math.cos(mid), math.sin(mid)]) * 20)
    A, b = tube.tightened_state_set()
    feasible = 0
    for _ in range(3000):
        x = np.array([math.cos(mid), math.sin(mid)]) * rng.uniform(0.5, 30) + rng.normal(size=2)
        g = rng.normal(size=2) * rng.choice([0.3, 1.0, 2.0])
        x0, x1 = float(x[0]), float(x[1])
        c0, c1 = x0 + float(g[0]), x1 + float(g[1])
        for held in (True, False):
            got = tube._guided_disk(x0, x1, c0, c1, held=held)
            assert got == _enumeration(tube, x0, x1, c0, c1, held)
        c = np.array([c0, c1])
        if np.all(A @ c <= b) and math.hypot(c0 - x0, c1 - x1) <= 1.3:
            # a feasible target is its own projection, exactly
            assert tube._guided_disk(x0, x1, c0, c1, held=True) == (c0, c1)
            feasible += 1
    assert 200 < feasible < 5800
