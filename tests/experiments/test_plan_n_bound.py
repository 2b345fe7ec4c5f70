"""The upper bound on a plan's ``axes.n_pursuers`` (``MAX_PURSUERS``)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import encircle
from encircle.errors import EncircleError
from encircle.experiments import Axes, Plan
from encircle.experiments.plan import MAX_PURSUERS, PlanError, load_plan
from encircle.scenario import Scenario


def test_bound_is_1000() -> None:
    assert MAX_PURSUERS == 1000
    assert issubclass(PlanError, EncircleError)


@pytest.mark.parametrize("n", [1001, 100_000, 10**18])
def test_too_large_a_team_is_refused_in_the_house_style(n: int) -> None:
    want = f"axes.n_pursuers: each must be at most 1000 (MAX_PURSUERS), got {n}"
    with pytest.raises(PlanError, match=re.escape(want)):
        Axes(n_pursuers=(5, n))


def test_the_lower_bound_message_is_unchanged() -> None:
    for bad in (2, 0, -1, 5.0):
        with pytest.raises(
            PlanError, match=re.escape(f"each must be an integer >= 3, got {bad!r}")
        ):
            Axes(n_pursuers=(bad,))


def test_bound_itself_is_accepted() -> None:
    assert Axes(n_pursuers=(3, MAX_PURSUERS)).n_pursuers == (3, 1000)


def test_plan_file_with_100000_fails_at_once(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "big.toml"
    path.write_text('name = "big"\nseeds = 1\n[axes]\nn_pursuers = [100000]\n', encoding="utf-8")
    played: list[object] = []

    def record(*args: object, **kwargs: object) -> None:
        played.append(args)
        raise AssertionError("a check episode was played")

    # refused while loading, before any check plays (Plan.check_episodes calls
    # encircle.simulate): a play would be recorded here
    monkeypatch.setattr(encircle, "simulate", record)
    with pytest.raises(PlanError, match=re.escape("at most 1000 (MAX_PURSUERS), got 100000")):
        load_plan(path)
    assert played == []


def test_a_plan_at_the_bound_checks() -> None:
    plan = Plan(
        name="at-bound",
        seeds=1,
        seed=3,
        axes=Axes(
            family=("ring",),
            n_pursuers=(MAX_PURSUERS,),
            norm=("inf",),
            strategy=("voronoi", "direct-charge"),
            evader=("widest-gap",),
        ),
        base=Scenario.paper(),
    )
    plan.check_episodes()  # plays one step of each configuration at N = 1000
