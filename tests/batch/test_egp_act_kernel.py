"""The compiled egp-tmpc hit path (:mod:`encircle._kernels.egp`) equals the numpy one, bit for bit.

First the guardians' step of ``_EGPTubeMPC.act`` on random stacked laws (thousands of
tubes; NaN and infinite states, states on the domain's bounds, certificate rows exactly
zero at the state, disk and box tubes, both plan kinds, inputs on and beyond the clip
bounds), played for a few steps under both backends by two identical objects whose tubes
record their ``control_xy`` calls and may switch to a law with more rows: the inputs and
the pending arrays compared byte for byte, and the misses (the tubes asked, in order, with
their states). Then whole batches of paper-family starts, both norms, three evaders: the
episodes under both backends byte for byte, and equal to :func:`encircle.simulate`'s.
"""

from __future__ import annotations

import copy
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import encircle
from encircle import kernels
from encircle.batch import simulate_batch
from encircle.batch.strategies import _EGPTubeMPC
from encircle.experiments.families import sample_scenario

pytestmark = pytest.mark.skipif(not kernels.available(), reason="Numba is not installed")


class _Tube:
    """A tube whose ``control_xy`` is logged; it may then switch to a longer certificate."""

    def __init__(self, g: int, log: list[tuple[int, bytes]], law: Any, rng_seed: int) -> None:
        self.g = g
        self.log = log
        self._laws = law
        self._inject_failures = False
        self._pending: Any = None
        self._plan_x: Any = None
        self._head: Any = None
        self._seed = rng_seed
        self._calls = 0

    def control_xy(self, x0: float, x1: float) -> tuple[float, float, Any, Any]:
        self.log.append((self.g, np.array([x0, x1]).tobytes()))
        self._calls += 1
        rng = np.random.default_rng((self._seed, self.g, self._calls))
        if rng.random() < 0.5:  # a new current law, often with more rows than any before
            k = int(rng.integers(1, 9))
            rows = np.zeros((k, 3))
            rows[:, :2] = rng.integers(-2, 3, (k, 2))
            rows[:, 2] = -(rows[:, 0] * x0 + rows[:, 1] * x1) if np.isfinite(x0 + x1) else -1
            rows[:, 2] -= rng.integers(0, 2, k)  # some rows exactly zero at the state
            head = rng.normal(size=(int(rng.integers(2, 5)), 3))
            self._laws._laws.append(SimpleNamespace(rows=rows, P=rows, head_rows=head))
            self._laws.heads.append(head)
            self._laws._last = len(self._laws._laws) - 1
        else:
            self._laws._last = -1
        return 0.25 * self.g, x0 - x1, None, None


def _dyadic(rng: np.random.Generator, size: Any) -> np.ndarray:
    out: np.ndarray = rng.integers(-64, 65, size) / 16.0
    return out


