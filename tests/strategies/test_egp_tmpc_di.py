"""egp-tmpc with double-integrator pursuers, and the baselines under the same dynamics."""

from __future__ import annotations

import numpy as np
import pytest

from encircle.errors import InfeasibleError, ValidationError
from encircle.evaders import EVADERS
from encircle.observation import Observation
from encircle.scenario import Scenario
from encircle.sets import InputSet
from encircle.simulate import simulate
from encircle.strategies import EGPTubeMPC, EGPTubeMPCDI, make_strategy
from encircle.strategies._di_tracking import track_velocity
from encircle.strategies.egp_tmpc_di import intercept_velocity
from encircle.testing import check_strategy

NORMS = ("inf", "2")


def di_paper(norm: str = "inf", **kw) -> Scenario:
    return Scenario.paper(norm).with_(
        dynamics="double-integrator", accel_limit=0.3, pursuer_speed=1.2, **kw
    )


def start(sc: Scenario, **options) -> EGPTubeMPCDI:
    s = make_strategy("egp-tmpc", sc, **options)
    assert isinstance(s, EGPTubeMPCDI)
    obs = Observation.make(0, sc.evader, sc.pursuers, sc.pursuer_velocities)
    s.reset(obs, sc.limits, np.random.default_rng(0))
    return s


def assert_guarantee(ep) -> None:
    info = ep.info
    assert ep.encirclement_kept
    assert ep.solver_failures == 0
    assert info["rpi_violations"] == 0
    assert info["shift_violations"] == 0
    assert info["state_violations"] == 0
    # every guardian-step after t = 0 had its invariance checked
    assert info["shift_checks"] == len(info["guardians"]) * (ep.steps - 1)
    V = ep.scenario.limits.pursuer
    assert np.all(V.norm_of(ep.pursuer_velocities) <= V.radius)
    A = InputSet(ep.scenario.accel_limit, ep.scenario.norm)
    assert np.all(A.norm_of(ep.pursuer_inputs) <= A.radius)


def test_dispatch_by_dynamics():
    assert isinstance(make_strategy("egp-tmpc", Scenario.paper()), EGPTubeMPC)
    assert isinstance(make_strategy("egp-tmpc", di_paper()), EGPTubeMPCDI)
    with pytest.raises(ValidationError, match=r"egp-tmpc-paper.*use 'egp-tmpc'"):
        make_strategy("egp-tmpc-paper", di_paper())


def test_conformance_of_the_double_integrator_egp_tmpc():
    check_strategy("egp-tmpc", scenarios=[di_paper("inf")], steps=6)


@pytest.mark.slow
def test_conformance_of_every_strategy_under_double_integrators():
    scenarios = [di_paper("inf"), di_paper("2", pursuer_velocities=np.full((5, 2), 0.3))]
    for name in ("egp-tmpc", "voronoi", "direct-charge"):
        check_strategy(name, scenarios=scenarios, steps=12)


@pytest.mark.parametrize("norm", NORMS)
def test_first_steps_keep_the_guarantee_and_report_the_tube(norm):
    sc = di_paper(norm, pursuer_velocities=np.full((5, 2), 0.2), max_steps=40)
    ep = simulate(sc, "egp-tmpc", "widest-gap", seed=0)
    assert_guarantee(ep)
    tube = ep.info["tube"]
    assert tube["velocity_extent"] >= 1.0 and tube["position_extent"] > 1.0
    assert tube["velocity_room"] > 0 and tube["input_room"] > 0
    assert ep.info["dynamics"] == "double-integrator"


def test_a_refused_start_names_the_guardian_why_and_what_works():
    sc = di_paper(pursuer_velocities=np.tile([1.2, 0.0], (5, 1)))
    with pytest.raises(InfeasibleError) as exc:
        start(sc)
    msg = str(exc.value)
    assert "\n" not in msg
    assert "guardian 0" in msg and "too close to pursuer_speed" in msg
    assert "what would work: pursuer 0 starting at rest" in msg
    # and the suggestion works for that guardian: the refusal moves on to another sector
    V = np.tile([1.2, 0.0], (5, 1))
    V[0] = 0.0
    with pytest.raises(InfeasibleError) as exc:
        start(di_paper(pursuer_velocities=V))
    assert "guardian 0" not in str(exc.value) and "sector 1" in str(exc.value)
    start(di_paper())  # all at rest: starts


