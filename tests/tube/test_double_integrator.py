"""The double-integrator tube MPC: dynamics, closed loop, feasibility region, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from encircle.dynamics.double_integrator import DOUBLE_INTEGRATOR, DoubleIntegrator, di_matrices
from encircle.errors import EncircleError, InfeasibleError, UsageError, ValidationError
from encircle.tube.double_integrator import DITube

NORMS = ("inf", "2")
U_P, A_MAX, U_E = 1.2, 0.3, 1.0


def sector(start_deg: float, width_deg: float) -> np.ndarray:
    """The cone between two rays, as partition.AnglePartition.halfplanes writes it."""
    s, e = math.radians(start_deg), math.radians(start_deg + width_deg)
    return np.array([[math.sin(s), -math.cos(s)], [-math.sin(e), math.cos(e)]])


def make_tube(norm: str, **kw) -> DITube:
    args = {"pursuer_speed": U_P, "accel_limit": A_MAX, "evader_speed": U_E, "norm": norm}
    args.update(kw)
    return DITube(sector(20.0, 90.0), **args)


def unit_rows(rng: np.random.Generator, n: int, dim: int = 4) -> np.ndarray:
    c = rng.normal(size=(n, dim))
    return c / np.linalg.norm(c, axis=1)[:, None]


# -- the dynamics ----------------------------------------------------------------------------
def test_exact_discretisation_against_the_matrix_exponential():
    """Zero-order hold of p'' = a: expm of the augmented generator [[0, I, 0], [0, 0, I], 0]."""
    M = np.zeros((6, 6))
    M[0:2, 2:4] = np.eye(2)
    M[2:4, 4:6] = np.eye(2)
    E = expm(M)
    A, B = DOUBLE_INTEGRATOR.matrices()
    np.testing.assert_allclose(A, E[0:4, 0:4], rtol=0, atol=1e-14)
    np.testing.assert_allclose(B, E[0:4, 4:6], rtol=0, atol=1e-14)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(5, 3, 4))
    a = rng.normal(size=(5, 3, 2))
    np.testing.assert_allclose(DOUBLE_INTEGRATOR.step(x, a), x @ A.T + a @ B.T, atol=1e-14)
    out = x.copy()
    assert DOUBLE_INTEGRATOR.step(out, a, out=out) is out
    np.testing.assert_array_equal(out, DOUBLE_INTEGRATOR.step(x, a))


def test_dynamics_interface():
    di = DoubleIntegrator()
    assert di.state_dim == 4 and di.name == "double-integrator"
    x = di.initial_state(np.array([[1.0, 2.0], [3.0, 4.0]]))
    np.testing.assert_array_equal(x, [[1, 2, 0, 0], [3, 4, 0, 0]])
    x = di.initial_state(np.array([1.0, 2.0]), velocity=[0.5, -0.5])
    np.testing.assert_array_equal(di.position(x), [1, 2])
    np.testing.assert_array_equal(di.velocity(x), [0.5, -0.5])
    with pytest.raises(ValidationError, match="velocity"):
        di.initial_state(np.zeros((3, 2)), velocity=np.zeros((2, 2)))
    with pytest.raises(ValidationError, match="finite"):
        di.initial_state(np.array([np.nan, 0.0]))
    with pytest.raises(ValidationError, match="acceleration"):
        di.step(x, np.zeros(3))


# -- closed loop ---------------------------------------------------------------------------------
def run(tube: DITube, x0: np.ndarray, evader, steps: int, rng: np.random.Generator):
    """Closed loop of guardian and evader in the relative frame; checks every step."""
    A, B = di_matrices()
    F = tube.error_set
    dirs = unit_rows(rng, 300)
    h = F.support(dirs)
    x = x0.copy()
    step = tube.reset(x)
    track = [x.copy()]
    for t in range(steps):
        s = x - step.z0
        # the error is in F: the QP's lifting proves it (to rounding in the reconstruction
        # s = M y), support functions confirm it
        assert step.y is not None and F.certificate_violation(s, step.y) <= 1e-12, t
        assert np.all(dirs @ s <= h * (1 + 1e-9) + 1e-12), t
        # constraints of the real system, with no tolerance
        assert np.all(tube.A_sec @ x[0:2] <= 0.0), t
        assert float(tube.speed_set.norm_of(x[2:4])) <= U_P, t
        assert float(tube.accel_set.norm_of(step.a)) <= A_MAX, t
        w = tube.W.project(evader(t, x))
        x = A @ x + B @ step.a + np.concatenate([-w, np.zeros(2)])
        step = tube.control(x)
        track.append(x.copy())
    return np.array(track)


def evaders(norm: str, A_sec: np.ndarray, rng: np.random.Generator):
    """Extreme-point and adversarial evaders (w is the evader's step; q moves by -w)."""
    W_ext = (
        np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float)
        if norm == "inf"
        else np.column_stack([np.cos(np.arange(16) * np.pi / 8), np.sin(np.arange(16) * np.pi / 8)])
    )

    def extreme(t, x):
        return U_E * W_ext[rng.integers(len(W_ext))]

    def toward_nearest_ray(t, x):
        # maximise a_j . q(t+1) for the ray the guardian is closest to: w = -argmax a_j . w'
        j = int(np.argmax(A_sec @ x[0:2]))
        return -W_ext[int(np.argmax(W_ext @ A_sec[j]))] * U_E

    def switching(t, x):
        # run straight away along a ray, then dodge across the sector, every 40 steps
        j = (t // 40) % 2
        return -W_ext[int(np.argmax(W_ext @ A_sec[j]))] * U_E

    return {"extreme": extreme, "nearest-ray": toward_nearest_ray, "switching": switching}


@pytest.mark.parametrize("norm", NORMS)
@pytest.mark.parametrize("kind", ["extreme", "nearest-ray", "switching"])
def test_recursive_feasibility_and_constraints_in_closed_loop(norm, kind):
    rng = np.random.default_rng([NORMS.index(norm), len(kind)])
    tube = make_tube(norm)
    A_sec = tube.A_sec
    evader = evaders(norm, A_sec, rng)[kind]
    start = 40.0 * np.array([math.cos(math.radians(65.0)), math.sin(math.radians(65.0))])
    track = run(tube, np.concatenate([start, [0.0, 0.0]]), evader, 200, rng)
    assert tube.failures == 0
    # the adversaries do push the guardian to its sector's boundary
    if kind != "extreme":
        assert float(np.max(A_sec @ track[:, 0:2].T)) > -1.0


@pytest.mark.parametrize("norm", NORMS)
def test_guardian_closes_in_on_a_still_evader(norm):
    tube = make_tube(norm)
    rng = np.random.default_rng(1)
    x0 = np.array([90.0 * math.cos(math.radians(40.0)), 90.0 * math.sin(math.radians(40.0)), 0, 0])
    track = run(tube, x0, lambda t, x: np.zeros(2), 250, rng)
    dist = np.linalg.norm(track[:, 0:2], axis=1)
    # it ends at rest at the apex of the tightened sector (computed independently)
    A_sec, b, _ = tube.tightened_state_set()
    apex = np.linalg.solve(A_sec, b)
    np.testing.assert_allclose(track[-1, 0:2], apex, atol=1e-6)
    np.testing.assert_allclose(track[-1, 2:4], 0.0, atol=1e-7)
    assert dist[-1] < 0.3 * dist[0]
    assert np.all(np.diff(dist[:30]) < 0)  # straight in, without backing off


def test_fallback_shifts_the_plan_and_keeps_the_guarantee():
    rng = np.random.default_rng(3)
    tube = make_tube("inf")
    evader = evaders("inf", tube.A_sec, rng)["nearest-ray"]
    A, B = di_matrices()
    F = tube.error_set
    dirs = unit_rows(rng, 300)
    h = F.support(dirs)
    x = np.array([10.0, 30.0, 0.0, 0.0])
    step = tube.reset(x)
    tube.inject_failures(6)
    sources = []
    for t in range(30):
        s = x - step.z0
        assert np.all(dirs @ s <= h * (1 + 1e-9) + 1e-12)
        assert np.all(tube.A_sec @ x[0:2] <= 0.0)
        assert float(tube.accel_set.norm_of(step.a)) <= A_MAX
        x = A @ x + B @ step.a + np.concatenate([-evader(t, x), np.zeros(2)])
        step = tube.control(x)
        sources.append(step.source)
    assert sources[:6] == ["shifted"] * 6
    assert set(sources[6:]) == {"qp"}
    assert tube.failures == 6


def test_failure_at_the_reset_state_keeps_the_plan():
    tube = make_tube("2")
    x = np.array([10.0, 30.0, 0.0, 0.0])
    first = tube.reset(x)
    tube.inject_failures(1)
    again = tube.control(x)
    assert again.source == "kept" and again.failed
    np.testing.assert_array_equal(again.a, first.a)


def test_same_inputs_same_bits():
    def once():
        rng = np.random.default_rng(9)
        tube = make_tube("2")
        return run(
            tube,
            np.array([5.0, 40.0, 0.1, -0.2]),
            evaders("2", tube.A_sec, rng)["extreme"],
            60,
            rng,
        )

    np.testing.assert_array_equal(once(), once())


def test_control_before_reset():
    with pytest.raises(UsageError):
        make_tube("inf").control(np.zeros(4))


# -- feasibility region ------------------------------------------------------------------------
def test_can_start_reports_why():
    tube = DITube(sector(0.0, 90.0), pursuer_speed=U_P, accel_limit=A_MAX, evader_speed=U_E)
    assert tube.can_start([60.0, 40.0]) == (True, "", "ok")
    assert tube.can_start([60.0, -1.0]).kind == "outside"
    assert tube.can_start([60.0, 40.0], [1.25, 0.0]).kind == "speed"
    too_close_to_speed = tube.can_start([60.0, 40.0], [1.2, 0.0])
    assert too_close_to_speed.kind == "speed"
    assert "pursuer_speed=1.2" in too_close_to_speed.reason
    near_ray = tube.can_start([100.0, 3.0])
    assert near_ray.kind == "boundary" and "distances to the boundary lines" in near_ray.reason
    # far from the apex a guardian at rest needs less than the tube's reach (x - z_0 is
    # chosen in F), but some distance; moving toward the ray it needs more
    reach = -tube.sector_bounds[0]
    assert tube.can_start([100.0, 0.6 * reach]).ok
    assert not tube.can_start([100.0, 0.3 * reach]).ok
    assert not tube.can_start([100.0, 0.6 * reach], [0.0, -1.0]).ok
    assert tube.can_start([100.0, 1.5 * reach], [0.0, -1.0]).ok
    # a horizon too short to brake
    short = DITube(
        sector(0.0, 90.0), pursuer_speed=U_P, accel_limit=A_MAX, evader_speed=U_E, horizon=1
    )
    braking = short.can_start([100.0, 3.5])
    assert braking.kind == "braking" and "K=1" in braking.reason
    assert tube.can_start([100.0, 3.8]).ok
    for check in (near_ray, braking, too_close_to_speed):
        assert "\n" not in check.reason


@pytest.mark.parametrize("norm", NORMS)
def test_can_start_is_the_qp_feasibility(norm):
    """can_start agrees with reset; reset raises the same reason."""
    tube = make_tube(norm)
    rng = np.random.default_rng(4)
    for _ in range(16):
        q = rng.uniform(-40, 40, size=2)
        v = rng.uniform(-1.0, 1.0, size=2)
        check = tube.can_start(q, v)
        if check.ok:
            step = tube.reset(np.concatenate([q, v]))
            assert step.source == "qp"
        else:
            with pytest.raises(InfeasibleError) as info:
                tube.reset(np.concatenate([q, v]))
            assert check.reason in str(info.value)


# -- validation ------------------------------------------------------------------------------------
@pytest.mark.parametrize("norm", NORMS)
def test_velocity_bound_must_exceed_the_tube(norm):
    with pytest.raises(ValidationError, match=r"pursuer_speed must be > ([0-9.]+)") as info:
        make_tube(norm, pursuer_speed=1.0)
    msg = str(info.value)
    assert "\n" not in msg and "pursuer_speed=1.0" in msg
    need = float(msg.split("> ")[1].split(" ")[0])
    assert need > U_E
    make_tube(norm, pursuer_speed=need * (1 + 1e-6))  # what the message says works


@pytest.mark.parametrize("norm", NORMS)
def test_acceleration_bound_must_leave_an_input_set(norm):
    with pytest.raises(ValidationError, match=r"accel_limit must be >= ([0-9.e-]+)") as info:
        make_tube(norm, accel_limit=0.01)
    msg = str(info.value)
    need = float(msg.split(">= ")[1].split(" ")[0])
    make_tube(norm, accel_limit=need * 1.001)
    # explicit poles: the feedback's own need
    with pytest.raises(ValidationError, match=r"accel_limit must be > ([0-9.e-]+)") as info:
        make_tube(norm, poles=(0.5, 0.5))
    need = float(str(info.value).split("> ")[1].split(" ")[0])
    make_tube(norm, poles=(0.5, 0.5), accel_limit=need * 1.001)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"pursuer_speed": -1.0}, "pursuer_speed must be finite and > 0"),
        ({"evader_speed": "fast"}, "evader_speed must be a number"),
        ({"norm": "1"}, "norm must be"),
        ({"horizon": 0}, "horizon must be an integer >= 1"),
        ({"Q": np.ones((3, 3))}, "Q must be a finite scalar or 4x4"),
        ({"R": -1.0}, "R must be positive semidefinite"),
        ({"Q": 0.0, "R": 0.0, "P": 0.0}, "Hessian singular"),
        ({"feedback_share": 0.0}, "feedback_share"),
        ({"disk_sides": 9, "norm": "2"}, "disk_sides"),
    ],
)
def test_bad_parameters(kw, match):
    with pytest.raises(ValidationError, match=match):
        make_tube(kw.pop("norm", "inf"), **kw)


def test_bad_sector_and_states():
    with pytest.raises(ValidationError, match="A_sec"):
        DITube(np.zeros(3), pursuer_speed=U_P, accel_limit=A_MAX, evader_speed=U_E)
    tube = make_tube("inf")
    with pytest.raises(ValidationError, match="relative state x0"):
        tube.reset([1.0, 2.0])
    with pytest.raises(EncircleError):
        tube.can_start([np.inf, 0.0])


def test_qp_sizes():
    """Variables: z_0 (4), lifted error beyond two generators, K - 1 free inputs."""
    box, disk = make_tube("inf"), make_tube("2", disk_sides=16)
    assert box.n_vars == 4 + 2 * (10 - 1)
    assert disk.n_vars == 4 + 2 * (8 - 2) + 2 * (10 - 1)
    H, _f, G, bu, bl, n = box.qp_matrices(np.array([10.0, 30.0, 0.0, 0.0]))
    assert n == box.n_vars and G.shape == (box.n_constraints, n)
    assert np.all(np.linalg.eigvalsh(H) > 0) and np.all(bl <= bu)
