"""The falsifier, the open-loop evader, the capture bound and the ``verify`` command."""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import encircle.cli
from encircle import (
    STRATEGIES,
    InputSet,
    Scenario,
    ValidationError,
    load_episode,
    simulate,
)
from encircle.cli import main
from encircle.evaders import WidestGap
from encircle.observation import Observation
from encircle.tube import SectorTube
from encircle.verify import (
    CaptureBound,
    FalsifierConfig,
    SequenceEvader,
    capture_bound,
    extreme_inputs,
    falsify,
    sample_encircled_start,
)

PAPER = Scenario.paper()
CHEAP = ("straight", "widest-gap")  # closed-loop seeds for the quick runs


# -- the open-loop evader ------------------------------------------------------------------


def test_sequence_evader_plays_then_repeats() -> None:
    seq = np.array([[1.0, 0.0], [0.0, -1.0], [-1.0, 1.0]])
    ep = simulate(PAPER, "egp-tmpc", SequenceEvader(seq), seed=0, max_steps=6)
    W = PAPER.limits.evader
    np.testing.assert_array_equal(ep.evader_inputs[:3], W.project(seq))
    np.testing.assert_array_equal(ep.evader_inputs[3:], np.tile(seq[-1], (3, 1)))
    np.testing.assert_array_equal(ep.evader[-1], np.sum(ep.evader_inputs, axis=0))
    assert ep.evader_policy == "sequence"


def test_sequence_evader_fallback_tail_matches_the_policy() -> None:
    """After the sequence the tail plays closed loop, as the named evader would."""
    seq = np.zeros((4, 2))
    ep = simulate(PAPER, "direct-charge", SequenceEvader(seq, "widest-gap"), seed=0, max_steps=9)
    assert ep.evader_policy == "sequence-then-widest-gap"
    np.testing.assert_array_equal(ep.evader_inputs[:4], seq)
    pol = WidestGap()
    for t in range(4, 9):
        obs = Observation(t, ep.evader[t], ep.pursuers[t])
        pol.reset(obs, PAPER.limits, np.random.default_rng(0))
        np.testing.assert_array_equal(ep.evader_inputs[t], pol(obs))
        assert np.abs(ep.evader_inputs[t]).max() == 1.0  # full speed, not the zero input


def test_sequence_evader_empty_and_bad_input() -> None:
    ev = SequenceEvader(np.zeros((0, 2)))
    ev.reset(Observation(0, np.zeros(2), np.ones((4, 2))), PAPER.limits, np.random.default_rng())
    np.testing.assert_array_equal(ev(Observation(3, np.zeros(2), np.ones((4, 2)))), [0.0, 0.0])
    with pytest.raises(ValidationError, match="shape"):
        SequenceEvader(np.zeros((3, 3)))
    with pytest.raises(ValidationError, match="finite"):
        SequenceEvader([[np.nan, 0.0]])
    with pytest.raises(ValidationError, match="inputs"):
        SequenceEvader("abc")
    with pytest.raises(KeyError, match="registered"):
        SequenceEvader(np.zeros((1, 2)), tail="no-such-evader")


def test_extreme_inputs() -> None:
    box = extreme_inputs(InputSet(2.0, "inf"))
    assert sorted(map(tuple, box)) == [(-2, -2), (-2, 2), (2, -2), (2, 2)]
    disk = extreme_inputs(InputSet(1.0, "2"), 8)
    assert disk.shape == (8, 2)
    np.testing.assert_allclose(np.hypot(*disk.T), 1.0)
    for axis in ([1, 0], [0, 1], [-1, 0], [0, -1]):
        assert any(np.array_equal(p, axis) for p in disk)  # exact: the axes are included


