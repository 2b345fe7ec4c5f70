"""The guided egp-tmpc (issue 13): safety projection, re-partition handover, equal speeds.

Every guarantee is checked against an independent computation: the sector is tested with
the support function of ``W`` (the worst evader input, no tolerance), the projection
against a brute-force grid of inputs, Theorem 1 by the closed hull of points drawn in the
closed sectors.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from encircle import NoEGPError, Scenario, capture_time_bound, simulate
from encircle.geometry import hull_margin
from encircle.observation import Observation
from encircle.partition import AnglePartition, heading_partition
from encircle.scenario import Limits, TubeSettings
from encircle.sets import InputSet
from encircle.strategies import EGPTubeMPC
from encircle.strategies.egp_tmpc import intercept_input
from encircle.tube import SectorTube


def _sector(norm: str, up: float) -> tuple[np.ndarray, Limits]:
    rest = (2 * math.pi - 1.4) / 3
    A = AnglePartition(0.5, np.array([1.4, rest, rest, rest])).halfplanes(0)
    lim = Limits(InputSet(up, norm), InputSet(1.0, norm), 5.0)  # type: ignore[arg-type]
    return A, lim


def _worst_next(A: np.ndarray, z: np.ndarray, W: InputSet) -> float:
    """max over w in W of max_i a_i . (z + w): the support function, exact."""
    return float(np.max(A @ z + W.support(A)))


@pytest.mark.parametrize("norm", ["inf", "2"])
@pytest.mark.parametrize("up", [1.1, 1.0])
def test_guided_step_keeps_the_sector_for_every_evader_input(norm: str, up: float) -> None:
    """300 steps of random guidance against the worst-case evader: the state stays in the
    closed sector (A x <= 0 exactly), the input in U, and no step is a solver failure."""
    A, lim = _sector(norm, up)
    tube = SectorTube(A, lim, TubeSettings(), formulation="first-step")
    x = -(A[0] + A[1]) * 40
    tube.reset(x)
    rng = np.random.default_rng(3)
    ext = lim.evader.extreme_points(64)
    for t in range(300):
        g = rng.normal(size=2) * 2.0
        u0, u1, source, failed = tube.guided_xy(float(x[0]), float(x[1]), *g.tolist())
        u = np.array((u0, u1))
        assert not failed and source in ("guided", "held"), (t, source)
        assert lim.pursuer.contains(u)
        # the worst w for the row the state is nearest to (and every extreme w) keep X
        assert _worst_next(A, x + u, lim.evader) <= 0.0
        w = ext[int(np.argmax(ext @ A[int(np.argmax(A @ (x + u)))]))]
        if t % 3 == 2:
            w = ext[rng.integers(len(ext))]
        x = x + u + w
        assert np.all(A @ x <= 0.0)
    assert tube.guided >= 290


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_retargeted_tube_keeps_its_new_sector_for_every_evader_input(norm: str) -> None:
    """A guided-only copy for another sector (the re-partition's handover): it starts
    exactly where a brute-force grid finds an input into the new tightened sector, then
    keeps the state in the new closed sector against the worst evader input; the QP entry
    points refuse, and the counters carry over."""
    from encircle import UsageError

    A, lim = _sector(norm, 1.1)
    tube = SectorTube(A, lim, TubeSettings(), formulation="first-step")
    tube.exact_guided_disk = norm == "2"
    tube.reset(-(A[0] + A[1]) * 40)
    tube.failures = 3
    rest = (2 * math.pi - 1.2) / 3
    A2 = AnglePartition(0.8, np.array([1.2, rest, rest, rest])).halfplanes(0)
    new = tube.retargeted(A2)
    assert new.failures == 3 and tube.A.tolist() == A.tolist()
    _, b2 = new.tightened_state_set()
    full = SectorTube(A2, lim, TubeSettings(), formulation="first-step")
    assert b2.tolist() == full.tightened_state_set()[1].tolist()  # as a tube built for A2
    n = 401
    grid = np.linspace(-1.1, 1.1, n)
    U = np.array(np.meshgrid(grid, grid)).reshape(2, -1).T
    if norm == "2":
        U = U[np.hypot(U[:, 0], U[:, 1]) <= 1.1]
    rng = np.random.default_rng(4)
    starts = 0
    for _ in range(40):
        x = rng.normal(size=2) * 6 + np.array([math.cos(1.4), math.sin(1.4)]) * 8
        fits = np.max((x + U) @ A2.T - b2, axis=1)
        trial = tube.retargeted(A2)
        ok = trial.guided_start(float(x[0]), float(x[1]), 0.0, 0.0)
        # the grid misses F(x) only when F(x) is thinner than a grid step
        if fits.min() <= 0.0:
            assert ok
        if not ok:
            assert fits.min() > -2 * 2.2 / (n - 1)
            continue
        starts += 1
        ext = lim.evader.extreme_points(64)
        for _ in range(30):
            g = rng.normal(size=2) * 2.0
            u0, u1, _, failed = trial.guided_xy(float(x[0]), float(x[1]), *g.tolist())
            u = np.array((u0, u1))
            assert not failed and lim.pursuer.contains(u)
            assert _worst_next(A2, x + u, lim.evader) <= 0.0
            x = x + u + ext[int(np.argmax(ext @ A2[int(np.argmax(A2 @ (x + u)))]))]
            assert np.all(A2 @ x <= 0.0)
    assert starts >= 10
    with pytest.raises(UsageError, match="guided-only"):
        new.reset(np.zeros(2))
    with pytest.raises(UsageError, match="guided-only"):
        new.control_xy(0.0, 0.0)


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_guided_input_is_the_nearest_allowed_input(norm: str) -> None:
    """The projection equals a brute-force search over a fine grid of U (to the grid step)."""
    A, lim = _sector(norm, 1.1)
    tube = SectorTube(A, lim, TubeSettings(), formulation="first-step")
    _, b_bar = tube.tightened_state_set()
    rng = np.random.default_rng(7)
    n = 301
    grid = np.linspace(-1.1, 1.1, n)
    U = np.array(np.meshgrid(grid, grid)).reshape(2, -1).T
    if norm == "2":  # U_in: the regular polygon inscribed in the disk (the tube's stand-in)
        C, d = lim.pursuer.halfplanes_inner(tube.sides)
        U = U[np.all(d >= U @ C.T, axis=1)]
        assert np.all(np.hypot(U[:, 0], U[:, 1]) <= 1.1 + 1e-12)
    for _ in range(5):
        x = -(A[0] + A[1]) * rng.uniform(6, 30) + rng.normal(size=2)
        tube.reset(x)
        g = rng.normal(size=2) * 1.5
        u0, u1, source, _ = tube.guided_xy(float(x[0]), float(x[1]), *g.tolist())
        assert source == "guided"
        ok = np.all((x + U) @ A.T <= b_bar, axis=1)
        assert ok.any()
        brute = float(np.min(np.hypot(*(U[ok] - g).T)))
        got = math.hypot(u0 - g[0], u1 - g[1])
        assert got <= brute + 1e-9
        assert got >= brute - 2 * 2.2 / (n - 1)  # the grid misses by at most ~one step
        assert np.all(A @ (x + np.array((u0, u1))) <= b_bar + 1e-9)


def test_intercept_input_keeps_the_bearing_of_a_straight_runner() -> None:
    """Parallel navigation: if the evader steps by w, x(t+1) is on the ray of x; |u| = u_p."""
    rng = np.random.default_rng(0)
    for box in (False, True):
        for _ in range(200):
            x = rng.normal(size=2) * 30
            w = rng.normal(size=2)
            w = w / (np.max(np.abs(w)) if box else np.hypot(*w)) * rng.uniform(0, 1.0)
            u = np.array(intercept_input(x[0], x[1], w[0], w[1], 1.1, box), dtype=float)
            nu = np.max(np.abs(u)) if box else math.hypot(*u)
            assert nu <= 1.1 * (1 + 1e-12)
            nxt = x + u - w
            cross = x[0] * nxt[1] - x[1] * nxt[0]
            assert abs(cross) <= 1e-9 * np.hypot(*x) ** 2
            assert np.dot(nxt, x) >= 0.0 and np.hypot(*nxt) < np.hypot(*x)


def _random_guardian_angles(rng: np.random.Generator, M: int) -> np.ndarray:
    while True:
        a = np.sort(rng.uniform(0, 2 * math.pi, size=M))
        gaps = np.diff(np.concatenate([a, [a[0] + 2 * math.pi]]))
        if gaps.max() < math.pi - 0.05 and gaps.min() > 0.05:
            return a


def test_heading_partition_is_an_egp_holding_the_heading() -> None:
    """Theorem 1 as its meaning (the origin in the closed hull of any points drawn one per
    closed sector), one guardian per sector, the heading inside sector ``toward``."""
    rng = np.random.default_rng(11)
    found = 0
    for _ in range(10):
        M = int(rng.integers(4, 7))
        a = _random_guardian_angles(rng, M)
        psi = float(rng.uniform(0, 2 * math.pi))
        for k in range(M):
            try:
                part, b = heading_partition(a, psi, k)
            except NoEGPError:  # infeasible for this sector: a result, not an error
                continue
            found += 1
            phi = part.boundaries
            ends = phi + part.widths
            assert np.all(part.widths[:-1] + part.widths[1:] <= math.pi + 1e-9)
            unit = np.column_stack([np.cos(a), np.sin(a)])
            assert np.array_equal(part.sector_of(unit), np.arange(M))
            off = math.remainder(psi - phi[k] - part.widths[k] / 2, 2 * math.pi)
            assert abs(off) <= part.widths[k] / 2 - b + 1e-9
            for _ in range(5):
                th = phi + rng.uniform(0, 1, size=M) * (ends - phi)
                j = int(rng.integers(M))
                th[j] = phi[j]  # a point on its sector's start ray
                pts = np.column_stack([np.cos(th), np.sin(th)]) * rng.uniform(1, 9, (M, 1))
                assert hull_margin(pts, np.zeros(2)) >= -1e-12
    assert found > 10


@pytest.mark.slow
def test_repartition_handover_keeps_every_guardian_in_its_sector() -> None:
    """Online re-partition (``repartition="heading"``): each adopted partition satisfies Theorem 1
    and, from the step after its adoption, holds every guardian in its closed sector."""
    sc = Scenario.paper("2")
    ep = simulate(sc, EGPTubeMPC(repartition="heading", guidance="none"), "dominance", seed=0)
    log = ep.info["partitions"]
    assert len(log) >= 2 and ep.captured and ep.encirclement_kept
    guardians = ep.info["guardians"]
    T = ep.pursuers.shape[0]
    for j, entry in enumerate(log):
        part = AnglePartition(entry["start"], np.array(entry["widths"]))
        assert part.is_encirclement_guaranteed()
        start = entry["t"] + 1
        stop = log[j + 1]["t"] + 1 if j + 1 < len(log) else T
        for m, g in enumerate(guardians):
            rel = ep.pursuers[start:stop, g] - ep.evader[start:stop]
            assert np.all(rel @ part.halfplanes(m).T <= 0.0), (j, m)


@pytest.mark.parametrize(
    ("seed", "ratio", "evader"), [(1, 1.05, "dominance"), (5, 1.5, "widest-gap")]
)
def test_target_repartition_keeps_every_guardian_in_its_sector(
    seed: int, ratio: float, evader: str
) -> None:
    """``repartition="guidance"`` (the disk norm's default): each adopted partition
    satisfies Theorem 1 (the origin in the closed hull of points drawn one per closed
    sector) and, from the step after its adoption, holds every guardian in its closed
    sector exactly; the evader is in the pursuers' closed hull at every step. The starts
    put the evader next to a hull edge (dozens of re-partitions, margins down to 1e-4)."""
    from encircle.experiments.families import sample_scenario

    rng = np.random.default_rng(seed)
    sc = sample_scenario("near-degenerate", rng, n_pursuers=5, speed_ratio=ratio, norm="2")
    strategy = EGPTubeMPC()
    ep = simulate(sc, strategy, evader, seed=0)
    assert strategy.repartition_used == "guidance" and strategy.guidance_used == "blend"
    log = ep.info["partitions"]
    assert len(log) >= 5 and ep.captured and ep.solver_failures == 0
    assert np.all(ep.hull_margin[: ep.capture_step + 1] >= 0.0)
    guardians = ep.info["guardians"]
    T = ep.pursuers.shape[0]
    rng = np.random.default_rng(0)
    for j, entry in enumerate(log):
        part = AnglePartition(entry["start"], np.array(entry["widths"]))
        phi, ends = part.boundaries, part.boundaries + part.widths
        for _ in range(3):
            th = phi + rng.uniform(0, 1, size=phi.size) * (ends - phi)
            k = int(rng.integers(phi.size))
            th[k] = phi[k]  # a point on its sector's start ray
            pts = np.column_stack([np.cos(th), np.sin(th)]) * rng.uniform(1, 9, (phi.size, 1))
            assert hull_margin(pts, np.zeros(2)) >= -1e-12
        start = entry["t"] + 1
        stop = log[j + 1]["t"] + 1 if j + 1 < len(log) else T
        for m, g in enumerate(guardians):
            rel = ep.pursuers[start:stop, g] - ep.evader[start:stop]
            assert np.all(rel @ part.halfplanes(m).T <= 0.0), (j, m)


@pytest.mark.slow
@pytest.mark.parametrize("norm", ["inf", "2"])
def test_equal_speeds_capture_straight_and_widest_gap_runners(norm: str) -> None:
    """u_p = u_e: encirclement at every step (margin >= 0, no tolerance) and capture within
    1.25 x the capture-time lower bound (measured: <= 1.11 x)."""
    sc = Scenario.paper(norm).with_(pursuer_speed=1.0, max_steps=400)  # type: ignore[arg-type]
    bound = capture_time_bound(sc).steps
    for evader in ("straight", "widest-gap"):
        ep = simulate(sc, "egp-tmpc", evader, seed=0)
        assert ep.captured and ep.capture_step is not None, (evader, ep.summary())
        assert ep.capture_step <= 1.25 * bound, (evader, ep.capture_step, bound)
        assert np.all(ep.hull_margin[: ep.capture_step + 1] >= 0.0)
        assert ep.solver_failures == 0


def test_guided_and_unguided_share_the_start() -> None:
    """Guidance changes the inputs, not Algorithm 1: the same EGP and guardians at t = 0."""
    sc = Scenario.paper("2")
    obs = Observation.make(0, sc.evader, sc.pursuers)
    a, b = EGPTubeMPC(), EGPTubeMPC(guidance="none")
    a.reset(obs, sc.limits, np.random.default_rng(0))
    b.reset(obs, sc.limits, np.random.default_rng(0))
    assert a.guardians.tolist() == b.guardians.tolist()
    assert a.guidance_used == "blend" and b.guidance_used == "none"
    assert a.repartition_used == "guidance" and b.repartition_used == "none"
