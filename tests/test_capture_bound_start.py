"""The proven capture bound is about the game the strategy actually starts.

* egp-tmpc replaces a guardian whose tube cannot start (or takes more sectors): the bound's
  chasers and sectors are those of the strategy's reset, not the EGP's. In the start below
  all five pursuers end up guardians, so there is no Direct-Charge chaser to credit; the
  bound once credited pursuer 1 with 45 steps, and the game was never captured.
* A start the strategy refuses has no bound ("unavailable"), with its reason.
* Noise (sensing or actuation) and double integrators: no lemma is claimed.
"""

from __future__ import annotations

import numpy as np
import pytest

import encircle
from encircle import Scenario
from encircle.verify import capture_bound

SWAP = Scenario(
    pursuers=[
        [-8.0654431166599, 9.16275491643076],
        [4.869128731019902, -11.674753627724858],
        [4.112283992182004, -2.83611260045733],
        [-8.219432915234135, 4.975149965540961],
        [0.08315773428227402, -3.7895881797824593],
    ],
    evader=[-0.49043763778551597, -0.0249333313245379],
    pursuer_speed=1.6597690024632885,
    evader_speed=1.0,
    capture_radius=1.9050564765793772,
    norm="inf",
    max_steps=400,
)

REFUSED = Scenario(
    pursuers=[
        [-11.412, -4.657],
        [1.168, 0.852],
        [4.288, 0.896],
        [-8.736, -10.113],
        [6.656, -5.142],
    ],
    evader=[-0.701, -0.424],
    pursuer_speed=1.906,
    capture_radius=1.644,
    norm="inf",
)


def test_the_chasers_are_the_pursuers_the_strategy_did_not_make_guardians() -> None:
    ep = encircle.simulate(SWAP, "egp-tmpc", "flee-nearest", seed=0)
    guardians = set(ep.info["guardians"])
    egp = encircle.find_egp(SWAP.pursuers, SWAP.evader, 4)
    assert guardians != set(egp.pursuers.tolist())  # the start swaps (the case at issue)
    b = capture_bound(SWAP, "egp-tmpc")
    assert b.pursuer is None or b.pursuer not in guardians
    assert b.method != "chaser"  # every pursuer guards: nobody charges
    assert len(b.guardian_floor) == len(guardians)
    assert not b.exceeded_by(ep)


def test_a_start_the_strategy_refuses_has_no_bound() -> None:
    with pytest.raises(encircle.errors.EncircleError) as err:
        encircle.simulate(REFUSED, "egp-tmpc", "straight", seed=0, max_steps=1)
    b = capture_bound(REFUSED, "egp-tmpc")
    assert (b.method, b.proven, b.steps) == ("unavailable", False, None)
    assert b.reason.startswith("egp-tmpc cannot start: ") and str(err.value) in b.reason


@pytest.mark.parametrize(
    "changes",
    [
        {"position_noise": 0.5},
        {"input_noise": 0.05},
        {"input_noise": 0.05, "noise": "adversarial"},
        {"dynamics": "double-integrator", "accel_limit": 0.3, "pursuer_speed": 1.2},
    ],
)
def test_noise_and_double_integrators_claim_no_bound(changes: dict[str, object]) -> None:
    """Noise slows a Direct-Charge chaser (see the next test): no bound is claimed."""
    base = Scenario(
        pursuers=[[100.0, 0.0], [-60, 80], [-90, -90], [90, -10]],
        evader=[0.0, 0.0],
        norm="2",
        pursuer_speed=1.1,
        capture_radius=5.0,
        max_steps=3000,
    )
    assert capture_bound(base, "direct-charge").steps is not None
    for strategy in ("direct-charge", "egp-tmpc", "egp-tmpc-paper"):
        b = capture_bound(base.with_(**changes), strategy)
        assert (b.method, b.proven, b.steps) == ("none", False, None), (strategy, b)


def test_adversarial_input_noise_does_slow_a_charging_pursuer_past_the_noiseless_bound() -> None:
    """Why noise gets no bound: the noiseless Lemma 1 bound of this start is exceeded."""
    sc = Scenario(
        pursuers=[[100.0, 0.0]],
        evader=[0.0, 0.0],
        norm="2",
        pursuer_speed=1.1,
        capture_radius=5.0,
        max_steps=3000,
    )
    bound = capture_bound(sc, "direct-charge")
    assert bound.steps == 951
    assert bound.steps is not None
    noisy = sc.with_(input_noise=0.05, noise="adversarial")
    ep = encircle.simulate(noisy, "direct-charge", "flee-nearest", seed=0)
    assert ep.captured and ep.capture_step is not None and ep.capture_step > bound.steps
    assert np.isfinite(ep.hull_margin).all()


def test_verify_exits_1_when_a_game_outlives_a_proven_bound(
    tmp_path: object, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A broken proven bound is a broken claim: the command fails like on a violation.

    (No bound of the package is known to break, so a too small one is planted.)"""
    import encircle.verify.falsifier as falsifier
    from encircle.cli import main
    from encircle.verify import CaptureBound

    planted = CaptureBound(1, True, "chaser", chaser_steps=1, pursuer=0, capture_possible=True)
    monkeypatch.setattr(falsifier, "capture_bound", lambda *a, **k: planted)
    args = ["verify", "--scenario", "paper", "--strategy", "egp-tmpc-paper", "--budget", "2"]
    code = main([*args, "--seed", "0", "--out", str(tmp_path), "--no-plot"])
    out = capsys.readouterr().out
    assert "exceeded in 2 rollouts" in out
    assert code == 1


@pytest.mark.parametrize("changes", [{"input_noise": 0.01}, {"position_noise": 0.01}, {}])
def test_sectors_and_the_strategy_are_checked_before_anything_else(
    changes: dict[str, object],
) -> None:
    sc = Scenario.paper().with_(**changes)
    with pytest.raises(encircle.errors.ValidationError, match="sectors must be >= 4, got 2"):
        capture_bound(sc, "egp-tmpc", sectors=2)
    b = capture_bound(sc, "voronoi")
    assert b.method == "none" and b.reason == "no capture bound is derived for strategy 'voronoi'"
