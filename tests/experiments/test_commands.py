"""``encircle sweep`` and ``encircle report``: through encircle.cli and on their own."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

import encircle.cli
from encircle.cli.experiments import main as experiments_main
from encircle.experiments import Plan, ResultStore, load_plan, run_sweep

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def cli(monkeypatch: pytest.MonkeyPatch) -> Callable[[list[str]], int]:
    """``encircle.cli.main`` with this module registered, as the lead will register it."""
    monkeypatch.setattr(encircle.cli, "COMMAND_MODULES", ("encircle.cli.experiments",))
    return encircle.cli.main


def _error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("encircle: error: ") and "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize(
    "only",
    [
        pytest.param(["--only", "family=ring"], id="one-family"),
        pytest.param([], id="whole", marks=pytest.mark.slow),
    ],
)
def test_smoke_plan_then_report(
    tmp_path: Path,
    cli: Callable[[list[str]], int],
    capsys: pytest.CaptureFixture[str],
    only: list[str],
) -> None:
    out = tmp_path / "smoke.sqlite"
    assert cli(["sweep", "smoke", "--out", str(out), "--executor", "serial", *only]) == 0
    captured = capsys.readouterr()
    plan = load_plan("smoke")
    if only:
        plan = plan.select(family="ring")
    assert f"sweep 'smoke': {plan.size} episodes" in captured.out
    assert f"ran {plan.size} in" in captured.out
    assert "episodes/s (serial, 1 worker)" in captured.out
    assert captured.err == ""  # not a terminal: no progress bar
    with ResultStore(out, readonly=True) as store:
        assert store.count() == plan.size
        rows = store.rows()
    assert {r["family"] for r in rows} == set(plan.axes.family)

    assert cli(["report", str(out), *(["--no-plot"] if only else [])]) == 0
    printed = capsys.readouterr().out
    target = tmp_path / "smoke-report"
    assert f"wrote {target / 'report.md'}" in printed
    assert f"wrote {target / 'report.html'}" in printed
    assert "| family | evader | capture % egp-tmpc |" in printed  # the headline table
    # issue 13: per cell, capture steps against the lower bound (stored per start)
    assert "| capture / bound median | capture / bound worst |" in printed
    assert all(r["capture_bound"] is not None and r["capture_bound"] >= 1 for r in rows)
    md = (target / "report.md").read_text(encoding="utf-8")
    assert "## Headline: the paper's claim" in md and "smoke" in md
    if only:
        assert not list(target.glob("*.png"))
    else:
        assert (target / "capture_rate.png").read_bytes().startswith(PNG)


@pytest.mark.slow
def test_only_restricts_axes(
    tmp_path: Path, cli: Callable[[list[str]], int], capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "r.sqlite"
    args = [
        "sweep",
        "smoke",
        "--out",
        str(out),
        "--executor",
        "serial",
        "--quiet",
        "--only",
        "strategy=egp-tmpc",
        "--only",
        "family=ring,clustered",
    ]
    assert cli(args) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1 and "episodes/s" in lines[0]  # --quiet: the final line only
    with ResultStore(out, readonly=True) as store:
        rows = store.rows()
        recorded = store.plan()
    smoke = load_plan("smoke")
    assert recorded.to_dict() == smoke.to_dict()  # the whole plan, not the selection
    assert len(rows) == 2 * len(smoke.axes.evader) * smoke.seeds
    assert {r["strategy"] for r in rows} == {"egp-tmpc"}
    assert {r["family"] for r in rows} == {"ring", "clustered"}
    # the rest of the plan resumes into the same store
    assert (
        cli(["sweep", "smoke", "--out", str(out), "--executor", "serial", "--quiet", "--resume"])
        == 0
    )
    assert f"({len(rows)} from before)" in capsys.readouterr().out


def test_only_leaves_out_an_evader_with_options(
    tmp_path: Path, cli: Callable[[list[str]], int], capsys: pytest.CaptureFixture[str]
) -> None:
    """``--only evader=...`` without the evader that has options (as ``efficiency``'s
    ``lookahead``): the selection runs, and the rest of the plan resumes into the store."""
    plan = tmp_path / "p.toml"
    plan.write_text(
        'name = "opts"\nseeds = 1\nseed = 3\n[axes]\nfamily = ["ring"]\nn_pursuers = [5]\n'
        'speed_ratio = [1.1]\nnorm = ["inf"]\nstrategy = ["direct-charge"]\n'
        'evader = ["straight", "lookahead"]\n[scenario]\nmax_steps = 40\n'
        "[evader_options.lookahead]\ndepth = 1\n"
    )
    out = tmp_path / "r.sqlite"
    base = ["sweep", str(plan), "--out", str(out), "--executor", "serial", "--quiet"]
    assert cli([*base, "--only", "evader=straight"]) == 0
    with ResultStore(out, readonly=True) as store:
        assert {r["evader"] for r in store.rows()} == {"straight"}
    assert cli([*base, "--resume"]) == 0
    assert "(1 from before)" in capsys.readouterr().out
    with ResultStore(out, readonly=True) as store:
        assert {r["evader"] for r in store.rows()} == {"straight", "lookahead"}


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["sweep", "nonesuch"], "unknown plan 'nonesuch'"),
        (["sweep", "smoke", "--only", "colour=red"], "unknown axis 'colour'"),
        (["sweep", "smoke", "--only", "strategy"], "--only must look like AXIS=VALUE"),
        (["sweep", "smoke", "--only", "n_pursuers=five"], "'five' is not a number"),
        (["sweep", "smoke", "--only", "strategy=voronoi"], "not in the plan's axes.strategy"),
        (
            ["sweep", "smoke", "--executor", "serial", "--scheduler", "tcp://127.0.0.1:1"],
            "needs executor 'dask'",
        ),
        (["sweep", "smoke", "--scheduler", "127.0.0.1:8786"], "like 'tcp://HOST:PORT'"),
        (["sweep", "smoke", "--workers", "0"], "workers must be an integer >= 1, got 0"),
        (["sweep", "smoke", "--chunk-size", "0"], "--chunk-size must be >= 1, got 0"),
        (["report", "missing.sqlite"], "does not exist"),
    ],
)
def test_errors_are_one_line(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    cli: Callable[[list[str]], int],
    capsys: pytest.CaptureFixture[str],
    args: list[str],
    message: str,
) -> None:
    monkeypatch.chdir(tmp_path)
    assert cli(args) == 2
    assert message in _error_line(capsys.readouterr().err)
    assert not (tmp_path / "runs").exists()  # nothing written on bad input


def test_bad_plan_file_is_one_line(
    tmp_path: Path, cli: Callable[[list[str]], int], capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "b"\nseeds = 1\nrepeats = 3\n', encoding="utf-8")
    assert cli(["sweep", str(bad), "--out", str(tmp_path / "r.sqlite")]) == 2
    line = _error_line(capsys.readouterr().err)
    assert "unknown field(s) ['repeats']" in line and str(bad) in line


def test_default_output_path(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    make_plan: Callable[..., Plan],
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.chdir(tmp_path)
    plan = make_plan(seeds=1, family=("ring",), evader=("random",))
    (tmp_path / "p.toml").write_text(plan.to_toml(), encoding="utf-8")
    assert experiments_main(["sweep", "p.toml", "--executor", "serial", "--quiet"]) == 0
    assert (tmp_path / "runs" / "tiny.sqlite").is_file()
    assert experiments_main(["report", "runs/tiny.sqlite", "--no-plot", "--quiet"]) == 0
    printed = capsys.readouterr().out.split()
    # the report, then its worst episodes' viewers: every file it wrote, one per line
    start = printed.index(str(Path("runs/tiny-report/report.md")))
    assert printed[start + 1] == str(Path("runs/tiny-report/report.html"))
    viewers = printed[start + 2 :]
    written = sorted(str(p) for p in Path("runs/tiny-report/viewers").iterdir())
    assert viewers and sorted(viewers) == written


def test_progress_bar_shows_rate_and_eta(tmp_path: Path, make_plan: Callable[..., Plan]) -> None:
    buf = io.StringIO()
    with ResultStore(tmp_path / "r.sqlite") as store:
        run_sweep(make_plan(seeds=1), store, chunk_size=1, progress=True, progress_file=buf)
    text = buf.getvalue()
    assert "8/8" in text and "ep/s" in text and "<" in text  # count, rate, elapsed<eta


def test_experiments_import_is_light() -> None:
    code = (
        "import sys, json\n"
        "import encircle.experiments, encircle.cli.experiments\n"
        "heavy = ['pandas', 'matplotlib', 'dask', 'distributed', 'tqdm']\n"
        "print(json.dumps([m for m in heavy if m in sys.modules]))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    ).stdout
    assert json.loads(out) == []


def test_no_batch_plays_one_by_one_and_stores_the_same_rows(
    tmp_path: Path,
    cli: Callable[[list[str]], int],
    capsys: pytest.CaptureFixture[str],
    rows_of: Callable[[Path], list[dict[str, str]]],
) -> None:
    only = ["--only", "family=ring", "--only", "strategy=direct-charge", "--executor", "serial"]
    single, batched = tmp_path / "single.sqlite", tmp_path / "batched.sqlite"
    assert cli(["sweep", "smoke", "--out", str(single), "--no-batch", *only]) == 0
    assert "into " in (text := capsys.readouterr().out) and ", one by one" in text
    assert cli(["sweep", "smoke", "--out", str(batched), *only]) == 0
    assert ", in batches" in capsys.readouterr().out
    assert rows_of(batched) == rows_of(single) and len(rows_of(single)) == 4
    with ResultStore(single, readonly=True) as store:
        assert all(r["time_median_us"] is not None for r in store.rows())
    with ResultStore(batched, readonly=True) as store:
        assert all(r["time_median_us"] is None for r in store.rows())
