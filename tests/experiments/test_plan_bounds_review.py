"""Review fixes: the bounds on ``seeds`` and on a plan's episodes, and ``--only`` messages."""

from __future__ import annotations

from pathlib import Path

import pytest

from encircle.cli import main
from encircle.errors import EncircleError, PlanError
from encircle.experiments.plan import (
    MAX_EPISODES,
    MAX_SEEDS,
    Axes,
    Plan,
    builtin_plans,
    load_plan,
)


def _sweep_file(
    tmp_path: Path, text: str, capsys: pytest.CaptureFixture[str], *extra: str
) -> tuple[int, str, Path]:
    plan = tmp_path / "plan.toml"
    plan.write_text(text, encoding="utf-8")
    out = tmp_path / "out.sqlite"
    rc = main(["sweep", str(plan), "--out", str(out), "--executor", "serial", "--quiet", *extra])
    return rc, capsys.readouterr().err, out


def test_the_reviewers_huge_seeds_fail_in_one_line_and_leave_no_store(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc, err, out = _sweep_file(
        tmp_path, 'name = "bad"\nseeds = 100000000000000000\n', capsys, "--only", "family=ring"
    )
    assert rc == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "seeds must be at most 1000000 (MAX_SEEDS), got 100000000000000000" in err
    assert not out.exists() and not Path(str(out) + ".lock").exists()


def test_seeds_bound_is_inclusive() -> None:
    assert MAX_SEEDS == 10**6
    one = Axes(family=("ring",), strategy=("direct-charge",), evader=("straight",))
    assert Plan(name="ok", seeds=MAX_SEEDS, axes=one).size == MAX_SEEDS
    with pytest.raises(
        PlanError, match=r"^seeds must be at most 1000000 \(MAX_SEEDS\), got 1000001$"
    ):
        Plan(name="no", seeds=MAX_SEEDS + 1, axes=one)


def test_total_episodes_bound_names_the_product(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # 4 families x 2 N x 5 ratios x 2 strategies = 80 combinations, under MAX_SEEDS each
    text = (
        'name = "wide"\nseeds = 1000000\n[axes]\nn_pursuers = [5, 6]\n'
        "speed_ratio = [1.1, 1.2, 1.3, 1.4, 1.5]\n"
    )
    rc, err, out = _sweep_file(tmp_path, text, capsys)
    assert rc == 2 and err.count("\n") == 1
    assert "seeds x axes: 1000000 seeds x 80 combinations of the axes = 80000000 episodes" in err
    assert f"more than {MAX_EPISODES} (MAX_EPISODES)" in err
    assert not out.exists()


def test_total_bound_is_inclusive() -> None:
    axes = Axes(strategy=("direct-charge",), evader=("straight",), n_pursuers=(5, 6, 7, 8, 9))
    per = axes.size  # 4 families x 5 team sizes
    assert per == 20
    assert Plan(name="edge", seeds=MAX_EPISODES // per, axes=axes).size == MAX_EPISODES
    with pytest.raises(PlanError, match="MAX_EPISODES"):
        Plan(name="over", seeds=MAX_EPISODES // per + 1, axes=axes)


def test_a_bound_plan_from_toml_text_names_its_source() -> None:
    with pytest.raises(PlanError, match=r"^here: seeds must be at most"):
        Plan.from_toml_text('name = "x"\nseeds = 2000000\n', source="here")


@pytest.mark.parametrize("name", builtin_plans())
def test_every_builtin_plan_still_loads(name: str) -> None:
    plan = load_plan(name)
    assert 1 <= plan.seeds <= MAX_SEEDS and plan.size <= MAX_EPISODES


def test_builtin_plans_are_listed() -> None:
    assert {"smoke", "paper-claim"} <= set(builtin_plans())


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("5.0", "--only n_pursuers: '5.0' is not an integer"),
        ("1e1", "--only n_pursuers: '1e1' is not an integer"),
        ("five", "--only n_pursuers: 'five' is not a number"),
    ],
)
def test_only_n_pursuers_messages(
    value: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "x.sqlite"
    rc = main(["sweep", "smoke", "--only", f"n_pursuers={value}", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and message in err
    assert not out.exists()


def test_plan_error_is_an_encircle_error() -> None:
    assert issubclass(PlanError, EncircleError)
