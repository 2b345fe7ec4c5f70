"""Issue 15: a disk step where DAQP cycles and HiGHS errs now returns a verified optimum.

The state is the one of ``python -m benchmarks.di_campaign --norm 2 --replay 1:142`` at the
step that used to be a true fallback (saved as numbers, not objects). Before the
Goldfarb-Idnani rescuer (:data:`encircle.tube.double_integrator.GI_RESCUE`) no backend
returned an answer there: a cold start raised :class:`InfeasibleError`, a running tube fell
back to the shifted plan.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import nnls

from encircle.dynamics.double_integrator import di_matrices
from encircle.tube.double_integrator import GI_RESCUE, ROW_TOL, DITube

A_SEC = [[-0.9613112789853397, 0.27546438044794513], [0.25164148160534144, 0.9678205229976623]]
X = [83.81665592633396, -56.92323567633904, -0.5924159872845411, 0.7705650472805843]


def make_tube() -> DITube:
    return DITube(np.array(A_SEC), pursuer_speed=1.2, accel_limit=0.3, evader_speed=1.0, norm="2")


def test_the_failing_disk_step_now_verifies():
    assert GI_RESCUE  # quadprog comes with the test extra
    tube = make_tube()
    step = tube.reset(X)  # raised InfeasibleError before the fix (no verified answer)
    assert step.source == "qp" and not step.failed
    assert tube.failures == 0
    assert tube.rejected == 1 and tube.rescued == 1 and tube.rescued_gi == 1
    x = np.array(X)
    # the guarantee at its stated strength: the error in F, the input in the disk
    assert step.y is not None
    assert tube.error_set.certificate_violation(x - step.z0, step.y) <= 1e-12
    assert float(np.hypot(*step.a)) <= 0.3
    # the plan inside the tightened sets, within the code's own row room (ROW_TOL * eps)
    plan = tube.plan
    assert plan is not None
    z, c = plan
    A_sec, b, v_room = tube.tightened_state_set()
    tol = ROW_TOL * tube.eps
    assert np.all(z[:, 0:2] @ A_sec.T <= b + tol)
    assert np.all(np.linalg.norm(z[:, 2:4], axis=1) <= v_room + tol)
    assert np.all(np.linalg.norm(c, axis=1) <= tube.input_room + tol)
    assert np.abs(z[-1, 2:4]).max() <= 1e-12  # terminal: at rest
    A, B = di_matrices()
    np.testing.assert_allclose(z[1:], z[:-1] @ A.T + c @ B.T, rtol=0, atol=1e-12)


@pytest.mark.slow
def test_the_rescued_answer_is_the_optimum_by_kkt():
    """Independent optimality check: non-negative multipliers on the active rows (NNLS)."""
    tube = make_tube()
    H, f, G, bup, blo, n = tube.qp_matrices(X)
    step = tube.reset(X)
    assert step.source == "qp"
    # the decision variables of the accepted answer, read back from the plan
    var = tube._solve_goldfarb_idnani(bup, blo)
    assert var is not None
    rows = np.vstack([np.eye(n), G])
    r = rows @ var
    act_up = r >= bup - 1e-7
    act_lo = r <= blo + 1e-7
    # KKT: H v + f = -(sum_up lam a - sum_lo mu a), lam, mu >= 0
    M = np.vstack([rows[act_up], -rows[act_lo]]).T
    g = H @ var + f
    _lam, res = nnls(-M, g, maxiter=50 * M.shape[1])
    assert res <= 1e-6 * max(1.0, float(np.abs(g).max()))
    np.testing.assert_allclose(var[0:4], step.z0, rtol=0, atol=1e-12)