def _objects(seed: int, B: int = 300, N: int = 5) -> tuple[Any, Any]:
    """Two identical ``_EGPTubeMPC`` objects set up as ``_freeze`` would leave them."""
    rng = np.random.default_rng(seed)
    obj: Any = object.__new__(_EGPTubeMPC)
    obj.name, obj.B = "egp-tmpc", B
    obj.c = SimpleNamespace(u_radius=rng.uniform(0.5, 2.0, B), box=rng.random(B) < 0.5)
    obj._scalar = np.zeros(B, dtype=bool)
    obj.strategies = [None] * B
    obj._frozen = True
    T_ep: list[int] = []
    T_i: list[int] = []
    C_ep: list[int] = []
    C_i: list[int] = []
    for b in range(B):
        n_g = int(rng.integers(2, N + 1))
        for i in range(N):
            (T_ep if i < n_g else C_ep).append(b)
            (T_i if i < n_g else C_i).append(i)
    obj._T_ep, obj._T_i = np.array(T_ep, dtype=np.intp), np.array(T_i, dtype=np.intp)
    obj._C_ep, obj._C_i = np.array(C_ep, dtype=np.intp), np.array(C_i, dtype=np.intp)
    G = len(T_ep)
    R = 4
    obj._R = R
    obj._ok = rng.random(G) < 0.9
    obj._elig = obj._ok & (rng.random(G) < 0.9)
    obj._z_only = rng.random(G) < 0.5
    obj._disk = rng.random(G) < 0.5
    obj._ur = np.where(rng.random(G) < 0.5, 1.0, rng.uniform(0.1, 3.0, G))
    obj._domain = np.where(rng.random(G) < 0.5, 4.0, rng.uniform(0.5, 6.0, G))
    obj._rows = np.zeros((G, R, 3))
    obj._rows[:, :, 2] = -1.0
    obj._heads = np.zeros((G, 4, 3))
    obj._hw = rng.integers(2, 5, G).astype(np.intp)
    obj._cur = np.zeros(G, dtype=np.intp)
    obj._pend = np.zeros(G, dtype=np.int64)
    obj._px0, obj._px1, obj._ph = np.zeros(G), np.zeros(G), np.zeros((G, 4))
    obj._miss_g, obj._mx0, obj._mx1 = np.zeros(G, dtype=np.intp), np.zeros(G), np.zeros(G)
    for g in range(G):
        k = int(rng.integers(1, R + 1))
        obj._rows[g, :k, :2] = rng.integers(-2, 3, (k, 2))
        obj._rows[g, :k, 2] = rng.choice([-8.0, -4.0, -1.0, 0.0, 1.0, 4.0], k)
        hw = int(obj._hw[g])
        obj._heads[g, :hw] = rng.normal(size=(hw, 3))
        if rng.random() < 0.2:  # u = (0 + x0 + r) - x0 = r, on the box's bound
            obj._heads[g, :2] = [[1.0, 0.0, obj._ur[g]], [0.0, 1.0, -obj._ur[g]]]
        elif rng.random() < 0.2:  # a large input: clipped or scaled
            obj._heads[g, :, 2] *= 100.0
    log: list[tuple[int, bytes]] = []
    obj._log = log
    obj._tubes = [
        _Tube(g, log, SimpleNamespace(hits=0, _last=-1, _laws=[], heads=[], domain=4.0), seed)
        for g in range(G)
    ]
    other = copy.deepcopy(obj)
    for tube in other._tubes:  # (deepcopy shares the one log among the copy's tubes)
        assert tube.log is other._log
    return obj, other


def _states(rng: np.random.Generator, obj: Any, N: int = 5) -> tuple[Any, Any, Any]:
    """Active episodes and their states, degenerate ones included."""
    idx = np.flatnonzero(rng.random(obj.B) < 0.8).astype(np.intp)
    n = idx.size
    E = _dyadic(rng, (n, 2))
    P = E[:, None, :] + _dyadic(rng, (n, N, 2))
    row = np.full(obj.B, -1, dtype=np.intp)
    row[idx] = np.arange(n)
    for g in np.flatnonzero(row[obj._T_ep] >= 0).tolist():
        r, i = row[obj._T_ep[g]], obj._T_i[g]
        d = obj._domain[g]
        p = rng.random()
        if p < 0.05:
            P[r, i, int(rng.integers(2))] = np.nan
        elif p < 0.1:
            P[r, i, int(rng.integers(2))] = rng.choice([np.inf, -np.inf])
        elif p < 0.2:  # on the domain's bounds (exactly, d being dyadic or not)
            P[r, i] = E[r] + rng.choice([-d, d], 2)
        elif p < 0.25:
            P[r, i] = E[r] + rng.choice([-d, d]) * (1 + 1e-16 * rng.choice([-1, 1]))
        elif p < 0.4:  # every row of the certificate exactly zero at the state
            x = P[r, i] - E[r]
            k = obj._rows[g, :, 2] != -1.0
            obj._rows[g, k, 2] = -(obj._rows[g, k, 0] * x[0] + obj._rows[g, k, 1] * x[1])
    if n:
        E[int(rng.integers(n))] = np.nan
    return np.zeros(n, dtype=np.intp), idx, (E, P)


