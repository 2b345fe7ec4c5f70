"""``--resume`` refuses a plan whose name differs from the store's (its rows carry the name)."""

from __future__ import annotations

from pathlib import Path

import pytest

from encircle.cli import main
from encircle.errors import StoreError
from encircle.experiments import Axes, Plan, ResultStore, make_executor, run_sweep
from encircle.scenario import Scenario


def _plan(name: str, seeds: int = 2) -> Plan:
    return Plan(
        name=name,
        seeds=seeds,
        seed=5,
        axes=Axes(family=("ring",), strategy=("direct-charge",), evader=("straight",)),
        base=Scenario.paper().with_(max_steps=40),
    )


@pytest.fixture
def store_of_res(tmp_path: Path) -> Path:
    path = tmp_path / "st.sqlite"
    with ResultStore(path) as store:
        run_sweep(_plan("res"), store, make_executor("serial"), batch=False)
    return path


def _state(path: Path) -> tuple[object, object, list[str]]:
    with ResultStore(path, readonly=True) as store:
        meta = store.meta()
        return meta.get("plan"), meta.get("plan_toml"), sorted(r["plan"] for r in store.rows())


def test_prepare_refuses_another_plan_name(store_of_res: Path) -> None:
    before = _state(store_of_res)
    assert before[0] == "res" and before[2] == ["res", "res"]
    with ResultStore(store_of_res) as store:
        with pytest.raises(StoreError, match=r"plan 'res', not of plan 'other'") as info:
            store.prepare(_plan("other"), resume=True)
        assert str(store_of_res) in str(info.value)
    assert _state(store_of_res) == before  # meta.plan not relabelled


def test_the_same_name_still_resumes_and_grows(store_of_res: Path) -> None:
    with ResultStore(store_of_res) as store:
        summary = run_sweep(_plan("res", seeds=3), store, make_executor("serial"), resume=True)
    assert summary.ran == 1
    assert _state(store_of_res)[2] == ["res", "res", "res"]


def test_sweep_resume_with_a_renamed_plan_file_is_one_line(
    store_of_res: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # the reviewer's steps: the same plan file with only its name changed, then --resume
    toml = _plan("res").to_toml()
    assert 'name = "res"' in toml
    plan_file = tmp_path / "other.toml"
    plan_file.write_text(toml.replace('name = "res"', 'name = "other"'), encoding="utf-8")
    before = _state(store_of_res)
    argv = ["sweep", str(plan_file), "--out", str(store_of_res), "--resume", "--quiet"]
    assert main([*argv, "--executor", "serial"]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err
    assert lines[0].startswith("encircle: error: ")
    assert "plan 'res'" in lines[0] and "plan 'other'" in lines[0]
    assert "nothing to run" not in captured.out
    assert _state(store_of_res) == before
    # and the report still names the plan the rows belong to
    assert main(["report", str(store_of_res), "--no-plot", "--out", str(tmp_path / "r")]) == 0
    md = (tmp_path / "r" / "report.md").read_text(encoding="utf-8")
    assert md.startswith("# encircle experiment report: res\n")
    assert "episodes of plan `res`" in md and "plan `other`" not in md
