"""``encircle run --strategy-option KEY=VALUE`` and ``--evader-option``: one piece changed.

The episode a run writes equals the one the library plays with the same options
(``make_strategy(name, scenario, **options)``, ``make_evader(name, **options)``); the
values are read as TOML values (``sectors=5`` an int), else as text (``partition=paper``);
a misspelt option, a malformed item and options on a several-evader scenario are one
error line and exit status 2.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tests.references import one_error_line

import encircle
from encircle.cli import main
from encircle.cli.run import parse_options
from encircle.evaders import make_evader
from encircle.simulate import load_episode
from encircle.strategies import make_strategy


def test_values_are_toml_values_else_text() -> None:
    got = parse_options(
        ["sectors=5", "margin_budget=0.5", "flag=true", "partition=paper", "name = 'a b'"], "--x"
    )
    assert got == {
        "sectors": 5,
        "margin_budget": 0.5,
        "flag": True,
        "partition": "paper",
        "name": "a b",
    }
    assert type(got["sectors"]) is int


@pytest.mark.parametrize("item", ["5", "=3", "a b=1", "sectors"])
def test_malformed_items_are_refused(item: str) -> None:
    with pytest.raises(encircle.ValidationError, match="KEY=VALUE"):
        parse_options([item], "--strategy-option")


def test_a_key_given_twice_is_refused() -> None:
    with pytest.raises(encircle.ValidationError, match="twice"):
        parse_options(["sectors=5", "sectors=6"], "--strategy-option")


def test_run_with_options_writes_the_library_s_episode(tmp_path: Path) -> None:
    args = ["run", "--max-steps", "40", "--no-plot", "--quiet", "--out", str(tmp_path)]
    opts = ["--strategy-option", "sectors=5", "--strategy-option", "partition=paper"]
    assert main([*args, *opts, "--evader", "lookahead", "--evader-option", "depth=1"]) == 0
    (path,) = tmp_path.glob("*.npz")
    # the options name the file: a run without them does not overwrite it
    assert path.name == "paper-egp-tmpc-lookahead-partition_paper_sectors_5-depth_1-seed0.npz"
    ep = load_episode(path)
    sc = encircle.Scenario.paper()
    strat = make_strategy("egp-tmpc", sc, sectors=5, partition="paper")
    ref = encircle.simulate(sc, strat, make_evader("lookahead", depth=1), seed=0, max_steps=40)
    assert np.array_equal(ep.pursuers, ref.pursuers)
    assert np.array_equal(ep.evader, ref.evader)
    # and the options did change the game: five guardians, none with the default options
    default = encircle.simulate(
        sc, "egp-tmpc", make_evader("lookahead", depth=1), seed=0, max_steps=40
    )
    assert not np.array_equal(ep.pursuers, default.pursuers)


def test_an_unknown_option_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["run", "--strategy-option", "sector=5", "--out", str(tmp_path)])
    assert code == 2
    line = one_error_line(capsys.readouterr().err)
    assert "unknown option 'sector'" in line and "sectors" in line
    assert not list(tmp_path.glob("*.npz"))  # refused before any game


def test_options_on_a_several_evader_scenario_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    teams = Path(__file__).resolve().parent.parent / "examples" / "teams.toml"
    code = main(
        ["run", "--scenario", str(teams), "--strategy-option", "sectors=5", "--out", str(tmp_path)]
    )
    assert code == 2
    assert "single-evader" in one_error_line(capsys.readouterr().err)
