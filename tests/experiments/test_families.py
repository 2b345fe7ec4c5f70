"""Scenario families: the precondition, the family shapes, determinism and errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from encircle.errors import ScenarioError, ValidationError
from encircle.experiments.families import (
    CLUSTER_ARC,
    FAMILIES,
    RING_RADIAL_NOISE,
    RING_RADIUS,
    sample_scenario,
)
from encircle.geometry import angles, geom_tol, hull_margin, max_angular_gap, nearest_distance
from encircle.scenario import Scenario, TubeSettings

DRAWS = 100


def test_families_constant() -> None:
    assert FAMILIES == ("uniform", "ring", "clustered", "near-degenerate")


@pytest.mark.slow
@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("n", [4, 5, 8])
def test_every_draw_satisfies_the_precondition(family: str, n: int) -> None:
    rng = np.random.default_rng(1000 + n)
    for _ in range(DRAWS):
        sc = sample_scenario(family, rng, n_pursuers=n)
        assert sc.n_pursuers == n
        margin = hull_margin(sc.pursuers, sc.evader)
        assert margin > geom_tol(sc.pursuers, sc.evader)  # strictly inside
        assert max_angular_gap(sc.pursuers, sc.evader) < math.pi
        assert nearest_distance(sc.pursuers, sc.evader) > sc.capture_radius
        assert sc.name == f"{family}-n{n}"


def test_paper_settings_by_default_and_base_overrides() -> None:
    sc = sample_scenario("uniform", np.random.default_rng(0), speed_ratio=1.25, norm="2")
    paper = Scenario.paper()
    assert sc.evader_speed == paper.evader_speed == 1.0
    assert sc.pursuer_speed == 1.25
    assert sc.capture_radius == paper.capture_radius and sc.tube == paper.tube
    assert sc.norm == "2" and sc.max_steps == paper.max_steps
    base = paper.with_(evader_speed=2.0, capture_radius=3.0, tube=TubeSettings(horizon=4))
    sc2 = sample_scenario("ring", np.random.default_rng(0), speed_ratio=1.5, base=base)
    assert sc2.pursuer_speed == 3.0 and sc2.capture_radius == 3.0
    assert sc2.tube.horizon == 4


@pytest.mark.parametrize("family", FAMILIES)
def test_same_generator_state_same_positions(family: str) -> None:
    a = sample_scenario(family, np.random.default_rng(42))
    b = sample_scenario(family, np.random.default_rng(42), speed_ratio=1.0, norm="2")
    c = sample_scenario(family, np.random.default_rng(43))
    assert a.pursuers.tobytes() == b.pursuers.tobytes()
    assert a.evader.tobytes() == b.evader.tobytes()
    assert a.pursuers.tobytes() != c.pursuers.tobytes()


def test_ring_shape() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        sc = sample_scenario("ring", rng, n_pursuers=6)
        assert np.all(sc.evader == 0.0)
        r = np.hypot(*sc.pursuers.T)
        assert np.all(r >= RING_RADIUS * (1 - RING_RADIAL_NOISE) - 1e-9)
        assert np.all(r <= RING_RADIUS * (1 + RING_RADIAL_NOISE) + 1e-9)
        # one pursuer per angular slot, up to the jitter: gaps stay well below pi
        assert max_angular_gap(sc.pursuers) < 2 * math.pi / 6 * (1 + 2 * 0.35) + 1e-9


def test_clustered_pursuers_leave_an_open_side() -> None:
    rng = np.random.default_rng(4)
    for _ in range(50):
        sc = sample_scenario("clustered", rng)
        # all bearings inside an arc of CLUSTER_ARC: the largest gap is at least the rest
        assert max_angular_gap(sc.pursuers, sc.evader) >= 2 * math.pi - CLUSTER_ARC - 1e-9


def test_near_degenerate_evader_is_within_one_step_of_an_edge() -> None:
    rng = np.random.default_rng(5)
    margins = []
    for _ in range(100):
        sc = sample_scenario("near-degenerate", rng)
        margins.append(hull_margin(sc.pursuers, sc.evader))
    m = np.array(margins)
    assert np.all(m > 0) and np.all(m <= 1.0 + 1e-9)  # u_e = 1
    assert m.min() < 0.1  # some very close to the edge
    far = [hull_margin(*_uniform(rng)) for _ in range(100)]
    assert np.median(far) > 5 * np.median(m)


def _uniform(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    sc = sample_scenario("uniform", rng)
    return sc.pursuers, sc.evader


def test_angles_of_uniform_draws_cover_the_circle() -> None:
    rng = np.random.default_rng(6)
    a = np.concatenate([angles(sample_scenario("uniform", rng).pursuers) for _ in range(50)])
    hist, _ = np.histogram(a, bins=8, range=(0, 2 * math.pi))
    assert hist.min() > 0


def test_bad_arguments_name_the_field() -> None:
    rng = np.random.default_rng(0)
    with pytest.raises(ValidationError, match=r"family must be one of .*'blob'"):
        sample_scenario("blob", rng)
    with pytest.raises(ValidationError, match=r"rng must be a numpy\.random\.Generator"):
        sample_scenario("ring", 0)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="n_pursuers must be >= 3, got 2"):
        sample_scenario("ring", rng, n_pursuers=2)
    with pytest.raises(ValidationError, match="speed_ratio must be > 0"):
        sample_scenario("ring", rng, speed_ratio=0.0)
    with pytest.raises(ValidationError, match="norm must be one of"):
        sample_scenario("ring", rng, norm="1")
    with pytest.raises(ScenarioError, match="evader_speed of the base scenario must be > 0"):
        sample_scenario("ring", rng, base=Scenario.paper().with_(evader_speed=0.0))


def test_unsatisfiable_settings_stop_after_bounded_tries() -> None:
    base = Scenario.paper().with_(capture_radius=500.0)  # larger than the arena
    with pytest.raises(ScenarioError, match=r"no draw in 1000 tries"):
        sample_scenario("uniform", np.random.default_rng(0), base=base)


def test_the_guarantee_sampler_counts_its_rejections_by_reason() -> None:
    from collections import Counter

    from encircle.experiments.families import sample_encircled_start

    seen: Counter[str] = Counter()
    rng = np.random.default_rng(0)
    for _ in range(10):
        sample_encircled_start(rng, near_edge=0.0, rejections=seen)  # evader anywhere
    assert seen["not strictly encircled or captured"] > 0
    assert set(seen) <= {"not strictly encircled or captured", "no EGP", "tube cannot start"}
