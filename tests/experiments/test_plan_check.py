"""A plan that cannot play fails before any store exists: one step of each configuration."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from tests.references import one_error_line

import encircle
import encircle.cli
from encircle.errors import ValidationError
from encircle.evaders import EVADERS
from encircle.experiments import Axes, Plan, PlanError, ResultStore, run_sweep
from encircle.scenario import Scenario
from encircle.strategies import STRATEGIES, PursuitStrategy


@pytest.fixture
def cli(monkeypatch: pytest.MonkeyPatch) -> Callable[[list[str]], int]:
    monkeypatch.setattr(encircle.cli, "COMMAND_MODULES", ("encircle.cli.experiments",))
    return encircle.cli.main


def _plan(**kwargs: object) -> Plan:
    axes = {
        "family": ("ring",),
        "strategy": ("egp-tmpc", "direct-charge"),
        "evader": ("widest-gap",),
    }
    axes.update(kwargs.pop("axes", {}))  # type: ignore[call-overload]
    return Plan(
        name="cannot",
        seeds=2,
        axes=Axes(**axes),  # type: ignore[arg-type]
        base=Scenario.paper().with_(max_steps=50),
        **kwargs,  # type: ignore[arg-type]
    )


class _Picky(PursuitStrategy):
    """A strategy whose option bounds the team it can lead, found out in its ``reset``
    (as egp-tmpc's ``sectors`` bounds it from below: ``sectors = 9`` needs ``N >= 9``)."""

    name = "picky"

    def __init__(self, max_pursuers: int = 10) -> None:
        self.max_pursuers = max_pursuers

    def reset(self, observation: Any, limits: Any, rng: np.random.Generator) -> None:
        n = len(observation.pursuers)
        if n > self.max_pursuers:
            raise ValidationError(f"leads at most {self.max_pursuers} pursuers, got {n}")

    def act(self, observation: Any) -> np.ndarray:
        return np.zeros_like(observation.pursuers)


@pytest.fixture
def picky(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(STRATEGIES._entries, "picky", _Picky)


def test_sweep_of_options_that_cannot_work_with_n_creates_no_store(
    tmp_path: Path,
    picky: None,
    cli: Callable[[list[str]], int],
    capsys: pytest.CaptureFixture[str],
) -> None:
    plan = _plan(
        axes={"strategy": ("direct-charge", "picky"), "n_pursuers": (4, 5)},
        strategy_options={"picky": {"max_pursuers": 4}},
    )
    toml = tmp_path / "plan.toml"
    toml.write_text(plan.to_toml(), encoding="utf-8")
    out = tmp_path / "runs" / "r.sqlite"
    assert cli(["sweep", str(toml), "--out", str(out), "--executor", "serial"]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "strategy_options.picky cannot play with axes.n_pursuers = 5" in line
    assert "leads at most 4 pursuers, got 5" in line
    assert not out.parent.exists()  # no store, no directory


def test_the_issue_example_egp_tmpc_with_more_sectors_than_pursuers() -> None:
    plan = _plan(strategy_options={"egp-tmpc": {"sectors": 9}})  # N = 5
    with pytest.raises(
        PlanError, match=r"^strategy_options\.egp-tmpc cannot play with axes\.n_pursuers = 5"
    ) as info:
        plan.check_episodes()
    assert "sectors=9" in str(info.value) and len(str(info.value).splitlines()) == 1


def test_run_sweep_checks_before_it_touches_the_store(tmp_path: Path, picky: None) -> None:
    plan = _plan(axes={"strategy": ("picky",), "n_pursuers": (5, 11)})  # default: <= 10
    with ResultStore(tmp_path / "r.sqlite") as store:
        with pytest.raises(
            PlanError, match=r"axes\.strategy 'picky' cannot play with axes\.n_pursuers = 11"
        ) as info:
            run_sweep(plan, store)
        assert len(str(info.value).splitlines()) == 1
        assert store.count() == 0 and "plan" not in store.meta()


class _Fussy:
    """An evader whose option bounds the team it can play against, found out at its first move."""

    def __init__(self, max_pursuers: int = 10) -> None:
        self.max_pursuers = max_pursuers

    def __call__(self, observation: Any) -> np.ndarray:
        n = len(observation.pursuers)
        if n > self.max_pursuers:
            raise ValidationError(f"plays against at most {self.max_pursuers} pursuers, got {n}")
        return np.zeros(2)


def test_evader_options_are_played_too(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(EVADERS._entries, "fussy", _Fussy)
    plan = _plan(
        axes={"evader": ("widest-gap", "fussy"), "n_pursuers": (4, 6)},
        evader_options={"fussy": {"max_pursuers": 5}},
    )
    with pytest.raises(PlanError, match=r"^evader_options\.fussy.*n_pursuers = 6.*at most 5"):
        plan.check_episodes()
    fine = _plan(axes={"evader": ("widest-gap", "fussy"), "n_pursuers": (4, 5)})
    played: list[str] = []
    real = encircle.simulate

    def counting(*args: Any, **kwargs: Any) -> Any:
        played.append(kwargs.get("max_steps"))
        return real(*args, **kwargs)

    monkeypatch.setattr(encircle, "simulate", counting)
    fine.check_episodes()
    # (egp-tmpc, direct-charge) x first evader + first strategy x fussy, at N = 4 and 5
    assert played == [1] * 6
    fine.check_episodes()
    assert len(played) == 6  # cached: nothing played the second time


def test_recorded_outcomes_are_not_plan_errors() -> None:
    # the evader on a hull edge of every draw is common in this family: "no EGP" is an
    # outcome a sweep records, not a reason to refuse the plan
    plan = _plan(axes={"family": ("near-degenerate",), "n_pursuers": (4,)})
    plan.check_episodes()
