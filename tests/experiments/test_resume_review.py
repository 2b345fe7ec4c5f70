"""Review fixes: a resume with a shrunk plan is refused, grown plans still resume; the
report's episode count and worst-episode labels; the sweep's advice messages."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest

from encircle.cli import main
from encircle.cli.output import safe_name
from encircle.errors import StoreError
from encircle.experiments import Axes, Plan, ResultStore, make_executor, run_sweep
from encircle.experiments import executors as executors_module
from encircle.experiments.store import TIMING_COLUMNS
from encircle.scenario import Scenario


def _plan(seeds: int = 2, evader: tuple[str, ...] = ("widest-gap", "straight")) -> Plan:
    return Plan(
        name="rv",
        seeds=seeds,
        seed=3,
        axes=Axes(family=("ring", "near-degenerate"), strategy=("direct-charge",), evader=evader),
        base=Scenario.paper().with_(max_steps=60),
    )


def _sweep(plan: Plan, path: Path, *, resume: bool = False) -> Any:
    with ResultStore(path) as store:
        return run_sweep(plan, store, make_executor("serial"), resume=resume)


def _meta_and_rows(path: Path) -> tuple[dict[str, str], list[dict[str, object]]]:
    with ResultStore(path, readonly=True) as store:
        meta = store.meta()
        rows = store.rows()
    meta.pop("updated", None)
    return meta, [{k: repr(v) for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


@pytest.fixture
def full(tmp_path: Path) -> Path:
    path = tmp_path / "full.sqlite"
    summary = _sweep(_plan(), path)
    assert summary.ran == 8  # 2 families x 2 evaders x 2 seeds
    return path


def test_resume_without_an_evader_is_refused_and_changes_nothing(full: Path) -> None:
    before = _meta_and_rows(full)
    with ResultStore(full) as store, pytest.raises(StoreError) as info:
        run_sweep(_plan(evader=("straight",)), store, make_executor("serial"), resume=True)
    text = str(info.value)
    assert "holds 4 episodes the plan no longer has (evader 'widest-gap')" in text
    assert "resume with the plan that wrote it (use --only to run part of it)" in text
    assert "\n" not in text
    assert _meta_and_rows(full) == before  # the stored plan TOML is not overwritten


def test_resume_with_fewer_seeds_is_refused(full: Path) -> None:
    before = _meta_and_rows(full)
    lacking = r"holds 4 episodes the plan no longer has \(replicate 1, the plan has seeds = 1\)"
    with ResultStore(full) as store, pytest.raises(StoreError, match=lacking):
        store.prepare(_plan(seeds=1), resume=True)
    assert _meta_and_rows(full) == before


def test_shrunk_resume_through_the_cli_is_one_line(
    full: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    before = _meta_and_rows(full)
    toml = tmp_path / "shrunk.toml"
    toml.write_text(_plan(evader=("straight",)).to_toml(), encoding="utf-8")
    rc = main(
        ["sweep", str(toml), "--out", str(full), "--resume", "--executor", "serial", "--quiet"]
    )
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1
    assert "4 episodes the plan no longer has (evader 'widest-gap')" in err
    assert _meta_and_rows(full) == before


def test_a_grown_plan_resumes_to_the_rows_of_a_fresh_sweep(full: Path, tmp_path: Path) -> None:
    grown = _plan(seeds=3, evader=("widest-gap", "straight", "random"))
    summary = _sweep(grown, full, resume=True)
    assert summary.skipped == 8 and summary.ran == 18 - 8
    fresh = tmp_path / "fresh.sqlite"
    _sweep(grown, fresh)
    meta, rows = _meta_and_rows(full)
    fresh_meta, fresh_rows = _meta_and_rows(fresh)
    assert rows == fresh_rows
    assert meta["plan_toml"] == fresh_meta["plan_toml"] == grown.to_toml()


def test_resume_with_only_keeps_the_whole_plan(full: Path) -> None:
    whole = _plan()
    with ResultStore(full) as store:
        summary = run_sweep(
            whole.select(evader="straight"),
            store,
            make_executor("serial"),
            resume=True,
            record_plan=whole,
        )
    assert summary.ran == 0
    assert _meta_and_rows(full)[0]["plan_toml"] == whole.to_toml()


def _report(path: Path, out: Path, capsys: pytest.CaptureFixture[str]) -> str:
    assert main(["report", str(path), "--out", str(out), "--no-plot", "--quiet"]) == 0
    capsys.readouterr()
    return (out / "report.md").read_text(encoding="utf-8")


def test_partial_store_report_says_how_many_of_the_plan(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    whole = _plan()
    path = tmp_path / "part.sqlite"
    with ResultStore(path) as store:
        run_sweep(whole.select(family="ring"), store, make_executor("serial"), record_plan=whole)
    md = _report(path, tmp_path / "rep", capsys)
    assert "4 of the plan's 8 episodes of plan `rv`" in md


def test_full_store_report_gives_the_count_alone(
    full: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    md = _report(full, tmp_path / "rep", capsys)
    assert "8 episodes of plan `rv`" in md and "of the plan's" not in md


def test_worst_episode_labels_come_from_the_stored_columns(
    full: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    md = _report(full, tmp_path / "rep", capsys)
    with ResultStore(full, readonly=True) as store:
        rows = {safe_name(str(r["id"])) + ".html": r for r in store.rows()}
    links = re.findall(r"\]\(viewers/([^)]+)\): ([^\n]+)", md)
    assert links
    kinds = set()
    for name, label in links:
        row = rows[name]
        if row["encirclement_kept"] is False:
            end = (
                f"(captured at step {row['capture_step']})"
                if row["captured"]
                else f"(not captured in {row['steps']} steps)"
            )
            assert label == f"lost encirclement at step {row['first_violation']} {end}"
            kinds.add("lost")
        elif not row["captured"]:
            assert label == f"not captured in {row['steps']} steps"
        else:
            assert label == f"captured last, at step {row['capture_step']}"
        assert "(step " not in label
    assert kinds  # direct-charge from near-degenerate starts loses the encirclement


def test_another_plans_store_without_resume_advises_a_new_out(
    full: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    other = tmp_path / "other.toml"
    other.write_text(_plan().to_toml().replace('name = "rv"', 'name = "other"'), encoding="utf-8")
    rc = main(["sweep", str(other), "--out", str(full), "--executor", "serial", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1
    assert "choose another output (--out) for plan 'other'" in err and "--resume" not in err


def test_same_plans_store_without_resume_still_advises_resume(
    full: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    same = tmp_path / "same.toml"
    same.write_text(_plan().to_toml(), encoding="utf-8")
    rc = main(["sweep", str(same), "--out", str(full), "--executor", "serial", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "pass --resume" in err


def test_interrupted_sweep_says_what_is_stored_and_how_to_continue(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    real = executors_module.run_sweep

    def stopped(plan: Plan, store: ResultStore, executor: Any, **kw: Any) -> Any:
        # a real sweep of part of the plan, then the user's Ctrl-C
        kw["record_plan"] = kw.get("record_plan") or plan
        real(plan.select(family="ring"), store, executor, **kw)
        raise KeyboardInterrupt

    monkeypatch.setattr(executors_module, "run_sweep", stopped)
    toml = tmp_path / "p.toml"
    toml.write_text(_plan().to_toml(), encoding="utf-8")
    out = tmp_path / "int.sqlite"
    rc = main(["sweep", str(toml), "--out", str(out), "--executor", "serial", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 130 and err.count("\n") == 1
    assert f"interrupted: 4 of the plan's 8 episodes are stored in {str(out)!r}" in err
    assert f"--out {out} --resume" in err
    monkeypatch.undo()
    # the advice works: the resumed store equals a fresh sweep
    command = err.split("`")[1].split()
    assert command[:2] == ["encircle", "sweep"]
    assert main([*command[1:], "--executor", "serial", "--quiet"]) == 0
    fresh = tmp_path / "fresh.sqlite"
    _sweep(_plan(), fresh)
    assert _meta_and_rows(out)[1] == _meta_and_rows(fresh)[1]