# -- configuration -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("budget", 0),
        ("budget", 2.5),
        ("time_limit", -1.0),
        ("time_limit", math.nan),
        ("horizon_exhaustive", -1),
        ("exhaustive_segment", 0),
        ("n_disk", 6),
        ("method", "anneal"),
        ("horizon", 0),
        ("segment_length", 0),
        ("population", 1),
        ("elite_fraction", 1.5),
        ("min_std", 4.0),
        ("smoothing", 0.0),
        ("tail", 3),
        ("seed_evaders", "widest-gap"),
        ("max_steps", 0),
        ("stop_on_violation", "yes"),
        ("margin_resolution", 0.0),
    ],
)
def test_config_rejects_bad_fields(field: str, value: object) -> None:
    with pytest.raises(ValidationError, match=field):
        FalsifierConfig(**{field: value})  # type: ignore[arg-type]


def test_config_rejects_unknown_names() -> None:
    with pytest.raises(KeyError, match="registered"):
        FalsifierConfig(tail="nope")
    with pytest.raises(KeyError, match="registered"):
        FalsifierConfig(seed_evaders=("widest-gap", "nope"))
    with pytest.raises(ValidationError, match="unknown falsifier setting"):
        falsify(PAPER, "egp-tmpc", budgett=3)
    with pytest.raises(ValidationError, match="not both"):
        falsify(PAPER, "egp-tmpc", config=FalsifierConfig(), budget=3)
    with pytest.raises(ValidationError, match="seed"):
        falsify(PAPER, "egp-tmpc", seed=-1, budget=1)
    with pytest.raises(ValidationError, match="scenario"):
        falsify("paper", "egp-tmpc", budget=1)  # type: ignore[arg-type]
    with pytest.raises(KeyError, match="registered"):
        falsify(PAPER, "no-such-strategy", budget=1)


# -- the search ----------------------------------------------------------------------------


def test_direct_charge_violation_found_and_reproducible(tmp_path: Path) -> None:
    r = falsify(PAPER, "direct-charge", budget=30, seed=0, seed_evaders=(), stop_on_violation=True)
    assert r.violation_found and r.violations == 1
    assert r.first_violation_rollout == r.rollouts <= 30
    assert r.first_violation_seconds is not None and r.first_violation_seconds <= r.seconds
    assert r.worst_margin < 0
    ep = r.episode
    assert r.replay_matches
    assert not ep.encirclement_kept and ep.first_violation == r.first_violation
    assert r.first_violation is not None and ep.hull_margin[r.first_violation] < 0
    # the returned inputs reproduce the episode through the ordinary simulator
    again = simulate(PAPER, "direct-charge", SequenceEvader(r.evader_inputs), seed=0)
    np.testing.assert_array_equal(again.pursuers, ep.pursuers)
    np.testing.assert_array_equal(again.evader, ep.evader)
    # and the episode is savable for animation
    written = r.save(tmp_path / "dc")
    loaded = load_episode(written[0])
    np.testing.assert_array_equal(loaded.evader, ep.evader)
    assert loaded.info["falsifier"]["rollouts"] == r.rollouts
    report = json.loads(written[1].read_text())
    assert report["violation_found"] and report["first_violation"] == r.first_violation
    assert len(report["margins"]) == r.rollouts
    assert "VIOLATION" in r.summary()


def test_voronoi_violation_found() -> None:
    """Two corners held for 15 steps each break the Voronoi baseline."""
    assert "voronoi" in STRATEGIES  # a built-in baseline: its absence is a regression
    r = falsify(
        PAPER,
        "voronoi",
        budget=40,
        seed=0,
        seed_evaders=(),
        horizon_exhaustive=2,
        exhaustive_segment=15,
        stop_on_violation=True,
    )
    assert r.violation_found, r.summary()
    assert r.episode.first_violation is not None
    assert not r.episode.encirclement_kept and r.replay_matches


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_egp_tmpc_no_violation_on_paper(norm: str) -> None:
    s = Scenario.paper(norm)  # type: ignore[arg-type]
    r = falsify(s, "egp-tmpc", budget=16, seed=1, seed_evaders=CHEAP, population=6)
    assert not r.violation_found, r.summary()
    assert r.violations == 0 and r.first_violation is None
    # the closed hull (margin 0) at its stated strength: no negative margin at all
    assert r.worst_margin >= 0.0
    assert np.all(r.margins >= 0.0)
    assert r.rollouts == 16 and sum(r.phase_rollouts.values()) == 16
    assert r.replay_matches and r.episode.encirclement_kept
    assert r.bound_exceeded == 0
    assert "no violation found" in r.summary()


