"""egp-tmpc with an encirclement margin and bounded noise (issue 11), and its variants."""

from __future__ import annotations

import re

import numpy as np
import pytest

import encircle
from encircle import InfeasibleError, Scenario, ValidationError, simulate

QUICK_EVADERS = [e for e in encircle.EVADERS.names() if e != "lookahead"]


def _margin_over_game(ep: encircle.Episode) -> float:
    end = ep.capture_step if ep.capture_step is not None else ep.steps
    return float(ep.hull_margin[: end + 1].min())


@pytest.mark.slow
@pytest.mark.parametrize("norm", ["inf", "2"])
@pytest.mark.parametrize("evader", QUICK_EVADERS)
def test_margin_one_is_kept_on_the_paper_scenario(norm: str, evader: str) -> None:
    sc = Scenario.paper(norm).with_(encirclement_margin=1.0)
    ep = simulate(sc, "egp-tmpc", evader, seed=0)
    assert ep.captured
    assert _margin_over_game(ep) >= 1.0  # no tolerance: the requirement itself
    assert ep.margin_kept and ep.solver_failures == 0


@pytest.mark.parametrize("norm", ["inf", "2"])
@pytest.mark.parametrize("mode", ["uniform", "adversarial"])
@pytest.mark.parametrize("evader", ["straight", "widest-gap", "random", "voronoi-vertex"])
def test_margin_survives_bounded_noise(norm: str, mode: str, evader: str) -> None:
    sc = Scenario.paper(norm).with_(
        encirclement_margin=1.0, position_noise=0.02, input_noise=0.02, noise=mode
    )
    ep = simulate(sc, "egp-tmpc", evader, seed=1)
    assert ep.captured and _margin_over_game(ep) >= 1.0 and ep.solver_failures == 0


def test_noise_is_reproducible_and_changes_the_game() -> None:
    sc = Scenario.paper().with_(position_noise=0.02, input_noise=0.02)
    a = simulate(sc, "egp-tmpc", "random", seed=3)
    b = simulate(sc, "egp-tmpc", "random", seed=3)
    c = simulate(Scenario.paper(), "egp-tmpc", "random", seed=3)
    assert np.array_equal(a.pursuers, b.pursuers) and np.array_equal(a.evader, b.evader)
    assert not np.array_equal(a.pursuers[: c.steps + 1], c.pursuers[: a.steps + 1])


def test_input_noise_moves_the_pursuers_within_its_bound() -> None:
    sc = Scenario.paper().with_(input_noise=0.05)
    noisy = simulate(sc, "direct-charge", "straight", seed=0, max_steps=20)
    # Direct Charge's command is full speed at the evader: |applied| <= u_p + nu_u, box norm
    assert np.abs(noisy.pursuer_inputs).max() <= 1.1 + 0.05
    assert np.abs(noisy.pursuer_inputs).max() > 1.1  # some draw pushed beyond the command


def test_too_large_a_margin_is_refused_with_a_value_that_works() -> None:
    sc = Scenario.paper().with_(encirclement_margin=60.0)
    with pytest.raises(InfeasibleError, match="would work") as info:
        simulate(sc, "egp-tmpc", "straight", seed=0)
    text = str(info.value)
    assert "\n" not in text
    works = float(re.search(r"encirclement_margin <= ([0-9.e+-]+) would work", text).group(1))
    ep = simulate(sc.with_(encirclement_margin=works * 0.999), "egp-tmpc", "straight", seed=0)
    assert ep.margin_kept


def test_noise_too_large_for_the_speed_is_one_line() -> None:
    sc = Scenario.paper().with_(position_noise=0.1)
    with pytest.raises(ValidationError, match="input_noise \\+ 4\\*position_noise"):
        simulate(sc, "egp-tmpc", "straight", seed=0)


def test_the_paper_variant_refuses_margin_and_noise() -> None:
    with pytest.raises(ValidationError, match="first-step"):
        simulate(Scenario.paper().with_(encirclement_margin=1.0), "egp-tmpc-paper", "straight")


