"""What a sweep says: the whole plan's counts under ``--only``, the setting a refused resume
changed, the key a TOML file sets twice; and a plan saved with a byte-order mark loads."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from encircle.cli import main
from encircle.errors import PlanError, ScenarioError, StoreError
from encircle.experiments import Axes, Plan, ResultStore, make_executor, run_sweep
from encircle.scenario import Scenario


def _plan(**changes: object) -> Plan:
    plan = Plan(
        name="msg",
        seeds=2,
        seed=5,
        axes=Axes(family=("ring",), strategy=("direct-charge", "voronoi"), evader=("straight",)),
        base=Scenario.paper().with_(max_steps=40),
    )
    return dataclasses.replace(plan, **changes) if changes else plan


def test_a_selection_reports_the_whole_plan_first(tmp_path: Path) -> None:
    whole = _plan()
    part = whole.select(strategy=["direct-charge"])
    with ResultStore(tmp_path / "s.sqlite") as store:
        first = run_sweep(part, store, make_executor("serial"), record_plan=whole)
        assert first.describe().startswith("plan 'msg': 2/4 episodes stored; the selection's 2/2;")
        rest = run_sweep(whole, store, make_executor("serial"), resume=True)
        assert rest.describe().startswith("plan 'msg': 4/4 episodes stored (2 from before); ran 2")


def test_the_cli_line_of_an_only_sweep(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "smoke.sqlite"
    args = ["sweep", "smoke", "--out", str(out), "--executor", "serial", "--quiet"]
    assert main([*args, "--only", "strategy=direct-charge", "--only", "family=ring"]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert line.startswith("plan 'smoke': 4/32 episodes stored; the selection's 4/4; ran 4")


def test_a_refused_resume_names_the_changed_settings(tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    with ResultStore(path) as store:
        run_sweep(_plan(), store, make_executor("serial"))
    changed = _plan(seed=6, base=Scenario.paper().with_(max_steps=60))
    with ResultStore(path) as store, pytest.raises(StoreError) as err:
        run_sweep(changed, store, make_executor("serial"), resume=True)
    text = str(err.value)
    assert "seed: 6 in the plan, 5 in the store" in text
    assert "scenario.max_steps: 60 in the plan, 40 in the store" in text


def test_settings_difference_is_empty_for_equal_settings() -> None:
    assert _plan().settings_difference(_plan(name="other", seeds=9)) == []
    assert _plan().settings_difference(_plan(seed=1)) == ["seed: 5 here, 1 in other"]


def test_a_key_set_twice_is_named_with_its_lines(tmp_path: Path) -> None:
    with pytest.raises(PlanError, match=r"key seeds is set twice \(lines 2 and 3\)"):
        Plan.from_toml_text('name = "a"\nseeds = 3\nseeds = 4\n', source="dup.toml")
    f = tmp_path / "twice.toml"
    f.write_text('name = "s"\n[tube]\nhorizon = 5\n\n[tube]\nhorizon = 6\n', encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"table \[tube\] is declared twice \(lines 2 and 5\)"):
        Scenario.from_toml(f)


def test_a_file_with_a_byte_order_mark_loads(tmp_path: Path) -> None:
    plan = Plan.from_toml_text('\ufeffname = "bom"\nseeds = 1\n', source="bom.toml")
    assert plan.name == "bom" and plan.seeds == 1
    f = tmp_path / "bom.toml"
    text = Scenario.paper().with_(max_steps=7).to_toml()
    f.write_bytes(b"\xef\xbb\xbf" + text.encode("utf-8"))
    assert Scenario.from_toml(f) == Scenario.paper().with_(max_steps=7)


def test_sub_tables_of_an_array_of_tables_are_not_taken_for_a_duplicate() -> None:
    from encircle import _toml

    text = "[[x]]\n[x.y]\nk = 1\n[[x]]\n[x.y]\nk = 2\n[z]\nq = 1\nq = 2\n"
    with pytest.raises(_toml.TOMLDecodeError) as err:
        _toml.loads(text)
    assert _toml.error_text(text, err.value).endswith("key q in [z] is set twice (lines 8 and 9)")
    assert _toml.loads("[[x]]\n[x.y]\nk = 1\n[[x]]\n[x.y]\nk = 2\n")["x"][1]["y"]["k"] == 2