def test_a_larger_acceleration_is_suggested_when_it_works():
    # guardian 0 at (10, 90) moving fast toward the ray of its sector, evader at the origin
    sc = di_paper(pursuer_velocities=np.tile([1.19, 0.0], (5, 1)) * [[1], [0], [0], [0], [0]])
    try:
        start(sc)
    except InfeasibleError as exc:
        msg = str(exc)
        assert "what would work" in msg
        if "accel_limit >=" in msg:
            bigger = float(msg.split("accel_limit >= ")[1].split(";")[0].split()[0])
            start(sc.with_(accel_limit=bigger))


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"accel_limit": 0.02}, r"accel_limit must be >= 0\.047"),
        ({"pursuer_speed": 1.000001}, r"pursuer_speed must be > 1\.0000"),
    ],
)
def test_bad_bounds_say_what_would_work(changes, match):
    with pytest.raises(ValidationError, match=match):
        start(di_paper().with_(**changes))


def test_margin_and_noise_are_refused():
    with pytest.raises(ValidationError, match="encirclement_margin"):
        start(di_paper(encirclement_margin=0.5))
    s = make_strategy("egp-tmpc", di_paper())
    limits = di_paper().limits
    noisy = type(limits)(
        pursuer=limits.pursuer,
        evader=limits.evader,
        capture_radius=limits.capture_radius,
        position_noise=0.1,
        accel_limit=0.3,
    )
    sc = di_paper()
    obs = Observation.make(0, sc.evader, sc.pursuers, sc.pursuer_velocities)
    with pytest.raises(ValidationError, match="noise"):
        s.reset(obs, noisy, np.random.default_rng(0))
    with pytest.raises(ValidationError, match="accel_limit"):
        s.reset(obs, Scenario.paper().limits, np.random.default_rng(0))


@pytest.mark.parametrize("norm", NORMS)
def test_velocity_tracking_keeps_the_velocity_bound(norm):
    """v + sat_A(v_des - v) in V for v, v_des in V (the convexity proof), on 20,000 draws."""
    rng = np.random.default_rng(7)
    V, A = InputSet(1.2, norm), InputSet(0.3, norm)
    v = V.project(rng.uniform(-1.5, 1.5, size=(20_000, 2)))
    v_des = V.project(rng.uniform(-1.5, 1.5, size=(20_000, 2)))
    a = track_velocity(v_des, v, A)
    # exact for the box (clipping is exact); the disk's scaling within a few roundings
    tol = 0.0 if norm == "inf" else 4.0 * np.finfo(float).eps
    assert np.all(A.norm_of(a) <= 0.3 * (1 + tol))
    new = v + a
    assert np.all(V.norm_of(new) <= 1.2 * (1 + tol))
    # the closest reachable velocity to v_des (brute force over the acceleration set)
    grid = A.project(rng.uniform(-0.3, 0.3, size=(4000, 2)))
    for k in range(50):
        best = np.min(np.hypot(*(v[k] + grid - v_des[k]).T))
        assert np.hypot(*(new[k] - v_des[k])) <= best + 1e-12


def test_intercept_meets_a_straight_evader():
    """Aim ``d + w tau`` with ``||d + w tau||_2 = u_p tau``: met in tau steps at full speed."""
    U = InputSet(1.2, "2")
    d, w = np.array([30.0, -10.0]), np.array([0.0, 1.0])
    u = intercept_velocity(d, w, U)
    assert np.isclose(np.hypot(*u), 1.2)
    # both move straight: the distance at the meeting time is 0
    a, b, c = 1.2**2 - w @ w, d @ w, d @ d
    tau = (b + np.sqrt(b * b + a * c)) / a
    np.testing.assert_allclose(d + w * tau - u * tau, 0.0, atol=1e-9)


