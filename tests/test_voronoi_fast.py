"""The shortcuts of the Voronoi baseline's step against independent computations, bit for bit.

* :func:`encircle.voronoi_cells._cell_parts_flat` clips the box by a shortcut (one run of
  outside vertices: no per-vertex loop, only the merge tests next to the two new vertices)
  and skips edge-length tests the clipping already made; here every cell, before and after
  the canonical rotation, is compared with a textbook computation written independently:
  Sutherland-Hodgman emitting every vertex, then a separate pass removing short edges, and
  the shared edges by the general rule (owned edges plus edges with both ends on the line).
* :meth:`encircle.sets.InputSet.toward_flat` scales a box-norm offset by ``r`` directly
  (the factor ``r / max(|u0|, |u1|)`` is exactly ``r``): compared with the array formula.
* :meth:`VoronoiPartition.act` against the targets of the reference cell and the array
  formula of the input.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from tests.references import Vertex, clip

import encircle
from encircle import voronoi_cells as vc
from encircle.geometry import GEOM_RTOL, angles
from encircle.sets import InputSet
from encircle.strategies.voronoi import VoronoiPartition
from encircle.voronoi_cells import BOUNDARY, ON_EVADER_TOLS, SUBTRACTION_ULPS, evader_cell


def textbook_parts(e: np.ndarray, P: np.ndarray, b: float):  # type: ignore[no-untyped-def]
    """``(vertices, owners, shared)`` in the evader-centred frame, clipping order."""
    rel = (P - e).tolist()
    absolute = max(float(np.abs(e).max()), float(np.abs(P).max()))
    local = max(1.0, b, float(np.abs(P - e).max()))
    tol = GEOM_RTOL * local + SUBTRACTION_ULPS * float(np.finfo(float).eps) * absolute
    lines: list[tuple[float, float, float] | None] = []
    for dx, dy in rel:
        d = math.hypot(dx, dy)
        lines.append(None if d <= ON_EVADER_TOLS * tol else (dx / d, dy / d, 0.5 * d))
    poly: list[Vertex] = [
        (b, -b, BOUNDARY),
        (b, b, BOUNDARY),
        (-b, b, BOUNDARY),
        (-b, -b, BOUNDARY),
    ]
    for i, line in enumerate(lines):
        if line is not None:
            poly = clip(poly, *line, i, tol)
    K = len(poly)
    owners = [o for _, _, o in poly]
    nxt = [poly[(k + 1) % K] for k in range(K)]
    long = [math.hypot(q[0] - v[0], q[1] - v[1]) > tol for v, q in zip(poly, nxt, strict=True)]
    shared: list[tuple[float, float, float, float] | None] = [None] * len(rel)
    for i, line in enumerate(lines):
        if line is None:
            continue
        ax, ay, c = line
        on = [abs(ax * x + ay * y - c) <= tol for x, y, _ in poly]
        edges = [k for k in range(K) if owners[k] == i or (on[k] and on[(k + 1) % K] and long[k])]
        if not edges:
            continue
        ends = [poly[k][:2] for k in edges] + [nxt[k][:2] for k in edges]
        along = [ay * -x + ax * y for x, y in ends]
        lo = ends[min(range(len(ends)), key=along.__getitem__)]
        hi = ends[max(range(len(ends)), key=along.__getitem__)]
        shared[i] = (lo[0], lo[1], hi[0], hi[1])
        for k in edges:
            if owners[k] == BOUNDARY:
                owners[k] = i
    return poly, owners, shared


def _states(seed: int, count: int):  # type: ignore[no-untyped-def]
    """Random and adversarial ``(e, P, b)``."""
    rng = np.random.default_rng(seed)
    for it in range(count):
        kind = it % 9
        n = int(rng.integers(1, 9))
        scale = 10.0 ** rng.uniform(-1, 3) if it % 11 else 10.0 ** rng.uniform(-10, 10)
        e = rng.normal(size=2) * (10.0 ** rng.uniform(0, 12) if it % 7 == 0 else 10.0)
        if kind == 0:  # encircled, 5-8 pursuers
            n = int(rng.integers(5, 9))
            ang = np.sort(rng.uniform(0, 2 * np.pi, n))
            P = e + scale * np.c_[np.cos(ang), np.sin(ang)] * rng.uniform(0.5, 1.5, (n, 1))
        elif kind == 1:  # the evader outside the hull: the box clips the cell
            P = e + scale * rng.uniform(0.5, 2.0, (n, 2))
        elif kind == 2:  # lattice: coincident, collinear, cocircular, on the evader
            P = e + scale * rng.integers(-2, 3, (n, 2)).astype(float)
        elif kind == 3:  # coincident pursuers
            P = e + scale * rng.normal(size=(n, 2))
            P[rng.integers(0, n, n)] = P[rng.integers(0, n, n)]
        elif kind == 4:  # collinear
            d = rng.normal(size=2)
            P = e + scale * np.outer(rng.normal(size=n), d)
        elif kind == 5:  # pursuers (nearly) on the evader
            P = e + scale * rng.normal(size=(n, 2)) * 10.0 ** rng.integers(-12, 1, (n, 1))
        elif kind == 6:  # pursuers at (or next to) the evader's mirror images: box sides
            m = min(n, 5)
            mirror = np.array([[2, 0], [-2, 0], [0, 2], [0, -2], [2, 2]], float)[:m]
            P = e + scale * mirror * (1 + rng.integers(-1, 2, (m, 1)) * 1e-12)
            yield e, P, float(scale)
            continue
        elif kind == 7:  # thin wedges at the tolerance
            t = rng.normal()
            w = np.array([0.0, 1e-9, -1e-9, np.pi])[: min(n, 4)] * rng.uniform(0, 3)
            P = e + scale * np.c_[np.cos(t + w), np.sin(t + w)]
        else:
            P = e + scale * rng.normal(size=(n, 2))
        b = 150.0 if rng.random() < 0.3 else float(scale * 10.0 ** rng.uniform(-1.5, 1.5))
        yield e, np.asarray(P, float).reshape(-1, 2), b


def _paper_states() -> list[tuple[np.ndarray, np.ndarray]]:
    seen: list[tuple[np.ndarray, np.ndarray]] = []
    act = VoronoiPartition.act

    def spy(self, observation):  # type: ignore[no-untyped-def]
        seen.append((observation.evader.copy(), observation.pursuers.copy()))
        return act(self, observation)

    VoronoiPartition.act = spy  # type: ignore[method-assign]
    try:
        encircle.simulate(encircle.Scenario.paper("inf"), "voronoi", "straight", seed=0)
    finally:
        VoronoiPartition.act = act  # type: ignore[method-assign]
    return seen


def _assert_parts(e: np.ndarray, P: np.ndarray, b: float) -> None:
    poly, owners, shared = textbook_parts(e, P, b)
    got = vc._cell_parts(e, P, b)
    assert pickle.dumps(got[4:]) == pickle.dumps((poly, owners, shared))
    # and the cell after the canonical rotation, NaN where NaN
    cell = evader_cell(e, P, b)
    V = np.array([(x, y) for x, y, _ in poly])
    start = int(np.argmin(angles(V)))
    assert (np.roll(V, -start, axis=0) + e).tobytes() == cell.vertices.tobytes()
    assert np.roll(np.array(owners, dtype=np.intp), -start).tobytes() == cell.owners.tobytes()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cells_match_the_textbook_clipping(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = [0]
    clip = vc._clip

    def counted(*args):  # type: ignore[no-untyped-def]
        calls[0] += 1
        return clip(*args)

    monkeypatch.setattr(vc, "_clip", counted)
    for e, P, b in _states(seed, 1500):
        _assert_parts(e, P, b)
    assert calls[0] > 0  # the general clipping ran too (degenerate states)


def test_paper_episode_cells_take_the_shortcut(monkeypatch: pytest.MonkeyPatch) -> None:
    states = _paper_states()
    assert len(states) == 78
    monkeypatch.setattr(vc, "_clip", None)  # the shortcut only: _clip is never called
    for e, P in states:
        _assert_parts(e, P, 150.0)
    # perturbed by a few ulps up to ~the tolerance (near-ties of the merge tests)
    rng = np.random.default_rng(5)
    monkeypatch.undo()
    for k in range(800):
        e, P = states[k % len(states)]
        amp = 10.0 ** rng.uniform(-16, -7)
        _assert_parts(e, P * (1 + amp * rng.normal(size=P.shape)), 150.0)


def test_tips_cut_within_the_tolerance(monkeypatch: pytest.MonkeyPatch) -> None:
    # a sharp corner of the cell (two nearly parallel bisectors) cut by a third bisector a
    # little more than the tolerance from the tip: the two new vertices are closer than
    # the tolerance, so the clipping merges them (the shortcut hands over to _clip)
    calls = [0]
    clip = vc._clip

    def counted(*args):  # type: ignore[no-untyped-def]
        calls[0] += 1
        return clip(*args)

    monkeypatch.setattr(vc, "_clip", counted)
    tol = GEOM_RTOL * 150.0
    for phi in np.linspace(0.0, 2.0 * np.pi, 13)[:-1]:
        R = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
        for H in (3.0, 10.0):
            for k in range(0, 40, 3):
                X = 1.0 + H * H - tol * (0.5 + k / 8)
                for P in (
                    [[2, 2 * H], [2, -2 * H], [2 * X, 0]],
                    [[2, -2 * H], [2 * X, 0], [2, 2 * H]],
                ):
                    _assert_parts(np.zeros(2), np.array(P, float) @ R.T, 150.0)
    assert calls[0] > 0


def _toward_array(r: float, d: np.ndarray) -> np.ndarray:
    """The box projection of the array path: u = d / max|d|, scaled by r / max|u|."""
    m = np.max(np.abs(d), axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = d / m
        full = u * (r / np.max(np.abs(u), axis=-1, keepdims=True))
    return np.where(m <= r, d, full)


def test_box_toward_flat_matches_the_array_formula() -> None:
    rng = np.random.default_rng(3)
    for _ in range(300):
        r = float(rng.choice([0.0, 1.0, 0.1, 3.7, 1e-300, 1e300]))
        d = rng.normal(size=(int(rng.integers(1, 9)), 2)) * 10.0 ** rng.uniform(-310, 300)
        tie = rng.random(len(d)) < 0.3  # |x| == |y|: either coordinate is the maximum
        d[tie, 1] = d[tie, 0] * rng.choice([-1.0, 1.0], int(tie.sum()))
        got = np.array(InputSet(r, "inf").toward_flat(d.ravel().tolist())).reshape(-1, 2)
        assert got.tobytes() == _toward_array(r, d).tobytes()
    ties = np.array([[2.0, 2.0], [-2.0, 2.0], [5e-324, -5e-324], [3.0, -3.0], [0.0, -7.0]])
    got = np.array(InputSet(1.0, "inf").toward_flat(ties.ravel().tolist())).reshape(-1, 2)
    assert got.tobytes() == _toward_array(1.0, ties).tobytes()


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_act_matches_the_reference_targets(norm: str) -> None:
    sc = encircle.Scenario.paper(norm)  # type: ignore[arg-type]
    states = _paper_states()
    rng = np.random.default_rng(11)
    extra = [(e, P) for e, P, b in _states(4, 600) if b == 150.0]
    strategy = VoronoiPartition()
    obs = encircle.Observation(0, states[0][0], states[0][1])
    strategy.reset(obs, sc.limits, rng)
    U = sc.limits.pursuer
    for e, P in states + extra:
        u = strategy.act(encircle.Observation(0, e, P))
        shared = textbook_parts(e, P, 150.0)[2]
        targets = np.array(
            [
                (e[0], e[1])
                if edge is None
                else (
                    0.5 * ((edge[0] + e[0]) + (edge[2] + e[0])),
                    0.5 * ((edge[1] + e[1]) + (edge[3] + e[1])),
                )
                for edge in shared
            ]
        )
        d = targets - P
        if norm == "inf":
            want = _toward_array(U.radius, d)
        else:
            n = np.hypot(d[:, 0], d[:, 1])[:, None]
            want = np.where(n <= U.radius, d, U.full_speed(d))
        assert u.tobytes() == want.tobytes()