def _pending(obj: Any) -> list[bytes]:
    return [a.tobytes() for a in (obj._pend, obj._px0, obj._px1, obj._ph, obj._rows, obj._elig)]


@pytest.mark.parametrize("seed", range(6))
def test_the_kernel_step_equals_the_numpy_step(seed: int) -> None:
    ref, fast = _objects(seed)
    rng = np.random.default_rng(1000 + seed)
    hits = 0
    for _ in range(4):
        t, idx, (E, P) = _states(rng, ref)
        state = copy.deepcopy(ref._rows), copy.deepcopy(ref._elig)
        with kernels.use("python"), np.errstate(all="ignore"):  # (inf * 0 in the rows)
            u_ref, _ = ref.act(t, idx, E.copy(), P.copy())
        # the same certificates at this state (a copy would differ only by _states' edits)
        assert fast._rows.shape == state[0].shape
        fast._rows[...] = state[0]
        fast._elig[...] = state[1]
        n_log = len(fast._log)
        with kernels.use("numba"):
            u_fast, _ = fast.act(t, idx, E.copy(), P.copy())
        assert u_fast.shape == u_ref.shape and u_fast.tobytes() == u_ref.tobytes()
        assert fast._log == ref._log  # the misses, in order, with their states
        assert _pending(fast) == _pending(ref)
        live = int(np.count_nonzero(np.isin(ref._T_ep, idx)))
        hits += live - (len(fast._log) - n_log)
        for a, b in zip(ref._tubes, fast._tubes, strict=True):
            assert (a._laws.hits, a._pending, a._plan_x, a._head) == (
                b._laws.hits,
                b._pending,
                b._plan_x,
                b._head,
            )
    assert hits > 500 and len(ref._log) > 500  # both paths well exercised
    assert ref._R > 4  # a law with more rows grew the stacked certificates


def test_clip_bounds_nan_and_inf_directly() -> None:
    # one tube per case, against values worked out by hand
    egp = kernels.load("egp")
    cases = [  # (x0, x1, disk, z_only, radius, head rows) -> expected (hit, u0, u1)
        (0.5, 0.25, False, True, 1.0, [[1, 0, 1.0], [0, 1, -1.0]], (True, 1.0, -1.0)),
        (0.5, 0.25, False, True, 1.0, [[1, 0, 3.0], [0, 1, -3.0]], (True, 1.0, -1.0)),
        (0.0, 0.0, True, True, 1.0, [[0, 0, 3.0], [0, 0, 4.0]], (True, 3 * 0.2, 4 * 0.2)),
        (
            0.0,
            0.0,
            True,
            False,
            5.0,
            [[0, 0, 1.0], [0, 0, 1.0], [0, 0, 2.0], [0, 0, 3.0]],
            (True, 3.0, 4.0),
        ),
        (np.nan, 0.0, False, True, 1.0, [[0, 0, 0.0], [0, 0, 0.0]], (False, 0, 0)),
        (np.inf, 0.0, False, True, 1.0, [[0, 0, 0.0], [0, 0, 0.0]], (False, 0, 0)),
        (4.0, -4.0, False, True, 1.0, [[0, 0, 0.0], [0, 0, 0.0]], (True, -1.0, 1.0)),
        (4.5, 0.0, False, True, 1.0, [[0, 0, 0.0], [0, 0, 0.0]], (False, 0, 0)),
        # a head of -0.0: u = (0.0 + -0.0) - 0.0 = +0.0 (not -0.0 - 0.0 = -0.0)
        (0.0, 0.0, False, True, 1.0, [[-1, -1, -0.0], [-1, -1, -0.0]], (True, 0.0, 0.0)),
        (0.0, 0.0, True, False, 1.0, [[-1, -1, -0.0]] * 4, (True, -0.0, -0.0)),
    ]
    G = len(cases)
    heads = np.zeros((G, 4, 3))
    P = np.zeros((G, 1, 2))
    for g, (x0, x1, *_rest, hd, _) in enumerate(cases):
        heads[g, : len(hd)] = hd
        P[g, 0] = x0, x1
    rows = np.zeros((G, 2, 3))
    rows[:, :, 2] = -1.0
    rows[0, 0] = (2.0, 0.0, -1.0)  # exactly zero at the state: certifies
    out = np.zeros((G, 1, 2))
    pend = np.zeros(G, dtype=np.int64)
    miss = np.zeros(G, dtype=np.intp)
    m = egp.guardian_hits(
        np.arange(G, dtype=np.intp),
        np.arange(G, dtype=np.intp),
        np.zeros(G, dtype=np.intp),
        np.zeros((G, 2)),
        P,
        np.ones(G, dtype=bool),
        np.full(G, 4.0),
        rows,
        heads,
        np.array([c[3] for c in cases]),
        np.array([c[2] for c in cases]),
        np.array([c[4] for c in cases]),
        out,
        pend,
        np.zeros(G),
        np.zeros(G),
        np.zeros((G, 4)),
        miss,
        np.zeros(G),
        np.zeros(G),
    )
    want_miss = [g for g, c in enumerate(cases) if not c[6][0]]
    assert miss[:m].tolist() == want_miss
    for g, c in enumerate(cases):
        hit, u0, u1 = c[6]
        assert pend[g] == int(hit)
        if hit:
            assert out[g, 0].tobytes() == np.array([u0, u1]).tobytes(), g