def test_the_paper_variant_is_the_paper_algorithm() -> None:
    """egp-tmpc-paper: the EGP of eq. (ERPQP) as is, and the tube of eq. (TMPCOp)."""
    ep = simulate(Scenario.paper(), "egp-tmpc-paper", "widest-gap", seed=0)
    egp = encircle.find_egp(Scenario.paper().pursuers, Scenario.paper().evader)
    assert ep.info["egp"]["start"] == egp.start and "partition" not in ep.info
    assert ep.strategy == "egp-tmpc-paper"


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_first_step_is_faster_than_the_paper_in_the_disk_norm(norm: str) -> None:
    fast = simulate(Scenario.paper(norm), "egp-tmpc", "straight", seed=0)
    paper = simulate(Scenario.paper(norm), "egp-tmpc-paper", "straight", seed=0)
    assert fast.encirclement_kept and paper.encirclement_kept
    assert fast.capture_step <= paper.capture_step
    if norm == "2":
        assert fast.capture_step < 0.6 * paper.capture_step


def test_a_guardian_that_cannot_start_is_replaced_by_another_of_its_sector() -> None:
    # sector of +x: pursuer 0 sits 0.3 from the evader (its tube cannot reach the tightened
    # sector in one step), pursuer 4 is farther out in the same sector
    sc = Scenario(
        pursuers=[[0.3, 0.0], [0.0, 90.0], [-90.0, 0.0], [0.0, -90.0], [80.0, 29.0]],
        evader=[0.0, 0.0],
        capture_radius=0.1,
    )
    assert 0 in encircle.find_egp(sc.pursuers, sc.evader).pursuers  # Algorithm 1 picks it
    strategy = encircle.make_strategy("egp-tmpc")
    ep = simulate(sc, strategy, "straight", seed=0, max_steps=5)
    if 0 in ep.info["guardians"]:
        pytest.fail(f"pursuer 0 kept as a guardian: {ep.info}")
    assert ep.info["replacements"] and 4 in ep.info["guardians"]


# 1e-6: the smallest unit of length a Scenario accepts (scenario.MIN_LENGTH)
@pytest.mark.parametrize("s", [1e-6, 1e-3, 1e6])
def test_the_same_game_at_every_scale(s: float) -> None:
    base = Scenario.paper()
    ref = simulate(base, "egp-tmpc", "widest-gap", seed=0)
    scaled = base.with_(
        pursuers=base.pursuers * s,
        evader=base.evader * s,
        pursuer_speed=1.1 * s,
        evader_speed=1.0 * s,
        capture_radius=5.0 * s,
    )
    ep = simulate(scaled, "egp-tmpc", "widest-gap", seed=0)
    assert ep.capture_step == ref.capture_step and ep.margin_kept
    assert np.allclose(ep.pursuers / s, ref.pursuers, rtol=0, atol=1e-6)


def test_translated_far_from_the_origin() -> None:
    base = Scenario.paper()
    ref = simulate(base, "egp-tmpc", "straight", seed=0)
    far = base.with_(pursuers=base.pursuers + 1e9, evader=base.evader + 1e9)
    ep = simulate(far, "egp-tmpc", "straight", seed=0)
    assert ep.capture_step == ref.capture_step and ep.margin_kept
    with pytest.raises(ValidationError, match="too large for evader_speed"):
        simulate(base.with_(pursuers=base.pursuers + 1e12, evader=base.evader + 1e12), "egp-tmpc")


def test_the_start_margin_is_judged_through_the_noise() -> None:
    """A start whose true hull margin (0.49) is below delta = 0.5 must be refused even when
    the noisy observation shows more; the suggested margin then holds from t = 0 on."""
    from encircle.experiments.families import sample_encircled_start

    rng = np.random.default_rng([7, 147])
    s = sample_encircled_start(rng, norm="inf", n_pursuers=int(rng.integers(4, 8)), max_steps=400)
    s = s.with_(position_noise=0.02, input_noise=0.02, encirclement_margin=0.5)
    with pytest.raises(InfeasibleError, match="would work") as info:
        simulate(s, "egp-tmpc", "straight", seed=147)
    works = float(re.search(r"<= ([0-9.e+-]+) would work", str(info.value)).group(1))
    ep = simulate(s.with_(encirclement_margin=works), "egp-tmpc", "straight", seed=147)
    assert ep.margin_kept and ep.margin_achieved >= works