def test_same_seed_same_bits():
    sc = di_paper("2", pursuer_velocities=np.full((5, 2), -0.1), max_steps=12)
    a = simulate(sc, "egp-tmpc", "random", seed=11)
    b = simulate(sc, "egp-tmpc", "random", seed=11)
    np.testing.assert_array_equal(a.pursuers, b.pursuers)
    np.testing.assert_array_equal(a.pursuer_inputs, b.pursuer_inputs)
    assert a.info == b.info


@pytest.mark.slow
@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize("evader", EVADERS.names())
def test_paper_scenario_encirclement_kept_until_capture(norm, evader):
    """The issue's acceptance game: u_p 1.2, a_max 0.3, u_e 1, every built-in evader."""
    ep = simulate(di_paper(norm), "egp-tmpc", evader, seed=0)
    assert ep.captured
    assert_guarantee(ep)


@pytest.mark.slow
@pytest.mark.parametrize("norm", NORMS)
def test_baselines_run_under_the_same_dynamics(norm):
    for name in ("voronoi", "direct-charge"):
        ep = simulate(di_paper(norm), name, "widest-gap", seed=0)
        V = ep.scenario.limits.pursuer
        assert np.all(V.norm_of(ep.pursuer_velocities) <= V.radius)
        A = InputSet(0.3, norm)
        assert np.all(A.norm_of(ep.pursuer_inputs) <= 0.3)


@pytest.mark.slow
def test_an_optimal_answer_outside_a_row_is_rejected_and_rescued():
    """Regression: DAQP once reported "optimal" 2e-5 outside a lifted error row (disk,
    max-min evader, steps 12-20), which put the real error outside F (confirmed by the
    LP of ErrorSet.contains). The row check rejects such answers and a verified one is used.
    """
    ep = simulate(di_paper("2", max_steps=22), "egp-tmpc", "max-min", seed=0)
    assert ep.info["rejected"] >= 1
    assert ep.info["rescued"] == ep.info["rejected"]
    assert_guarantee(ep)


@pytest.mark.slow
def test_a_solve_that_uses_part_of_a_rows_room_keeps_the_guarantee():
    """Regression (campaign start, disk): DAQP at primal_tol 1e-10 stopped with exit flag 4
    7.7e-9 outside a lifted error row (0.78 of the row's room ``ERROR_SHRINK * h``, so the
    lifted error is still in F_1) and HiGHS failed there; this once fell back to the
    shifted plan. No fallback remains, and the per-step checks all hold.
    """
    sc = Scenario(
        pursuers=[
            [15.601849464917322, -9.597012998710767],
            [-65.79040688531472, 54.04250218254322],
            [72.32455347826911, 72.72073467707077],
            [0.37755697732855253, -43.00008974642111],
            [-24.00287022996048, -13.996076768194385],
        ],
        evader=[11.925274968479656, 35.62164587405968],
        pursuer_speed=1.2,
        evader_speed=1.0,
        capture_radius=5.0,
        norm="2",
        dynamics="double-integrator",
        accel_limit=0.3,
        pursuer_velocities=[
            [-0.08305922858412985, 0.5519880434808497],
            [0.25440990159458277, -0.13182529344405036],
            [-0.2414367232870989, 0.16649186792770165],
            [-0.3001957566494512, 0.3427637921586696],
            [0.2068115541898947, -0.47061903447700854],
        ],
    )
    ep = simulate(sc, "egp-tmpc", "straight", seed=17)
    assert ep.captured
    assert ep.info["rescued"] == ep.info["rejected"]
    assert_guarantee(ep)


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_the_recorded_nominal_is_within_the_tube_of_the_real_guardian(norm):
    """Every step's z_0 is recorded, and the real position lies in z_0 + F's position extent."""
    s = Scenario.paper(norm).with_(dynamics="double-integrator", accel_limit=0.3, pursuer_speed=1.2)
    ep = simulate(s, "egp-tmpc", "straight", seed=0, max_steps=40)
    tube = ep.info["tube"]
    Z = np.asarray(tube["nominal"])
    g = sorted(ep.info["guardians"])
    assert Z.shape == (ep.steps, len(g), 2)
    gap = InputSet(1.0, norm).norm_of(ep.pursuers[: ep.steps, g] - Z)
    assert float(gap.max()) <= tube["position_extent"]