# -- whole batches ------------------------------------------------------------------------
def _starts(strategy: str, norm: str, count: int = 6) -> list[encircle.Scenario]:
    rng = np.random.default_rng(2021 if norm == "inf" else 2022)
    out: list[encircle.Scenario] = []
    while len(out) < count:
        sc = sample_scenario("uniform", rng, n_pursuers=5, norm=norm).with_(max_steps=60)
        try:
            encircle.simulate(sc, strategy, "straight", seed=0, max_steps=1)
        except encircle.EncircleError:
            continue
        out.append(sc)
    return out


_FIELDS = ("pursuers", "evader", "pursuer_inputs", "evader_inputs")


@pytest.mark.parametrize("strategy", ["egp-tmpc", "egp-tmpc-paper"])
@pytest.mark.parametrize("norm", ["inf", "2"])
def test_batches_are_the_same_under_both_backends(
    strategy: str, norm: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    starts = _starts(strategy, norm)
    egp = kernels.load("egp")
    real = egp.guardian_hits
    calls = {"hits": 0}

    def counting(*args: Any) -> int:
        m = real(*args)
        live = int(np.count_nonzero(args[0][args[1]] >= 0))
        calls["hits"] += live - int(m)
        return int(m)

    monkeypatch.setattr(egp, "guardian_hits", counting)
    for k, evader in enumerate(["straight", "widest-gap", "zigzag"]):
        seeds = [7 * k + i for i in range(len(starts))]
        with kernels.use("numba"):
            fast = simulate_batch(starts, strategy, evader, seeds)
        with kernels.use("python"):
            ref = simulate_batch(starts, strategy, evader, seeds)
        for sc, seed, a, b in zip(starts, seeds, fast, ref, strict=True):
            single = encircle.simulate(sc, strategy, evader, seed=seed)
            for name in _FIELDS:
                x, y, z = getattr(a, name), getattr(b, name), getattr(single, name)
                assert x.shape == y.shape == z.shape, name
                assert x.tobytes() == y.tobytes() == z.tobytes(), name
            assert (a.captured, a.capture_step, a.solver_failures) == (
                b.captured,
                b.capture_step,
                b.solver_failures,
            )
    if strategy == "egp-tmpc" and norm == "2":  # a guidance law: each episode's own act
        assert calls["hits"] == 0
    else:
        assert calls["hits"] > 100  # the compiled path answered many guardians
