"""A solver's answer is checked, not trusted: a wrong "optimum" is a counted failure.

A QP solver that reports an optimum off its own rows, raises, or answers NaN must never
become a move: :class:`~encircle.tube.SectorTube` checks every "optimal" answer of any
backend against the QP's rows (:func:`encircle.tube.solvers.base.violates_rows`), and
turns whatever a backend throws or returns malformed into a failed solve; the guided
projection checks its answer against ``F(x)``. The lying solvers
here are DAQP itself with its answer moved after the fact; the rows are evaluated by hand.
"""

from __future__ import annotations

import types
from typing import Any

import daqp
import numpy as np
import pytest

import encircle
import encircle.tube.controller as controller
import encircle.tube.solvers.daqp_ as daqp_backend
from encircle import InputSet, Limits, TubeSettings
from encircle.partition import AnglePartition
from encircle.tube import SectorTube
from encircle.tube.solvers import SOLVERS
from encircle.tube.solvers.daqp_ import DAQPBackend


def _lying_daqp(shift: float, counter: dict[str, int]) -> types.SimpleNamespace:
    """A ``daqp`` whose models answer their optimum moved by ``shift`` in every entry."""

    class Lying(daqp.Model):  # type: ignore[misc]
        def solve(self, *args: Any, **kwargs: Any) -> Any:
            y, fval, flag, info = super().solve(*args, **kwargs)
            if flag >= 1:
                counter["lies"] += 1
                y = np.asarray(y, dtype=float) + shift
            return y, fval, flag, info

    return types.SimpleNamespace(Model=Lying, solve=daqp.solve)


def _one_row_qp(backend: DAQPBackend) -> None:
    # minimise |y - (2, 2)|^2 / 2 subject to y0 + y1 <= 1: the optimum is (0.5, 0.5)
    backend.setup(np.eye(2), np.array([-2.0, -2.0]), np.array([[1.0, 1.0]]), 0)


_ROW = np.array([[1.0, 1.0]])


def test_an_optimum_off_its_rows_is_a_failed_solve(monkeypatch) -> None:
    bu, bl = np.array([1.0]), np.array([-np.inf])
    honest = DAQPBackend(1e-10)
    _one_row_qp(honest)
    res = controller._ask(honest, bu, bl, _ROW)
    assert res.optimal and np.allclose(res.y, [0.5, 0.5], rtol=0, atol=1e-12)
    counter = {"lies": 0}
    monkeypatch.setattr(daqp_backend, "daqp", _lying_daqp(1e-3, counter))
    lying = DAQPBackend(1e-10)
    _one_row_qp(lying)
    assert lying.solve(bu, bl).optimal  # the backend passes the lie on as it gets it
    res = controller._ask(lying, bu, bl, _ROW)  # where an answer becomes a move
    # (0.501, 0.501) puts the row at 1.002 > 1 + 10 * 1e-10 * 1.002: not an optimum
    assert counter["lies"] == 2 and 0.501 + 0.501 > 1 + 10 * 1e-10 * 1.002
    assert res.status == "failed" and res.exitflag == -103 and res.y is None


def test_an_error_within_the_solver_tolerance_is_still_an_optimum(monkeypatch) -> None:
    counter = {"lies": 0}
    monkeypatch.setattr(daqp_backend, "daqp", _lying_daqp(1e-12, counter))
    b = DAQPBackend(1e-10)
    _one_row_qp(b)
    res = controller._ask(b, np.array([1.0]), np.array([-np.inf]), _ROW)
    # the row at 1 + 2e-12, within 10 * 1e-10: the check is not stricter than the solver
    assert counter["lies"] == 1 and res.optimal


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_a_lying_daqp_is_refused_and_answered_by_the_second_backend(monkeypatch, norm: str) -> None:
    # every answer moved by 10: its planned moves v (|v| <= u_p = 1.1 in either norm)
    # then break their bounds, so every answer is off its rows
    counter = {"lies": 0}
    monkeypatch.setattr(daqp_backend, "daqp", _lying_daqp(10.0, counter))
    sc = encircle.Scenario.paper(norm)
    strategy = encircle.make_strategy("egp-tmpc", sc)
    ep = encircle.simulate(sc, strategy, "widest-gap", seed=0)
    assert counter["lies"] > 0
    # every lie was refused, and HiGHS, the tube's second backend, answered instead
    assert ep.info["rescued"] == counter["lies"]
    assert ep.encirclement_kept and float(np.min(ep.hull_margin)) >= 0.0
    assert ep.captured


