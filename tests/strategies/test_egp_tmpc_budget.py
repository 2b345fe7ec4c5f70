"""egp-tmpc's margin budget at equal speeds (issue 13): the scheduled margin is kept for every
evader, the stall of the closed-sector tube ends, and the lemma behind both (docs/capture.md §3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from encircle import Scenario, ValidationError, simulate
from encircle.errors import EncircleError
from encircle.experiments.families import sample_scenario
from encircle.geometry import hull_margin
from encircle.strategies.egp_tmpc import MARGIN_BUDGET_CAP, MARGIN_BUDGET_FRACTION, EGPTubeMPC


def _edge_start(norm: str, seed: int = 4, n: int = 5) -> Scenario:
    """A near-degenerate start (the evader next to a hull edge) at u_p = u_e."""
    rng = np.random.default_rng(seed)
    return sample_scenario("near-degenerate", rng, n_pursuers=n, speed_ratio=1.0, norm=norm)


def _nearest(ep) -> np.ndarray:  # type: ignore[no-untyped-def]
    rel = ep.pursuers - ep.evader[:, None, :]
    return np.min(np.hypot(rel[..., 0], rel[..., 1]), axis=1)


@pytest.mark.parametrize("norm", ["inf", "2"])
@pytest.mark.parametrize("evader", ["straight", "widest-gap", "random", "zigzag", "dominance"])
def test_budget_keeps_the_scheduled_margin_for_every_evader(norm: str, evader: str) -> None:
    """At every step ``t + 1`` the evader is at least ``beta_0 tau / (tau + t)`` inside the
    guardians' hull (the margin claim with the budget's margin, no tolerance); the schedule
    is recomputed here from its closed form, the margin by the hull's geometry."""
    sc = _edge_start(norm).with_(max_steps=150)
    # "auto" budgets the disk norm only; a given share works in both norms
    strategy = EGPTubeMPC() if norm == "2" else EGPTubeMPC(margin_budget=MARGIN_BUDGET_FRACTION)
    ep = simulate(sc, strategy, evader, seed=2)
    share, beta0, tau = strategy.margin_budget_used
    assert share == MARGIN_BUDGET_FRACTION and beta0 > 0 and tau >= 1.0
    start_margin = hull_margin(sc.pursuers[strategy.guardians], sc.evader)
    assert beta0 <= share * start_margin
    g = strategy.guardians
    end = ep.capture_step if ep.capture_step is not None else ep.steps
    for t in range(end):
        kept = hull_margin(ep.pursuers[t + 1][g], ep.evader[t + 1])
        assert kept >= beta0 * tau / (tau + t), (t, kept)
    assert ep.solver_failures == 0


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_a_capped_budget_on_a_start_with_room(norm: str) -> None:
    """On the paper's start at u_p = u_e (several ``u_e`` of spare margin) ``"auto"``
    budgets ``MARGIN_BUDGET_FRACTION`` of ``MARGIN_BUDGET_CAP u_e`` in the disk norm, keeps
    its schedule at every step and captures in the same step as without a budget; in the box
    norm it budgets nothing and plays bit for bit as ``"none"``. A given share is spent in
    both norms, of the whole spare margin, and its schedule is kept."""
    sc = Scenario.paper(norm).with_(pursuer_speed=1.0, max_steps=400)  # type: ignore[arg-type]
    auto = EGPTubeMPC()
    ep = simulate(sc, auto, "widest-gap", seed=0)
    g = auto.guardians
    spare = hull_margin(sc.pursuers[g], sc.evader)
    assert spare > 2 * MARGIN_BUDGET_CAP * sc.evader_speed
    plain = simulate(sc, EGPTubeMPC(margin_budget="none"), "widest-gap", seed=0)
    share, beta0, tau = auto.margin_budget_used
    if norm == "inf":
        assert share == 0.0
        assert np.array_equal(ep.pursuers, plain.pursuers)
    else:
        assert share == MARGIN_BUDGET_FRACTION
        assert beta0 == MARGIN_BUDGET_FRACTION * MARGIN_BUDGET_CAP * sc.evader_speed
        assert ep.capture_step is not None and ep.capture_step == plain.capture_step
        for t in range(ep.capture_step):
            assert hull_margin(ep.pursuers[t + 1][g], ep.evader[t + 1]) >= beta0 * tau / (tau + t)
    given = EGPTubeMPC(margin_budget=0.5)
    eg = simulate(sc, given, "widest-gap", seed=0)
    share, beta0, tau = given.margin_budget_used
    assert share == 0.5 and MARGIN_BUDGET_CAP < beta0 <= 0.5 * spare and eg.captured
    assert eg.capture_step is not None
    g = given.guardians
    for t in range(eg.capture_step):
        assert hull_margin(eg.pursuers[t + 1][g], eg.evader[t + 1]) >= beta0 * tau / (tau + t)