def test_same_seed_same_result_bit_for_bit() -> None:
    kw = {"budget": 10, "seed_evaders": ("random",), "population": 4, "max_steps": 80}
    a = falsify(PAPER, "egp-tmpc", seed=5, **kw)
    b = falsify(PAPER, "egp-tmpc", seed=5, **kw)
    c = falsify(PAPER, "egp-tmpc", seed=6, **kw)
    np.testing.assert_array_equal(a.margins, b.margins)
    np.testing.assert_array_equal(a.survivals, b.survivals)
    np.testing.assert_array_equal(a.evader_inputs, b.evader_inputs)
    np.testing.assert_array_equal(a.episode.pursuers, b.episode.pursuers)
    assert a.to_dict()["margins"] == b.to_dict()["margins"]
    assert not np.array_equal(a.margins, c.margins)  # another seed searches elsewhere


def test_exhaustive_phase_is_complete_and_exact() -> None:
    """On a 2-step game the exhaustive phase equals an independent brute force."""
    s = PAPER.with_(evader=[0.0, 75.0], max_steps=2)  # two steps from the top edge
    r = falsify(s, "direct-charge", seed=0, seed_evaders=(), horizon_exhaustive=2, budget=16)
    assert r.exhaustive_complete and r.exhaustive_points == 4 and r.exhaustive_horizon == 2
    assert r.phase_rollouts == {"seeds": 0, "exhaustive": 16, "stochastic": 0}
    corners = extreme_inputs(s.limits.evader)
    margins = []
    for a, b in itertools.product(range(4), repeat=2):
        ep = simulate(s, "direct-charge", SequenceEvader(corners[[a, b]]), seed=0)
        margins.append(ep.hull_margin.min())
    np.testing.assert_array_equal(r.margins, margins)
    assert r.worst_margin == min(margins)


def test_random_shooting_and_time_limit() -> None:
    r = falsify(
        PAPER,
        "direct-charge",
        method="random",
        seed=0,
        seed_evaders=(),
        horizon_exhaustive=0,
        budget=10_000,
        time_limit=0.3,
        max_steps=60,
    )
    assert r.phase_rollouts["stochastic"] == r.rollouts < 10_000
    assert r.exhaustive_horizon == 0 and not r.exhaustive_complete
    assert r.seconds >= 0.3


def test_strategy_instances_and_factories() -> None:
    from encircle.strategies import EGPTubeMPC

    inst = falsify(PAPER, EGPTubeMPC(PAPER.tube), budget=3, seed_evaders=(), max_steps=50)
    fac = falsify(PAPER, lambda: EGPTubeMPC(PAPER.tube), budget=3, seed_evaders=(), max_steps=50)
    np.testing.assert_array_equal(inst.margins, fac.margins)
    assert inst.strategy == fac.strategy == "egp-tmpc"
    with pytest.raises(ValidationError, match="factory"):
        falsify(PAPER, lambda: 3, budget=1, seed_evaders=())  # type: ignore[arg-type,return-value]
    with pytest.raises(ValidationError, match="strategy_options"):
        falsify(PAPER, EGPTubeMPC(), strategy_options={"sectors": 5}, budget=1)


def test_egp_tmpc_that_cannot_start_is_an_error() -> None:
    s = Scenario(pursuers=[[1, 1], [2, 1], [1, 2], [3, 3]], evader=[0, 0], capture_radius=0.1)
    with pytest.raises(ValidationError, match="not strictly encircled"):
        falsify(s, "egp-tmpc", budget=2)


# -- the capture bound ---------------------------------------------------------------------


