"""The command line, in-process through ``main(argv)`` (plus one real subprocess)."""

from __future__ import annotations

import importlib
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from tests.references import one_error_line

import encircle
from encircle.cli import main
from encircle.simulate import load_episode

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def test_run_paper_writes_episode_and_png(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["run", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "captured at step" in out
    assert "encirclement kept" in out
    assert re.search(r"median [\d.]+ µs, p99 [\d.]+ µs", out)
    assert "partition (centred EGP): start" in out and "guardians" in out and "chasers" in out
    npz = tmp_path / "paper-egp-tmpc-widest-gap-seed0.npz"
    png = npz.with_suffix(".png")
    assert f"wrote {npz}" in out and f"wrote {png}" in out
    data = png.read_bytes()
    assert data.startswith(PNG_SIGNATURE) and len(data) > 10_000
    ep = load_episode(npz)
    T, N = ep.steps, ep.scenario.n_pursuers
    assert ep.captured and ep.strategy == "egp-tmpc" and ep.evader_policy == "widest-gap"
    assert ep.pursuers.shape == (T + 1, N, 2)
    assert ep.evader.shape == (T + 1, 2)
    assert ep.pursuer_inputs.shape == (T, N, 2)
    assert ep.hull_margin.shape == ep.encircled.shape == (T + 1,)
    assert ep.info["egp"]["exists"]


def test_run_names_the_egp_when_the_partition_is_the_egps(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # egp-tmpc-paper holds its guardians in the EGP itself (start 0): not "centred"
    assert main(["run", "--strategy", "egp-tmpc-paper", "--no-plot", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "  EGP: start 0.0°" in out and "centred" not in out


def test_run_norm2_json_quiet(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["run", "--norm", "2", "--out", str(tmp_path), "--format", "json", "--no-plot"]
    assert main([*args, "--quiet"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    path = tmp_path / "paper-norm2-egp-tmpc-widest-gap-seed0.json"
    assert out == [str(path)]  # --quiet: only the paths written
    ep = load_episode(path)
    assert ep.scenario.norm == "2"
    assert not list(tmp_path.glob("*.png"))


def test_run_direct_charge_straight(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["run", "--strategy", "direct-charge", "--evader", "straight", "--max-steps", "200"]
    assert main([*argv, "--out", str(tmp_path), "--no-plot", "--seed", "3"]) == 0
    out = capsys.readouterr().out
    assert "direct-charge vs straight (seed 3)" in out
    assert "captured at step" in out and "encirclement lost at step" in out
    assert "EGP" not in out
    ep = load_episode(tmp_path / "paper-direct-charge-straight-seed3.npz")
    assert ep.seed == 3 and ep.steps <= 200


@pytest.mark.slow
def test_egp_paper_four_sectors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["egp", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    widths = [float(w) for w in re.findall(r"^  sector \d+: .* width ([\d.]+)°", out, re.M)]
    assert len(widths) == 4
    assert sum(widths) == pytest.approx(360.0, abs=0.5)
    assert "Theorem 1" in out and "holds" in out
    png = tmp_path / "paper-egp4.png"
    assert png.read_bytes().startswith(PNG_SIGNATURE)


def test_egp_no_partition_is_an_answer(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    toml = tmp_path / "open.toml"
    toml.write_text(
        'name = "open"\npursuers = [[10, 10], [20, 5], [10, -10], [30, 2], [-2, 20]]\n'
        "evader = [0, 0]\n",
        encoding="utf-8",
    )
    assert main(["egp", "--scenario", str(toml), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "no EGP with 4 sectors exists" in out and "not strictly encircled" in out
    assert (tmp_path / "open-egp4.png").stat().st_size > 0


def test_egp_refuses_several_evaders(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["egp", "--scenario", str(EXAMPLE_TEAMS), "--no-plot"]) == 2
    assert "has 2 evaders" in one_error_line(capsys.readouterr().err)


@pytest.mark.parametrize(("flag", "value"), [("--fps", "0"), ("--stride", "-1")])
def test_run_checks_the_animation_numbers_before_playing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], flag: str, value: str
) -> None:
    assert main(["run", "--animate", flag, value, "--out", str(tmp_path / "o")]) == 2
    assert f"{flag} must be a positive integer, got {value}" in one_error_line(
        capsys.readouterr().err
    )
    assert not (tmp_path / "o").exists()  # nothing played, nothing written


def test_egp_too_many_sectors(capsys: pytest.CaptureFixture[str]) -> None:
    """More sectors than pursuers: "no EGP" is the answer, exit 0 (as the docs say)."""
    assert main(["egp", "--sectors", "7", "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert "no EGP with 7 sectors exists" in out and "only 5 pursuers" in out


def test_unknown_strategy_lists_names(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--strategy", "nope", "--out", str(tmp_path)]) == 2
    err = one_error_line(capsys.readouterr().err)
    assert "'nope'" in err and "egp-tmpc" in err and "direct-charge" in err
    assert not list(tmp_path.iterdir())


def test_malformed_toml_names_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\npursuers = [[1, 2],\n', encoding="utf-8")
    assert main(["run", "--scenario", str(bad), "--no-plot", "--out", str(tmp_path)]) == 2
    err = one_error_line(capsys.readouterr().err)
    assert str(bad) in err and "TOML" in err


def test_missing_scenario_file(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--scenario", "missing.toml", "--no-plot"]) == 2
    assert "missing.toml" in one_error_line(capsys.readouterr().err)


def test_unwritable_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("", encoding="utf-8")
    argv = ["run", "--out", str(blocker / "sub"), "--no-plot", "--max-steps", "5"]
    assert main(argv) == 2
    assert str(blocker) in one_error_line(capsys.readouterr().err)


def test_usage_errors_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--seed", "x"]) == 2
    assert main([]) == 2
    assert main(["frobnicate"]) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_keyboard_interrupt_exits_130(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def interrupted(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    # the module, not the function that `encircle.simulate` names at package level
    monkeypatch.setattr(importlib.import_module("encircle.simulate"), "simulate", interrupted)
    assert main(["run", "--out", str(tmp_path), "--no-plot"]) == 130
    assert "interrupted" in capsys.readouterr().err


def test_list(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("egp-tmpc", "direct-charge", "widest-gap", "straight", "paper", "paper-norm2"):
        assert re.search(rf"^  {re.escape(name)}\s+\S", out, re.M), name
    assert "Algorithm 2" in out
    from encircle.experiments import builtin_plans, load_plan

    assert {"smoke", "paper-claim", "efficiency", "equal-speed"} <= set(builtin_plans())
    for name in builtin_plans():
        n = sum(1 for _ in load_plan(name).episodes())  # counted, not the plan's own size
        assert re.search(rf"^  {re.escape(name)}\s+{n:,} episodes: \S", out, re.M), name


def test_version_in_process(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"encircle {encircle.__version__}"


def test_python_m_encircle_version() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "encircle", "--version"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"encircle {encircle.__version__}"


def test_imports_stay_light() -> None:
    code = (
        "import sys, encircle, encircle.cli\n"
        "assert 'matplotlib' not in sys.modules, 'import encircle loaded matplotlib'\n"
        "import encircle.viz\n"
        "assert 'matplotlib.pyplot' not in sys.modules, 'encircle.viz loaded pyplot'\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=False
    )
    assert proc.returncode == 0, proc.stderr


def test_episode_file_is_deterministic(tmp_path: Path) -> None:
    argv = ["run", "--max-steps", "20", "--no-plot", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "a")]) == 0
    assert main([*argv, "--out", str(tmp_path / "b")]) == 0
    a = load_episode(tmp_path / "a" / "paper-egp-tmpc-widest-gap-seed0.npz")
    b = load_episode(tmp_path / "b" / "paper-egp-tmpc-widest-gap-seed0.npz")
    assert np.array_equal(a.pursuers, b.pursuers) and np.array_equal(a.evader, b.evader)


def test_run_animate_writes_a_gif(tmp_path) -> None:
    from PIL import Image

    status = main(
        [
            "run",
            "--out",
            str(tmp_path),
            "--max-steps",
            "12",
            "--no-plot",
            "--animate",
            "--stride",
            "4",
        ]
    )
    assert status == 0
    gif = tmp_path / "paper-egp-tmpc-widest-gap-seed0.gif"
    with Image.open(gif) as im:
        assert im.n_frames == 4  # t = 0, 4, 8 and the final state 12


EXAMPLE_TEAMS = Path(__file__).resolve().parents[1] / "examples" / "teams.toml"


@pytest.mark.slow
def test_run_teams_prints_per_evader_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from encircle.teams import load_team_episode

    args = ["run", "--scenario", str(EXAMPLE_TEAMS), "--evader", "split", "--out", str(tmp_path)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "2/2 evaders captured" in out and "0 guarantees lost" in out
    assert "evader 0: captured at step" in out and "evader 1: captured at step" in out
    npz = tmp_path / "teams-egp-tmpc-split-seed0.npz"
    assert npz.is_file() and npz.with_suffix(".png").read_bytes()[:8] == PNG_SIGNATURE
    ep = load_team_episode(npz)
    assert ep.n_evaders == 2 and ep.captured and ep.losses == ()


def test_run_teams_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = ["run", "--scenario", str(EXAMPLE_TEAMS), "--out", str(tmp_path)]
    assert main([*base, "--strategy", "egp-tmpc-x"]) == 2
    assert "cannot play 2 evaders" in one_error_line(capsys.readouterr().err)
    assert main([*base, "--evader", "no-such-evader"]) == 2
    one_error_line(capsys.readouterr().err)
    few = tmp_path / "few.toml"
    few.write_text(
        "pursuers = [[30, 0], [0, 30], [-30, 0], [0, -30], [20, 20], [-20, -20]]\n"
        "evaders = [[0, 0], [3, 1]]\n"
    )
    assert main(["run", "--scenario", str(few), "--out", str(tmp_path)]) == 2
    assert "cannot be covered" in one_error_line(capsys.readouterr().err)


def test_run_prints_capture_over_the_lower_bound(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from encircle.capture_bound import capture_time_bound
    from encircle.scenario import Scenario

    argv = ["run", "--strategy", "direct-charge", "--evader", "straight", "--max-steps", "200"]
    assert main([*argv, "--out", str(tmp_path), "--no-plot", "--seed", "3"]) == 0
    out = capsys.readouterr().out
    ep = load_episode(tmp_path / "paper-direct-charge-straight-seed3.npz")
    low = capture_time_bound(Scenario.paper()).steps
    assert ep.captured and low >= 1
    expected = f"captured at step {ep.capture_step} ({ep.capture_step / low:.2f} x the "
    assert expected + f"capture-time lower bound {low}, which holds against the best evader)" in out
    # not captured: the bound is printed beside the steps played
    assert main([*argv[:-1], "2", "--out", str(tmp_path), "--no-plot", "--quiet"]) == 0
    capsys.readouterr()
    assert main([*argv[:-1], "2", "--out", str(tmp_path / "b"), "--no-plot"]) == 0
    assert f"not captured in 2 steps (capture-time lower bound {low})" in capsys.readouterr().out