@pytest.mark.slow
def test_budget_ends_the_stall_of_the_closed_sectors() -> None:
    """Without a budget the tube spends the start's margin at once and the nearest distance
    then stays constant (the stall of Theorem D); with it the distance keeps falling."""
    sc = _edge_start("2").with_(max_steps=600)
    stalled = simulate(sc, EGPTubeMPC(margin_budget="none"), "widest-gap", seed=0)
    d = _nearest(stalled)
    assert not stalled.captured
    assert float(stalled.hull_margin[5:].max()) < 1e-6  # the margin is gone after a step
    assert d[10] - d[-1] < 1e-3 * d[10]  # and nobody closes in
    budget = simulate(sc, EGPTubeMPC(), "widest-gap", seed=0)
    e = _nearest(budget)
    assert e[-1] < d[-1] - 5.0  # closing in, at the budget's pace
    assert float(budget.hull_margin[: budget.steps + 1].min()) > 0.0


@pytest.mark.parametrize(
    ("norm", "ratio"), [("2", 1.05), ("inf", 1.05), ("inf", 1.0)], ids=["disk", "box", "box-equal"]
)
def test_no_budget_where_auto_spends_none(norm: str, ratio: float) -> None:
    """``"auto"`` spends no budget at u_p > u_e (the tubes have room there), nor in the box
    norm (measured: it only slowed the box cells, docs/capture.md §3): the same game, bit
    for bit, as ``margin_budget="none"``, from a start next to a hull edge."""
    rng = np.random.default_rng(4)
    sc = sample_scenario("near-degenerate", rng, n_pursuers=5, speed_ratio=ratio, norm=norm)
    sc = sc.with_(max_steps=120)
    a, b = EGPTubeMPC(), EGPTubeMPC(margin_budget="none")
    ea = simulate(sc, a, "widest-gap", seed=0)
    eb = simulate(sc, b, "widest-gap", seed=0)
    assert a.margin_budget_used[0] == 0.0
    assert np.array_equal(ea.pursuers, eb.pursuers) and np.array_equal(ea.evader, eb.evader)


def test_budget_on_top_of_a_required_margin() -> None:
    """A user's ``encirclement_margin`` is kept, and the budget comes on top of it."""
    sc0 = _edge_start("2").with_(max_steps=80)
    need = 0.25 * hull_margin(sc0.pursuers, sc0.evader)
    sc = sc0.with_(encirclement_margin=need)
    strategy = EGPTubeMPC()
    ep = simulate(sc, strategy, "widest-gap", seed=0)
    _, beta0, tau = strategy.margin_budget_used
    assert beta0 > 0
    g = strategy.guardians
    for t in range(ep.steps):
        kept = hull_margin(ep.pursuers[t + 1][g], ep.evader[t + 1])
        assert kept >= need + beta0 * tau / (tau + t), t


@pytest.mark.parametrize("bad", [0, 0.0, 1.5, -0.1, math.nan, math.inf, "yes", True, [0.5]])
def test_bad_budget_is_refused_naming_the_field(bad: object) -> None:
    with pytest.raises(ValidationError, match="margin_budget"):
        EGPTubeMPC(margin_budget=bad)  # type: ignore[arg-type]


def test_budget_needs_the_first_step_formulation_and_a_guidance() -> None:
    with pytest.raises(ValidationError, match="margin_budget"):
        EGPTubeMPC(formulation="paper", margin_budget=0.5)
    sc = _edge_start("2").with_(max_steps=5)
    with pytest.raises(ValidationError, match="margin_budget"):
        simulate(sc, EGPTubeMPC(guidance="none", margin_budget=0.5), "straight", seed=0)
    # through the CLI's path (strategy options by name) the error is one of the hierarchy
    with pytest.raises(EncircleError):
        simulate(sc, EGPTubeMPC(guidance="none", margin_budget=0.5), "straight", seed=0)


def test_sideways_progress_costs_lead_at_equal_speeds() -> None:
    """Lemma D of docs/capture.md, by brute force over random inputs: with ``|u| <= |w|``
    (disk norm) each step's sideways move is at most ``sqrt(2 |w| l)``, ``l`` the lead lost
    along ``w``, and over ``T`` steps at most ``sqrt(2 |w| T L)`` (Cauchy-Schwarz)."""
    rng = np.random.default_rng(0)
    w = np.array([0.6, 0.8]) * 1.7
    r = float(np.hypot(*w))
    what = w / r
    side = np.array([-what[1], what[0]])
    for _ in range(200):
        T = int(rng.integers(1, 60))
        ang = rng.uniform(-0.4, 0.4, T) + math.atan2(w[1], w[0])
        rad = r * np.sqrt(rng.uniform(0.9, 1.0, T))
        u = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])
        lost = r - u @ what  # lead lost per step (>= 0)
        moved = u @ side
        assert np.all(lost >= -1e-12)
        assert np.all(np.abs(moved) <= np.sqrt(2 * r * np.maximum(lost, 0)) + 1e-12)
        assert abs(moved.sum()) <= math.sqrt(2 * r * T * lost.sum()) + 1e-9