def test_bound_is_attained_by_a_fleeing_evader() -> None:
    """Lemma 1 is tight: fleeing straight away, the evader is caught at the bound."""
    s = Scenario(
        pursuers=[[100.0, 0.0]],
        evader=[0.0, 0.0],
        pursuer_speed=1.1,
        evader_speed=1.0,
        capture_radius=5.0,
        norm="2",
    )
    b = capture_bound(s, "direct-charge")
    assert b.proven and b.method == "chaser" and b.pursuer == 0
    assert b.rate == pytest.approx(0.1)
    assert b.steps == 951  # ceil(95 / 0.1) plus the documented rounding slack
    ep = simulate(s, "direct-charge", "flee-nearest", seed=0)
    assert ep.captured and ep.capture_step is not None
    assert b.steps - 2 <= ep.capture_step <= b.steps
    assert not b.exceeded_by(ep)


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_bound_never_exceeded_under_search(norm: str) -> None:
    # box: Delta = u_p - sqrt(2) u_e > 0 needs u_p > 1.414 u_e
    s = Scenario.paper(norm).with_(pursuer_speed=1.6 if norm == "inf" else 1.3)  # type: ignore[arg-type]
    # in the disk norm egp-tmpc's chasers follow its guidance: the lemmas are egp-tmpc-paper's
    egp = "egp-tmpc" if norm == "inf" else "egp-tmpc-paper"
    for strategy in (egp, "direct-charge"):
        b = capture_bound(s, strategy)
        assert b.proven and b.steps is not None, b
        r = falsify(s, strategy, budget=8, seed=0, seed_evaders=CHEAP, population=4)
        assert r.bound_exceeded == 0 and r.never_captured == 0
        assert r.longest_survival <= b.steps
        assert "capture bound (proven" in r.summary()


@pytest.mark.parametrize("speed", [1.3, 1.0])
def test_guided_egp_tmpc_claims_no_bound(speed: float) -> None:
    """Default egp-tmpc in the disk norm (and at u_p = u_e) plays a guidance law with its
    chasers and re-partitions: Lemmas 1 and 2 are not claimed for it."""
    b = capture_bound(Scenario.paper("2").with_(pursuer_speed=speed), "egp-tmpc")
    assert not b.proven and b.steps is None and b.capture_possible is None
    assert "guidance" in b.reason
    if speed == 1.0:  # equal speeds: guidance in the box norm too
        assert not capture_bound(PAPER.with_(pursuer_speed=1.0), "egp-tmpc").proven


def test_first_step_egp_tmpc_gets_no_lemma3_bound() -> None:
    b = capture_bound(PAPER, "egp-tmpc")
    assert all(n is None for n in b.guardian_steps) and len(b.guardian_floor) == 4


def test_paper_box_bound_comes_from_the_guardians() -> None:
    """Lemma 1 fails in the box at u_p = 1.1; Lemma 3 (the TMPC cost) still bounds capture."""
    b = capture_bound(PAPER, "egp-tmpc-paper")  # Lemma 3 is about the paper's tube QP
    assert b.proven and b.method == "guardian" and b.chaser_steps is None
    assert b.rate == pytest.approx(1.1 - math.sqrt(2))
    assert len(b.guardian_steps) == 4 and all(n is not None for n in b.guardian_steps)
    assert b.steps == min(n for n in b.guardian_steps if n is not None)
    assert len(b.guardian_floor) == 4
    ep = simulate(PAPER, "egp-tmpc-paper", "straight", seed=0)
    assert b.applicable_steps(ep) == b.steps and not b.exceeded_by(ep)
    failing = replace(ep, solver_failures=1)  # Lemma 3 assumes no fallback
    assert b.applicable_steps(failing) is None and not b.exceeded_by(failing)


