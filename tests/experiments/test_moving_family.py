"""The ``"moving"`` family: encircled starts with random initial velocities (issue 15)."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from encircle.errors import PlanError, ScenarioError, ValidationError
from encircle.experiments.executors import play
from encircle.experiments.families import (
    MOVING_FAMILIES,
    MOVING_VELOCITY_SCALE,
    sample_scenario,
    uniform_ball,
)
from encircle.experiments.plan import PLAN_SCHEMA, SAMPLER_VERSION, Axes, Plan, load_plan
from encircle.scenario import Scenario

U_P = 1.2
DI_BASE = Scenario.paper().with_(
    pursuer_speed=U_P, dynamics="double-integrator", accel_limit=0.3, max_steps=400
)


def _draw(seed: int, norm: str, scale: float = MOVING_VELOCITY_SCALE) -> Scenario:
    return sample_scenario(
        "moving",
        np.random.default_rng(seed),
        n_pursuers=5,
        speed_ratio=U_P,
        norm=norm,
        base=DI_BASE,
        velocity_scale=scale,
    )


def test_moving_is_a_family_of_its_own() -> None:
    assert MOVING_FAMILIES == ("moving",)
    assert 0.0 < MOVING_VELOCITY_SCALE <= 1.0


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_same_seed_same_start_bit_for_bit(norm: str) -> None:
    a, b, c = _draw(11, norm), _draw(11, norm), _draw(12, norm)
    assert np.array_equal(a.pursuers, b.pursuers)
    assert np.array_equal(a.evader, b.evader)
    assert np.array_equal(a.pursuer_velocities, b.pursuer_velocities)
    assert not np.array_equal(a.pursuer_velocities, c.pursuer_velocities)


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_starts_are_encircled_and_velocities_within_the_stated_ball(norm: str) -> None:
    for seed in range(4):
        sc = _draw(seed, norm)
        assert sc.dynamics == "double-integrator" and sc.accel_limit == 0.3
        assert sc.pursuer_speed == U_P and sc.norm == norm and sc.name == "moving-n5"
        V = np.asarray(sc.pursuer_velocities)
        speeds = np.max(np.abs(V), axis=1) if norm == "inf" else np.sqrt((V**2).sum(axis=1))
        assert np.all(speeds <= MOVING_VELOCITY_SCALE * U_P)  # no tolerance: a closed ball
        assert np.any(speeds > 0)
        # strictly inside the hull, by scipy's facets (independent of encircle.geometry)
        hull = ConvexHull(sc.pursuers)
        assert np.all(hull.equations[:, :2] @ sc.evader + hull.equations[:, 2] < 0)
        assert np.min(np.hypot(*(sc.pursuers - sc.evader).T)) > sc.capture_radius


def test_velocity_draws_change_nothing_but_the_velocities() -> None:
    """The positions are the encircled start of the same stream, whatever the scale."""
    a, b = _draw(5, "inf", 0.1), _draw(5, "inf", 0.9)
    assert np.array_equal(a.pursuers, b.pursuers) and np.array_equal(a.evader, b.evader)
    # the same uniforms, scaled (equal up to the rounding of -r + 2r u)
    assert np.allclose(a.pursuer_velocities * 9.0, b.pursuer_velocities, rtol=1e-12, atol=1e-15)
    assert not np.any(_draw(5, "inf", 0.0).pursuer_velocities)


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_uniform_ball_is_uniform_and_closed(norm: str) -> None:
    """Monte Carlo: the inner ball of half the radius holds a quarter of the points."""
    n, r = 40_000, 0.6
    v = uniform_ball(np.random.default_rng(3), n, r, norm)
    size = np.max(np.abs(v), axis=1) if norm == "inf" else np.hypot(v[:, 0], v[:, 1])
    assert v.shape == (n, 2) and np.all(size <= r)
    inner = float(np.mean(size <= r / 2))
    sigma = np.sqrt(0.25 * 0.75 / n)
    assert abs(inner - 0.25) < 4 * sigma
    assert np.all(np.abs(v.mean(axis=0)) < 4 * r / np.sqrt(n))
    # radius = u_p exactly: rounding never leaves the ball
    w = uniform_ball(np.random.default_rng(4), 5000, 1.2, "2")
    assert np.all(np.hypot(w[:, 0], w[:, 1]) <= 1.2)


def test_bad_arguments_name_the_field() -> None:
    with pytest.raises(ScenarioError, match="double-integrator"):
        sample_scenario("moving", np.random.default_rng(0), speed_ratio=1.2)
    with pytest.raises(ValidationError, match="velocity_scale"):
        _draw(0, "inf", 1.5)
    with pytest.raises(ValidationError, match="radius"):
        uniform_ball(np.random.default_rng(0), 3, -1.0, "inf")
    with pytest.raises(ValidationError, match="norm"):
        uniform_ball(np.random.default_rng(0), 3, 1.0, "1")


def test_the_built_in_plan_loads_round_trips_and_is_double_integrator() -> None:
    plan = load_plan("double-integrator")
    assert plan.axes.family == ("moving",)
    assert plan.axes.norm == ("inf", "2") and plan.axes.speed_ratio == (1.2,)
    assert plan.axes.strategy == ("egp-tmpc", "voronoi", "direct-charge")
    assert plan.base.dynamics == "double-integrator" and plan.base.accel_limit == 0.3
    again = Plan.from_toml_text(plan.to_toml())
    assert again.fingerprint == plan.fingerprint
    assert again.base.dynamics == "double-integrator" and again.velocity_scale == 0.5
    spec = next(iter(plan.episodes()))
    sc = spec.scenario()
    assert sc.double_integrator and sc.pursuer_velocities is not None


def test_single_integrator_fingerprints_are_unchanged() -> None:
    """The old formula, written out: no dynamics, accel_limit or velocity_scale keys."""
    plan = load_plan("smoke")
    d = plan.base.to_dict()
    data = {
        "schema": PLAN_SCHEMA,
        "sampler": SAMPLER_VERSION,
        "seed": plan.seed,
        "scenario": {k: d[k] for k in ("evader_speed", "capture_radius", "max_steps", "tube")},
        "strategy_options": {k: dict(v) for k, v in plan.strategy_options.items()},
        "evader_options": {k: dict(v) for k, v in plan.evader_options.items()},
    }
    text = json.dumps(data, sort_keys=True, separators=(",", ":"))
    assert plan.fingerprint == hashlib.sha256(text.encode("utf-8")).hexdigest()
    other = Plan(name="x", seeds=1, base=DI_BASE, axes=Axes(family=("moving",), speed_ratio=(1.2,)))
    scaled = Plan(
        name="x",
        seeds=1,
        base=DI_BASE,
        axes=Axes(family=("moving",), speed_ratio=(1.2,)),
        velocity_scale=0.25,
    )
    assert other.fingerprint != scaled.fingerprint != plan.fingerprint


def test_plan_refuses_inconsistent_double_integrator_settings() -> None:
    with pytest.raises(PlanError, match=r"scenario\.dynamics"):
        Plan(name="x", seeds=1, axes=Axes(family=("moving",)))
    with pytest.raises(PlanError, match="speed_ratio"):
        Plan(name="x", seeds=1, base=DI_BASE, axes=Axes(family=("moving",), speed_ratio=(1.0,)))
    with pytest.raises(PlanError, match="velocity_scale"):
        Plan(
            name="x",
            seeds=1,
            base=DI_BASE,
            axes=Axes(family=("moving",), speed_ratio=(1.2,)),
            velocity_scale=1.5,
        )
    with pytest.raises(PlanError, match="unknown field"):
        Plan.from_toml_text(
            'name = "x"\nseeds = 1\n[scenario]\ndynamics = "double-integrator"\n'
            "accel_limit = 0.3\npursuer_velocities = [[0.0, 0.0]]\n"
        )


def test_a_refused_start_is_recorded_not_dropped() -> None:
    """egp-tmpc's 'cannot start' is an ``"infeasible"`` row, and the baselines still play.

    Replicate 0 of the built-in plan is outside the double-integrator tube's feasibility
    region (the sweep's 30 refusals in 36 egp-tmpc episodes include it).
    """
    plan = load_plan("double-integrator").select(
        norm="inf", evader="straight", strategy=["egp-tmpc", "direct-charge"]
    )
    specs = [s for s in plan.episodes() if s.replicate == 0]
    refused = play(specs[0])
    assert specs[0].strategy == "egp-tmpc"
    assert refused.status == "infeasible" and refused.steps == 0 and not refused.captured
    assert "cannot start" in (refused.message or "")
    baseline = play(specs[1])
    assert baseline.status == "played" and baseline.steps > 0
