"""The report's counts: an episode that could not start is not captured (captured + not = n)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from encircle.experiments import Axes, EpisodeResult, Plan, ResultStore, load_results
from encircle.experiments.analysis import summarize, write_report

_PLAYED = EpisodeResult(
    id="",
    plan="counts",
    package_version="0.1.0",
    family="near-degenerate",
    n_pursuers=5,
    speed_ratio=1.1,
    norm="inf",
    strategy="egp-tmpc",
    evader="straight",
    replicate=0,
    scenario_seed=1,
    seed=2,
    status="played",
    no_egp=False,
    captured=True,
    capture_step=20,
    steps=20,
    encirclement_kept=True,
    first_violation=None,
    min_hull_margin=1.0,
    initial_hull_margin=20.0,
    solver_failures=0,
    time_median_us=50.0,
    time_p99_us=90.0,
    wall_time_s=0.01,
    capture_bound=10,
)


def _store(tmp_path: Path) -> Path:
    """One cell of 4: captured, played and not captured, no EGP, infeasible tube."""
    not_started = {
        "captured": False,
        "capture_step": None,
        "steps": 0,
        "encirclement_kept": False,
        "min_hull_margin": None,
        "time_median_us": None,
        "time_p99_us": None,
    }
    rows = [
        replace(_PLAYED, id="c/0", replicate=0),
        replace(_PLAYED, id="c/1", replicate=1, captured=False, capture_step=None, steps=400),
        replace(_PLAYED, id="c/2", replicate=2, status="no-egp", no_egp=True, **not_started),
        replace(_PLAYED, id="c/3", replicate=3, status="infeasible", **not_started),
    ]
    path = tmp_path / "counts.sqlite"
    plan = Plan(
        name="counts",
        seeds=4,
        axes=Axes(family=("near-degenerate",), strategy=("egp-tmpc",), evader=("straight",)),
    )
    with ResultStore(path) as store:
        store.prepare(plan, resume=False)
        assert store.write(rows) == 4
    return path


def test_not_captured_counts_the_episodes_that_never_started(tmp_path: Path) -> None:
    (cell,) = summarize(load_results(_store(tmp_path))).to_dict("records")
    assert cell["n"] == 4 and cell["played"] == 2 and cell["not_started"] == 2
    assert cell["captured"] == 1 and cell["capture_rate"] == 0.25
    assert cell["not_captured"] == 3  # one played to max_steps, two that could not start
    assert cell["captured"] + cell["not_captured"] == cell["n"]
    assert cell["no_egp"] == 1 and cell["no_egp_rate"] == 0.25
    assert cell["success"] == 1 and cell["success_rate"] == 0.25
    assert cell["violations"] == 0 and cell["violation_rate"] == 0.0  # over played episodes


def test_the_printed_bound_table_agrees_with_the_capture_rate(tmp_path: Path) -> None:
    path = _store(tmp_path)
    report = write_report(path, tmp_path / "out", figures=False, viewers=False)
    table = report.bound_markdown
    header, _, row = table.splitlines()[:3]
    cells = dict(
        zip(
            [c.strip() for c in header.strip("|").split("|")],
            [c.strip() for c in row.strip("|").split("|")],
            strict=True,
        )
    )
    assert cells["n"] == "4" and cells["capture %"] == "25.0"
    assert cells["not captured"] == "3"
    n, rate = int(cells["n"]), float(cells["capture %"]) / 100
    assert round(n * rate) + int(cells["not captured"]) == n
    md = report.markdown.read_text(encoding="utf-8")
    assert "those that could not start included" in md