def _lyapunov_terms(geo, x, settings):  # type: ignore[no-untyped-def]
    """(V, |z_0|, |z_K|, |z_K - c|) of the QP at relative state x (a fresh tube)."""
    tube = SectorTube(geo.tube.A, geo.tube_limits, settings)
    tube.reset(x)
    z, v = tube.plan
    K = settings.horizon
    Q, R, P = (np.asarray(m) for m in (settings.Q, settings.R, settings.P))
    J = sum(z[k] @ Q @ z[k] + v[k] @ R @ v[k] for k in range(K)) + z[K] @ P @ z[K]
    V = J - (K * Q[0, 0] + P[0, 0]) * geo.d**2
    return V, np.hypot(*z[0]), np.hypot(*z[K]), np.hypot(*(z[K] - geo.c))


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_lemma3_ingredients_along_episodes(norm: str) -> None:
    """F2 (|z_K| <= |z_0|), F4 (the decrease) and F5 (V <= U) on adversarial episodes."""
    from encircle.verify.bounds import _tube_geometry

    rng = np.random.default_rng(12)
    for j in range(2):
        s = sample_encircled_start(rng, norm=norm, n_pursuers=4, max_steps=25)
        s = s.with_(pursuers=s.evader + 0.25 * (s.pursuers - s.evader))  # closer: faster
        try:
            ep = simulate(s, "egp-tmpc-paper", ("widest-gap", "random")[j], seed=j)
        except ValidationError:
            continue
        assert ep.solver_failures == 0
        egp = ep.info["egp"]
        from encircle.partition import AnglePartition

        part = AnglePartition(egp["start"], np.array(egp["widths"]))
        for m, g in enumerate(ep.info["guardians"]):
            geo = _tube_geometry(part.halfplanes(m), s.limits, s.tube)
            object.__setattr__(geo, "tube_limits", s.limits)
            rho, d, q, p, K = geo.rho, geo.d, 1.0, 3.0, s.tube.horizon
            rel = ep.pursuers[:, g] - ep.evader
            terms = [_lyapunov_terms(geo, rel[t], s.tube) for t in range(ep.steps + 1)]
            for t in range(ep.steps):
                V, a, b, dK = terms[t]
                tol = 1e-7 * max(1.0, V)
                assert b <= a + 1e-7  # F2
                delta = math.sqrt(max(a * a - d * d, 0.0))
                U = sum(q * max(delta**2 - k * rho * delta, 0) for k in range(K))
                U += p * max(delta**2 - K * rho * delta, 0)
                assert U + tol >= V  # F5
                drop = q * (a * a - b * b) + p * min(rho, dK) * dK
                assert terms[t + 1][0] <= V - drop + tol, (t, V, terms[t + 1][0], drop)  # F4


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_guardian_bound_never_exceeded_without_chasers(norm: str) -> None:
    """Four guardians, no chaser: every searched game is captured within Lemma 3's bound."""
    rng = np.random.default_rng(5)
    checked = 0
    while checked < 2:
        s = sample_encircled_start(rng, norm=norm, n_pursuers=4, speed_ratio=1.3, arena=30.0)
        b = capture_bound(s, "egp-tmpc-paper")  # Lemma 3: the paper's tube QP
        if b.method != "guardian" or b.steps is None:
            continue
        s = s.with_(max_steps=b.steps + 1)
        r = falsify(s, "egp-tmpc-paper", budget=6, seed=0, seed_evaders=CHEAP, population=4)
        assert r.solver_failures == 0
        assert r.never_captured == 0 and r.bound_exceeded == 0
        assert r.longest_survival <= b.steps
        checked += 1


def test_capture_impossible_without_chasers() -> None:
    """Lemma 2: a guardian never comes closer than dist(0, X_bar) - R_S."""
    ang = np.radians([45.0, 135.0, 225.0, 315.0])
    s = Scenario(
        pursuers=np.column_stack([15 * np.cos(ang), 15 * np.sin(ang)]),
        evader=[0.0, 0.0],
        capture_radius=0.1,
        norm="2",
        max_steps=400,
    )
    b = capture_bound(s, "egp-tmpc-paper")  # a fixed partition (egp-tmpc re-partitions)
    assert b.proven and b.method == "impossible" and b.capture_possible is False
    floor = min(b.guardian_floor)
    assert floor > s.capture_radius
    for ev in ("straight", "random", "widest-gap"):
        ep = simulate(s, "egp-tmpc-paper", ev, seed=0)
        assert not ep.captured
        assert ep.nearest_distance[1:].min() >= floor
        assert ep.nearest_distance.min() < floor + 1.5  # the floor is not vacuous


