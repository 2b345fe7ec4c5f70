"""``guardian_rule="farthest"``: Algorithm 2's guardian of each sector, re-picked every step.

Algorithm 2 of the paper: "Pursuer farthest from the origin in P_i get its control by
solving Q_i; other pursuers in P_i use Direct Charge method", inside its loop. The checks
below recompute, independently of the strategy, which pursuer that rule names (the sector
of each pursuer from the partition's boundary angles with ``math.atan2``, the farthest by
``math.hypot``), and the hull margin of every state with SciPy's convex hull.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from encircle import Scenario, simulate, simulate_batch
from encircle.errors import ValidationError
from encircle.experiments.families import FAMILIES, sample_scenario
from encircle.export._scene import scene_of
from encircle.metrics import guardians_by_frame, polygon_margins
from encircle.observation import Observation
from encircle.strategies import make_strategy


def _sector(boundaries: list[float], x: float, y: float) -> int:
    """The sector of ``(x, y)``: rays ``phi_0 < ... < phi_{M-1}``, sector ``m`` from ray
    ``m`` to ray ``m + 1`` (half-open: a point on ray ``m`` is in sector ``m``)."""
    b0 = boundaries[0]
    rel = (math.atan2(y, x) - b0) % (2.0 * math.pi)
    ends = [b - b0 for b in boundaries[1:]] + [2.0 * math.pi]
    for m, end in enumerate(ends):
        if rel < end:
            return m
    return len(ends) - 1


def _farthest(boundaries: list[float], rel: np.ndarray, m: int, exclude: set[int]) -> int:
    best, best_d = -1, -1.0
    for j, (x, y) in enumerate(rel.tolist()):
        if j in exclude or _sector(boundaries, x, y) != m:
            continue
        d = math.hypot(x, y)
        if d > best_d:
            best, best_d = j, d
    return best


def _hull_margin(P: np.ndarray, e: np.ndarray) -> float:
    hull = ConvexHull(P - e)
    return float(np.min(-hull.equations[:, 2]))  # unit normals: distance of e to each edge


def test_t0_guardians_are_the_farthest_pursuers_of_their_sectors() -> None:
    sc = Scenario.paper()
    strat = make_strategy("egp-tmpc-paper", sc, guardian_rule="farthest")
    ep = simulate(sc, strat, "straight", seed=0)
    boundaries = _boundaries(strat.partition)
    rel = sc.pursuers - sc.evader
    want = [_farthest(boundaries, rel, m, set()) for m in range(4)]
    # the paper scenario's sector 1 holds pursuers 1 (-60, 80) and 4 (-90, 30): 1 is farther
    assert want[1] == 1
    fixed = simulate(sc, "egp-tmpc-paper", "straight", seed=0)
    assert fixed.info["guardians"][1] == 4  # Algorithm 1's subset, kept by "fixed"
    assert ep.info["handovers"] == [] and ep.info["guardian_rule"] == "farthest"
    assert ep.info["guardians"] == want
    assert ep.encirclement_kept


def _boundaries(part: object) -> list[float]:
    return [float(b) for b in part.boundaries.tolist()]  # type: ignore[attr-defined]


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_every_step_follows_the_rule_and_keeps_the_hull(norm: str) -> None:
    """Replay the games: each step's guardians are the rule's, and no margin is negative."""
    rng = np.random.default_rng(11)
    handovers = 0
    for k in range(8):
        sc = sample_scenario(FAMILIES[k % len(FAMILIES)], rng, n_pursuers=8, norm=norm)
        strat = make_strategy("egp-tmpc", sc, guardian_rule="farthest")
        ep = simulate(sc, strat, "widest-gap" if k % 2 else "dominance", seed=k)
        assert ep.encirclement_kept
        for t in range(ep.pursuers.shape[0]):
            assert _hull_margin(ep.pursuers[t], ep.evader[t]) >= 0.0
        bounds = _boundaries(strat.partition)
        assert ep.info["handovers_refused"] == 0  # (so the rule alone decides)
        # the guardians in force at each step, from t = 0 and the log of handovers
        log = {(h["t"], h["sector"]): (h["from"], h["to"]) for h in ep.info["handovers"]}
        handovers += len(log)
        g = list(ep.info["guardians"])  # the guardians of t = 0
        assert g == list(strat.start_guardians)
        T = ep.pursuer_inputs.shape[0]
        for t in range(T):
            rel = ep.pursuers[t] - ep.evader[t]
            if t == 0:
                for m in range(4):
                    assert g[m] == _farthest(bounds, rel, m, set(g) - {g[m]})
            for m in range(4):
                if (t, m) in log:
                    old, new = log[(t, m)]
                    assert g[m] == old
                    g[m] = new
                others = set(g) - {g[m]}
                far = _farthest(bounds, rel, m, others)
                # the guardian is the farthest of its sector, or (on a ray, by the half-open
                # convention in the next sector) no member of it is farther
                if far != g[m] and far >= 0:
                    assert math.hypot(*rel[far]) <= math.hypot(*rel[g[m]])
            # without a guidance law (the box norm's default) everyone but the guardians
            # charges straight at the evader
            chasers = [i for i in range(sc.n_pursuers) if i not in g]
            if strat.guidance_used != "none":
                continue
            for i in chasers:
                d = ep.evader[t] - ep.pursuers[t, i]
                u = ep.pursuer_inputs[t, i]
                r = sc.pursuer_speed
                if norm == "inf":
                    want = d if np.max(np.abs(d)) <= r else d / np.max(np.abs(d)) * r
                else:
                    want = d if np.hypot(*d) <= r else d / np.hypot(*d) * r
                np.testing.assert_allclose(u, want, rtol=0, atol=1e-12 * max(1.0, r))
        assert g == strat.guardians.tolist()  # the guardians in force at the end
        by_frame = guardians_by_frame(ep)
        assert by_frame is not None
        assert by_frame[-1].tolist() == g and by_frame[0].tolist() == ep.info["guardians"]
        for h in ep.info["handovers"]:
            assert by_frame[h["t"], h["sector"]] == h["to"]
            assert h["t"] == 0 or by_frame[h["t"] - 1, h["sector"]] == h["from"]
    assert handovers > 0  # the rule was exercised


def test_a_handover_keeps_the_counters_of_the_tube_handed_over() -> None:
    sc = Scenario.paper()
    strat = make_strategy("egp-tmpc-paper", sc, guardian_rule="farthest")
    rng = np.random.default_rng(0)
    P = np.array(sc.pursuers, dtype=float)
    e = np.array(sc.evader, dtype=float)
    strat.reset(Observation.make(0, e, P), sc.limits, rng)
    assert strat.guardians.tolist() == [0, 1, 2, 3]
    strat.tubes[1].inject_failures(1)
    strat.act(Observation.make(1, e, P))
    assert strat.solver_failures == 1
    # pursuer 4 moves out along its bearing, farther than guardian 1 (100 from the evader)
    P2 = P.copy()
    P2[4] = P[4] * 1.2
    strat.act(Observation.make(2, e, P2))
    assert strat.guardians.tolist() == [0, 4, 2, 3]
    assert strat.handovers == [(2, 1, 1, 4)]
    assert strat.solver_failures == 1
    info = strat.info()
    assert info["fallbacks"] == 1 and info["handovers"] == [
        {"t": 2, "sector": 1, "from": 1, "to": 4}
    ]
    assert info["guardians"] == [0, 1, 2, 3] and info["chasers"] == [4]  # the roles of t = 0


def test_a_handover_whose_tube_cannot_start_is_refused() -> None:
    # with an encirclement margin the tubes keep every guardian 1.0 from the rays of the
    # two cones around its sector: a pursuer on a ray cannot start a tube however far out
    sc = Scenario.paper().with_(encirclement_margin=1.0)
    strat = make_strategy("egp-tmpc", sc, guardian_rule="farthest")
    P = np.array(sc.pursuers, dtype=float)
    e = np.array(sc.evader, dtype=float)
    strat.reset(Observation.make(0, e, P), sc.limits, np.random.default_rng(0))
    part = strat.partition
    assert part is not None
    before = strat.guardians.tolist()
    (chaser,) = strat._chaser_list
    phi = float(part.boundaries[1])
    P2 = P.copy()
    far = 1.5 * max(math.hypot(*P[g]) for g in before)
    P2[chaser] = far * np.array([math.cos(phi), math.sin(phi)])
    assert int(part.sector_of(P2[chaser : chaser + 1])[0]) == 1
    strat.act(Observation.make(1, e, P2))
    assert strat.guardians.tolist() == before
    assert strat.handovers == [] and strat.handovers_refused == 1


def test_batched_engine_plays_the_rule_as_simulate() -> None:
    rng = np.random.default_rng(5)
    starts = [sample_scenario(FAMILIES[k % 4], rng, n_pursuers=7) for k in range(6)]
    opts = {"guardian_rule": "farthest"}
    batch = simulate_batch(starts, "egp-tmpc", "widest-gap", list(range(6)), strategy_options=opts)
    for k, (sc, b) in enumerate(zip(starts, batch, strict=True)):
        ref = simulate(sc, make_strategy("egp-tmpc", sc, **opts), "widest-gap", seed=k)
        assert b.capture_step == ref.capture_step
        np.testing.assert_array_equal(b.pursuers, ref.pursuers)
        np.testing.assert_array_equal(b.evader, ref.evader)
        assert b.info["handovers"] == ref.info["handovers"]


@pytest.mark.parametrize(
    ("options", "words"),
    [
        ({"guardian_rule": "nearest"}, "guardian_rule must be one of"),
        ({"guardian_rule": 1}, "guardian_rule must be one of"),
        ({"guardian_rule": "farthest", "repartition": "heading"}, "repartition='heading'"),
        ({"guardian_rule": "farthest", "margin_budget": 0.5}, "margin_budget=0.5"),
    ],
)
def test_bad_rules_are_refused(options: dict[str, object], words: str) -> None:
    with pytest.raises(ValidationError, match=words):
        make_strategy("egp-tmpc", Scenario.paper(), **options)


def test_auto_resolves_to_no_repartition_and_no_budget_under_the_rule() -> None:
    sc = Scenario.paper("2").with_(pursuer_speed=1.0)
    strat = make_strategy("egp-tmpc", sc, guardian_rule="farthest")
    ep = simulate(sc, strat, "straight", seed=0, max_steps=5)
    assert strat.repartition_used == "none"
    assert strat.margin_budget_used[0] == 0.0
    assert ep.encirclement_kept


def test_polygon_metrics_follow_the_handovers() -> None:
    """The polygon of each frame is that of the guardians in force there (SciPy's hull)."""
    rng = np.random.default_rng(11)
    found = 0
    for k in range(40):
        sc = sample_scenario(FAMILIES[k % len(FAMILIES)], rng, n_pursuers=8)
        ep = simulate(
            sc, make_strategy("egp-tmpc", sc, guardian_rule="farthest"), "dominance", seed=k
        )
        if not ep.info["handovers"]:
            continue
        found += 1
        frames = guardians_by_frame(ep)
        assert frames is not None
        got = polygon_margins(ep)
        scene = scene_of(ep)  # what the MCAP and Rerun exporters draw
        for t in range(ep.pursuers.shape[0]):
            assert scene.guardians_at(t) == frames[t].tolist()
            assert got[t] >= 0.0
            assert got[t] == pytest.approx(
                _hull_margin(ep.pursuers[t, frames[t]], ep.evader[t]), abs=1e-9
            )
        if found >= 3:
            break
    assert found >= 1
