"""The benchmark suite runs end to end at tiny sizes and reports every row (no timings checked)."""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from benchmarks.suite import (
    EPISODES,
    GROUPS,
    BenchConfig,
    _family_starts,
    _solver_clock,
    clear_memos,
    format_report,
    run_suite,
)

import encircle.cli
import encircle.kernels
from encircle import ValidationError
from encircle.cli import bench as bench_command
from encircle.cli.bench import register

TINY = BenchConfig(
    solves=30,
    horizons=(5, 10),
    team_sizes=(5, 20),
    team_steps=8,
    episodes=2,
    batch=200,
    egp_sizes=(7, 100),
    egp_repeats=2,
    sweep=4,
    batch_episodes=4,
    batch_serial=2,
)


@pytest.fixture(scope="module")
def report():
    return run_suite(TINY)


def test_every_row_is_reported(report) -> None:
    names = {(r.group, r.name) for r in report.rows}
    assert {r.group for r in report.rows} == set(GROUPS)

    def has(group: str, *words: str) -> bool:
        return any(g == group and all(w in n for w in words) for g, n in names)

    assert has("tube-qp", "encircle", "trajectory")
    assert has("tube-qp", "control_xy")
    assert has("tube-qp", "random states")
    assert has("tube-qp", "cache off")
    assert has("tube-qp", "bare solver")
    assert has("tube-qp", "cvxpy")
    for strategy in ("egp-tmpc", "voronoi", "direct-charge"):
        for n in TINY.team_sizes:
            assert has("team-step", strategy, f"N={n}"), (strategy, n)
    assert has("episode", "norm inf") and has("episode", "norm 2")
    assert has("episode", "voronoi vs straight")
    for r in report.rows:
        if r.group == "episode":
            assert r.extra["bare_loop_ratio"] > 1 and "bare loop" in r.note
            assert ("numba kernels" in r.name) == (r.extra["kernels"] == "numba")
    # each paper episode with the reference code, and again with the kernels
    backends = ["python", "numba"] if encircle.kernels.available() else ["python"]
    for norm, strategy, evader in EPISODES:
        got = [
            r.extra["kernels"]
            for r in report.rows
            if r.group == "episode"
            and r.name.startswith(f"paper scenario (norm {norm}), ")
            and f"{strategy} vs {evader}" in r.name
        ]
        assert got == backends, (norm, strategy)
    for pair in ("egp-tmpc vs widest-gap", "voronoi vs straight"):
        row = next(r for r in report.rows if r.group == "batch" and pair in r.name)
        assert row.extra["B"] == TINY.batch_episodes and row.extra["ratio"] > 0
    assert has("batch", "cold") and has("batch", "warm") and has("batch", "hinted")
    for n in TINY.egp_sizes:
        assert has("egp", f"N={n}, M=4")
    for k in TINY.horizons:
        assert has("horizon", f"K={k}", "encircle") and has("horizon", f"K={k}", "bare")
        assert has("horizon", f"K={k}", "control_xy")
    assert has("memory", "after 1 episodes") and has("memory", "after 4 episodes")
    for r in report.rows:
        assert r.machine == report.machine["tag"]
        if r.median is not None:
            assert r.median > 0 and (r.p99 is None or r.p99 >= r.median)


def test_cvxpy_row_answers_the_same_qp(report) -> None:
    pytest.importorskip("cvxpy", reason="the cvxpy row needs the bench extra")
    cvx = next(r for r in report.rows if r.group == "tube-qp" and "cvxpy" in r.name)
    assert cvx.extra["max_input_error"] < 1e-3  # the same QP, answered by another solver


def test_rows_carry_the_facts_they_claim(report) -> None:
    warm = next(r for r in report.rows if r.group == "batch" and "warm" in r.name)
    assert warm.extra["max_error_vs_daqp"] < 1e-9
    assert "hit rate 1.0000" in warm.note
    assert all(r.extra["found"] == TINY.egp_repeats for r in report.rows if r.group == "egp")


def test_report_prints_machine_table_and_targets(report) -> None:
    text = format_report(report)
    assert report.machine["cpu"] in text and "median" in text and "p99" in text
    for r in report.rows:
        assert r.name in text
    assert "targets (issue 5):" in text and "targets (issue 14):" in text
    for t in report.targets:
        assert t.name in text
    assert {t.name for t in report.targets} >= {
        "tube QP K=10 median",
        "tube QP vs cvxpy",
        "tube QP vs bare solver call",
        "egp-tmpc team step N=5",
        "paper episode end to end",
        "batched path per QP (warm, 10,000)",
        "sweep memory flat in episodes",
        "paper episode, egp-tmpc vs widest-gap",
        "paper episode, voronoi vs straight",
        "batched vs serial, egp-tmpc vs widest-gap",
        "batched vs serial, voronoi vs straight",
    }
    # the tiny sweep's first checkpoint (1 episode) comes before the bounded caches fill:
    # its growth is printed but not judged
    mem = next(t for t in report.targets if t.name == "sweep memory flat in episodes")
    assert mem.met is None and mem.detail.startswith("not judged: the first checkpoint (1 ")
    for t in report.targets:  # a missed ratio says by what factor (not "missed by 98x")
        if t.name.startswith("batched vs serial") and t.met is False:
            pair = t.name.removeprefix("batched vs serial, ")
            row = next(r for r in report.rows if r.group == "batch" and pair in r.name)
            assert t.detail.startswith(f"short by a factor {100 / float(row.extra['ratio']):.1f}")
            capped = float(row.extra["ratio_bound"]) < 100
            assert ("the native solver calls alone cap it at" in t.detail) == capped
    if encircle.kernels.available():
        assert {t.name for t in report.targets} >= {
            "paper episode, egp-tmpc vs widest-gap, numba kernels",
            "paper episode, voronoi vs straight, numba kernels",
        }
    assert {t.issue for t in report.targets} == {5, 14}
    data = json.loads(json.dumps(report.to_dict()))
    assert data["schema"] == "encircle.bench/1"
    assert len(data["rows"]) == len(report.rows)
    assert all(row["machine_info"]["cpu"] == report.machine["cpu"] for row in data["rows"])