@pytest.mark.parametrize("shift", [1e-3, 0.01])
def test_small_lies_never_break_the_encirclement(monkeypatch, shift: float) -> None:
    # a small shift may stay feasible (then it is a feasible plan, which keeps the
    # guarantee, and the law cache refuses to learn from it); otherwise it is refused
    counter = {"lies": 0}
    monkeypatch.setattr(daqp_backend, "daqp", _lying_daqp(shift, counter))
    for k, sc in enumerate(_family(6)):
        ep = encircle.simulate(sc, "egp-tmpc", "max-min", seed=k)
        assert ep.encirclement_kept and float(np.min(ep.hull_margin)) >= 0.0, k
    assert counter["lies"] > 0


def _family(count: int) -> list[encircle.Scenario]:
    from encircle.experiments.families import FAMILIES, sample_scenario

    rng = np.random.default_rng(44)
    return [sample_scenario(FAMILIES[k % 4], rng, n_pursuers=5) for k in range(count)]


def _guided_game(pursuer_speed: float) -> encircle.Scenario:
    rng = np.random.default_rng(906)
    n = int(rng.integers(4, 7))
    ang = rng.uniform(0, 2 * np.pi, n)
    r = rng.uniform(20, 80, n)
    return encircle.Scenario(
        pursuers=np.c_[r * np.cos(ang), r * np.sin(ang)],
        evader=[0.0, 0.0],
        pursuer_speed=pursuer_speed,
        max_steps=150,
    )


def test_a_guided_projection_off_its_set_is_an_error_not_a_move(monkeypatch) -> None:
    # at u_p = u_e the guardians' steps are the guided projection's (a direct daqp.solve)
    calls = {"lies": 0}

    def lying_solve(*args: Any, **kwargs: Any) -> Any:
        u, fval, flag, info = daqp.solve(*args, **kwargs)
        if flag >= 1:
            calls["lies"] += 1
            u = np.asarray(u, dtype=float) + 0.05
        return u, fval, flag, info

    sc = _guided_game(1.0)
    monkeypatch.setattr(controller, "daqp", types.SimpleNamespace(solve=lying_solve))
    strategy = encircle.make_strategy("egp-tmpc", sc)
    ep = encircle.simulate(sc, strategy, "widest-gap", seed=6)
    assert calls["lies"] > 0
    assert ep.solver_failures > 0  # the refused projections are counted
    assert ep.encirclement_kept and float(np.min(ep.hull_margin)) >= 0.0


class _Flaky(DAQPBackend):
    """DAQP for the first solve, then one kind of misbehaviour."""

    mode = "raise"

    def __init__(self, primal_tol: float) -> None:
        super().__init__(primal_tol)
        self.calls = 0

    def solve(self, bupper: Any, blower: Any) -> Any:
        self.calls += 1
        if self.calls == 1:
            return super().solve(bupper, blower)
        if self.mode == "raise":
            raise RuntimeError("the solver crashed")
        if self.mode == "none":
            return None
        res = super().solve(bupper, blower)
        y = np.full_like(res.y, np.nan) if self.mode == "nan" else res.y[:-1]
        return type(res)("optimal", y, res.lam, res.exitflag, res.backend)


@pytest.mark.parametrize("mode", ["raise", "none", "nan", "short"])
def test_a_registered_backend_that_misbehaves_is_a_counted_failed_solve(
    monkeypatch, mode: str
) -> None:
    cls = type(f"Flaky_{mode}", (_Flaky,), {"mode": mode, "name": f"flaky-{mode}"})
    monkeypatch.setitem(SOLVERS._entries, f"flaky-{mode}", cls)
    A = AnglePartition(0.3, np.full(4, np.pi / 2)).halfplanes(0)
    lim = Limits(InputSet(1.1, "inf"), InputSet(1.0, "inf"), 5.0)
    tube = SectorTube(A, lim, TubeSettings(), max_laws=0, solver=f"flaky-{mode}")
    clean = SectorTube(A, lim, TubeSettings(), max_laws=0)
    x = -40.0 * (A[0] + A[1]) / np.linalg.norm(A[0] + A[1])  # inside the sector
    tube.reset(x)
    clean.reset(x)
    step = tube.control(x * 0.98)  # no exception: the failed solve goes to the backup
    ref = clean.control(x * 0.98)
    assert tube.rescued == 1 and tube.failures == 0
    assert np.allclose(step.u, ref.u, rtol=0, atol=1e-6)  # HiGHS's optimum, DAQP's
