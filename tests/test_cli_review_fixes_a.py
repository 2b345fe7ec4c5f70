"""Review fixes of the CLI: --dpi bounds, verify's step limit, egp-tmpc-paper advice, egp."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from tests.references import one_error_line

from encircle.cli import main
from encircle.errors import ValidationError
from encircle.scenario import Scenario
from encircle.strategies import STRATEGIES
from encircle.verify import FalsifierConfig, falsify

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def episode_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("ep")
    assert main(["run", "--max-steps", "8", "--no-plot", "--quiet", "--out", str(out)]) == 0
    (path,) = out.glob("*.npz")
    return path


@pytest.mark.parametrize("dpi", ["1", "2", "4"])
def test_animate_refuses_too_small_dpi(
    episode_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], dpi: str
) -> None:
    target = tmp_path / "a.gif"
    assert main(["animate", str(episode_file), "--dpi", dpi, "--out", str(target)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "--dpi must be >= 5" in line and f"got {dpi}" in line
    assert not target.exists()


def test_animate_smallest_dpi_works(episode_file: Path, tmp_path: Path) -> None:
    target = tmp_path / "a.gif"
    assert main(["animate", str(episode_file), "--dpi", "5", "--out", str(target)]) == 0
    assert target.read_bytes()[:3] == b"GIF"


@pytest.mark.parametrize("dpi", ["1", "6"])
def test_figures_refuses_too_small_dpi(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], dpi: str
) -> None:
    argv = ["figures", "--out", str(tmp_path / "fig"), "--formats", "png", "--dpi", dpi]
    assert main(argv) == 2  # refused before simulating: fast
    line = one_error_line(capsys.readouterr().err)
    assert "--dpi must be >= 7" in line and f"got {dpi}" in line
    assert not (tmp_path / "fig").exists()


def test_verify_prints_the_step_limit_used(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["verify", "--budget", "3", "--max-steps", "30", "--no-plot", "--out", str(tmp_path)]
    argv += ["--seed-evaders", "widest-gap,straight,random"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "(3 rollouts not captured in 30 steps)" in out
    assert "1000 steps" not in out
    line = next(x for x in out.splitlines() if "capture-time lower bound" in x)
    low = int(re.search(r"bound \(no strategy beats it\): (\d+) steps", line).group(1))  # type: ignore[union-attr]
    assert f"at least {30 / low:.2f}" in line and "every rollout was cut off" in line
    assert "= " not in line.split("lower bound", 2)[-1]  # no plain ratio


def test_verify_ratio_when_captured() -> None:
    """Captured rollouts (none cut off): the ratio is a plain measured value."""
    config = FalsifierConfig(seed_evaders=("straight",), budget=1)
    result = falsify(Scenario.paper(), "egp-tmpc", seed=0, config=config, progress=False)
    assert result.never_captured == 0 and result.step_limit == 1000
    assert re.search(r"longest survival / lower bound = \d+\.\d\d$", result.summary(), re.M)


def test_paper_formulation_refusal_names_the_cli_way(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    robust = Scenario.paper().with_(name="robust", encirclement_margin=1.0, position_noise=0.02)
    toml = tmp_path / "robust.toml"
    toml.write_text(robust.to_toml(), encoding="utf-8")
    argv = ["verify", "--scenario", str(toml), "--strategy", "egp-tmpc-paper", "--budget", "2"]
    assert main([*argv, "--max-steps", "5", "--no-plot", "--out", str(tmp_path)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "formulation='first-step'" in line and "--strategy egp-tmpc)" in line
    strategy = STRATEGIES.get("egp-tmpc-paper")()
    with pytest.raises(ValidationError, match="formulation='first-step'"):
        from encircle.simulate import simulate

        simulate(robust, strategy, "straight", seed=0, max_steps=2)


def test_egp_without_partition_is_documented_as_an_answer() -> None:
    """`encircle egp` exits 0 when no EGP exists, by design: docs/cli.md says so."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "cli.md").read_text(encoding="utf-8")
    bullet = text.split("* **No EGP**", 1)[1].split("\n* ", 1)[0]
    assert "`encircle egp`" in bullet and "exits 0" in bullet and "exit 2" in bullet


@pytest.mark.parametrize("names", [",", " , ,", ""])
def test_verify_refuses_seed_evaders_that_name_nothing(
    names: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["verify", "--budget", "1", "--no-plot", "--out", str(tmp_path), "--seed-evaders"]
    assert main([*argv, names]) == 2
    err = capsys.readouterr().err
    assert "--seed-evaders must be comma-separated evader names or 'none'" in err
    assert len(err.strip().splitlines()) == 1