def test_batch_rows_carry_the_solver_floor(report) -> None:
    egp = next(r for r in report.rows if r.group == "batch" and "egp-tmpc vs" in r.name)
    assert egp.extra["solver_time_per_episode"] > 0
    assert egp.extra["daqp_calls_per_episode"] > 0 and egp.extra["highs_calls_per_episode"] >= 1
    assert 0 < egp.extra["highs_time_per_episode"] < egp.extra["solver_time_per_episode"]
    assert 0 < egp.extra["ratio_bound"] < math.inf and "inside DAQP and HiGHS" in egp.note
    vor = next(r for r in report.rows if r.group == "batch" and "voronoi vs" in r.name)
    assert vor.extra["solver_time_per_episode"] == 0 and "no native solver calls" in vor.note


def test_solver_clock_times_the_same_games() -> None:
    import daqp

    import encircle.partition
    import encircle.tube.controller
    import encircle.tube.solvers.daqp_
    from encircle.batch import simulate_batch_table

    starts = _family_starts(6, seed=5)
    seeds = list(range(len(starts)))
    fields = ("status", "captured", "capture_step", "steps", "min_hull_margin", "solver_failures")
    clear_memos()
    plain = simulate_batch_table(starts, "egp-tmpc", "widest-gap", seeds)
    clear_memos()
    with _solver_clock() as clock:
        timed = simulate_batch_table(starts, "egp-tmpc", "widest-gap", seeds)
    for name in fields:  # the timers change no answer
        a, b = np.asarray(getattr(plain, name)), np.asarray(getattr(timed, name))
        assert a.tobytes() == b.tobytes() and a.dtype == b.dtype, name
    played = int(np.sum(np.asarray(plain.status) == "played"))
    assert played > 0
    # every start solves Algorithm 1's LP, and its tubes' QPs, inside the timed solvers
    assert clock.highs_calls >= played and clock.highs > 0
    assert clock.daqp_calls >= played and clock.daqp > 0
    assert clock.total == clock.daqp + clock.highs
    for module in (
        encircle.tube.solvers.daqp_,
        encircle.tube.controller,
        encircle.partition,
    ):
        assert module.daqp is daqp  # restored after the block
    assert encircle.partition._highs_solver.__name__ == "_highs_solver"
    with _solver_clock() as clock:  # a strategy without solvers makes no call
        simulate_batch_table(starts, "voronoi", "straight", seeds)
    assert clock.daqp_calls == clock.highs_calls == 0 and clock.total == 0.0


def test_cli_subcommand_writes_json(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(encircle.cli, "COMMAND_MODULES", ("encircle.cli.bench",))
    out = tmp_path / "bench.json"
    status = encircle.cli.main(["bench", "--quick", "--only", "egp", "--json", str(out)])
    assert status == 0
    data = json.loads(out.read_text())
    assert {row["group"] for row in data["rows"]} == {"egp"}
    assert any(row["extra"]["N"] == 1000 for row in data["rows"])


def test_register_adds_a_parser_with_a_handler() -> None:
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    args = parser.parse_args(["bench", "--only", "egp", "--only", "memory", "--no-cvxpy"])
    assert args.only == ["egp", "memory"] and args.no_cvxpy and callable(args.handler)
    with pytest.raises(SystemExit):
        parser.parse_args(["bench", "--only", "nonsense"])


def test_bad_config_names_the_field() -> None:
    with pytest.raises(ValidationError, match=r"BenchConfig\.solves"):
        BenchConfig(solves=0)
    with pytest.raises(ValidationError, match="unknown group 'gpu'"):
        BenchConfig(groups=("gpu",))


def test_python_m_benchmarks_runs_from_the_repo_root() -> None:
    root = Path(__file__).resolve().parents[1]
    res = subprocess.run(
        [sys.executable, "-m", "benchmarks", "--help"],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 0, res.stderr
    assert "--quick" in res.stdout and "--json" in res.stdout


def test_cli_groups_match_the_suite() -> None:
    assert bench_command.GROUPS == GROUPS


def test_bench_outside_a_clone_is_one_line(monkeypatch, tmp_path, capsys) -> None:
    monkeypatch.setattr(bench_command, "find_suite", lambda: None)
    monkeypatch.delitem(sys.modules, "benchmarks.suite", raising=False)
    monkeypatch.setattr(encircle.cli, "COMMAND_MODULES", ("encircle.cli.bench",))
    assert encircle.cli.main(["bench", "--quick"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "source tree" in err[0]


def test_bench_cells_prints_every_cell(capsys) -> None:
    from benchmarks import bench_cells

    from encircle.experiments import load_plan

    # paper-claim has options for the lookahead evader, left out here with the costly ones
    skip = ["lookahead", "dominance", "max-min", "repulsion", "voronoi-centroid"]
    assert bench_cells.main(["--plan", "paper-claim", "--batch", "1", "--skip", *skip]) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| ") and "---" not in line]
    plan = load_plan("paper-claim")
    cells = len(plan.axes.strategy) * len([e for e in plan.axes.evader if e not in skip])
    assert len(rows) == 1 + cells  # the header and one row per cell
    assert not any(f"| {name} |" in row for row in rows for name in skip)
    assert "mean CPU per episode over the cells" in out