def test_bound_edge_cases() -> None:
    b = capture_bound(PAPER.with_(evader=[9.0, 88.0]))
    assert (b.steps, b.proven, b.method, b.pursuer) == (0, True, "captured-at-start", 0)
    assert b.to_dict()["rate"] is None
    assert capture_bound(PAPER, "voronoi").method == "none"
    few = Scenario(pursuers=[[10, 0], [-10, 10], [-10, -10]], evader=[0, 0])
    assert capture_bound(few).method == "unavailable"
    slow = capture_bound(PAPER.with_(pursuer_speed=0.9))
    assert slow.method == "unavailable" and "u_p >= u_e" in slow.reason
    # a landing step leaves the evader up to u_e away: no bound when u_e > r_c
    land = capture_bound(PAPER.with_(capture_radius=0.5, norm="2"), "direct-charge")
    assert not land.proven and land.reason.startswith("the landing residual")
    assert isinstance(land, CaptureBound)
    with pytest.raises(ValidationError, match="scenario"):
        capture_bound("paper")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="sectors"):
        capture_bound(PAPER, sectors=3)


# -- the command ---------------------------------------------------------------------------


@pytest.fixture
def verify_cli(monkeypatch: pytest.MonkeyPatch) -> None:
    mods = tuple(encircle.cli.COMMAND_MODULES)
    if "encircle.cli.verify" not in mods:
        monkeypatch.setattr(encircle.cli, "COMMAND_MODULES", (*mods, "encircle.cli.verify"))


@pytest.mark.slow
@pytest.mark.usefixtures("verify_cli")
def test_cli_verify_direct_charge_exit_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["verify", "--strategy", "direct-charge", "--budget", "20", "--stop-on-violation"]
    argv += ["--seed-evaders", "straight,widest-gap", "--horizon-exhaustive", "1"]
    assert main([*argv, "--out", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "VIOLATION" in out
    stem = tmp_path / "paper-direct-charge-verify-seed0"
    ep = load_episode(stem.with_suffix(".npz"))
    assert not ep.encirclement_kept
    assert json.loads(Path(f"{stem}-report.json").read_text())["violation_found"]
    assert stem.with_suffix(".png").read_bytes().startswith(b"\x89PNG")


@pytest.mark.usefixtures("verify_cli")
def test_cli_verify_egp_tmpc_exit_0(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["verify", "--budget", "3", "--norm", "2", "--no-plot", "--format", "json"]
    argv += ["--seed-evaders", "none"]
    assert main([*argv, "--out", str(tmp_path), "--quiet", "--max-steps", "40"]) == 0
    lines = capsys.readouterr().out.split()
    stem = tmp_path / "paper-norm2-egp-tmpc-verify-seed0"
    assert lines == [f"{stem}.json", f"{stem}-report.json"]
    assert load_episode(lines[0]).scenario.norm == "2"


@pytest.mark.usefixtures("verify_cli")
@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--budget", "0"], "budget"),
        (["--strategy", "nope"], "unknown strategy"),
        (["--tail", "nope"], "unknown evader"),
        (["--scenario", "nope"], "unknown scenario"),
        (["--time-limit", "-2"], "time_limit"),
        (["--seed", "-1"], "seed"),
        (["--seed-evaders", "widest-gap,nope"], "unknown evader"),
    ],
)
def test_cli_verify_bad_input(
    argv: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["verify", *argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("encircle: error: ") and needle in err[0]


def test_verify_commands_module_is_light() -> None:
    import subprocess
    import sys

    code = (
        "import sys, encircle.cli.verify; "
        "bad = [m for m in ('matplotlib', 'pandas', 'dask', 'gymnasium', 'pettingzoo', "
        "'encircle.verify') if m in sys.modules]; print(bad)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
