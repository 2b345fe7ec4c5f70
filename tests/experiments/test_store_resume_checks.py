"""A resumed sweep refuses a store that a report would refuse: wrong types, a lost table."""

from __future__ import annotations

import sqlite3
from collections.abc import Callable
from pathlib import Path

import pytest
from tests.references import one_error_line

from encircle.cli import main
from encircle.errors import StoreError
from encircle.experiments import Plan, ResultStore, SerialExecutor, load_results, run_sweep


def _swept(tmp_path: Path, make_plan: Callable[..., Plan]) -> tuple[Path, Plan]:
    small = make_plan(
        seeds=1, family=("ring",), strategy=("direct-charge",), evader=("random", "widest-gap")
    )
    path = tmp_path / "swept.sqlite"
    with ResultStore(path) as store:
        run_sweep(small, store, SerialExecutor())
    return path, small


def _edit(path: Path, sql: str) -> None:
    db = sqlite3.connect(path)
    db.execute(sql)
    db.commit()
    db.close()


@pytest.mark.parametrize(
    ("sql", "column", "value"),
    [
        ("UPDATE episodes SET captured = 'yes'", "captured", "'yes'"),
        ("UPDATE episodes SET captured = 2 WHERE evader = 'random'", "captured", "2"),
        ("UPDATE episodes SET min_hull_margin = 'x'", "min_hull_margin", "'x'"),
        ("UPDATE episodes SET capture_step = 'abc'", "capture_step", "'abc'"),
        ("UPDATE episodes SET steps = 2.5 WHERE evader = 'random'", "steps", "2.5"),
        ("UPDATE episodes SET strategy = x'00'", "strategy", "b'\\x00'"),
        ("UPDATE episodes SET capture_bound = 1e400", "capture_bound", "inf"),
    ],
)
def test_a_resume_refuses_wrongly_typed_values_as_the_report_does(
    tmp_path: Path, make_plan: Callable[..., Plan], sql: str, column: str, value: str
) -> None:
    path, small = _swept(tmp_path, make_plan)
    _edit(path, sql)
    with pytest.raises(StoreError) as report:
        load_results(path)
    grown = make_plan(
        seeds=2, family=("ring",), strategy=("direct-charge",), evader=("random", "widest-gap")
    )
    for plan in (small, grown):  # nothing to run, or rows to add: refused either way
        with ResultStore(path) as store, pytest.raises(StoreError) as resume:
            run_sweep(plan, store, SerialExecutor(), resume=True)
        assert str(resume.value) == str(report.value)
        assert f"has {column} = {value}, expected" in str(resume.value)
    with ResultStore(path, readonly=True) as store:
        assert store.count() == 2  # the damaged store did not grow


def test_clean_values_and_sqlite_normalised_ones_resume(
    tmp_path: Path, make_plan: Callable[..., Plan]
) -> None:
    path, small = _swept(tmp_path, make_plan)
    _edit(path, "UPDATE episodes SET steps = 3.0, min_hull_margin = NULL, first_violation = 4")
    with ResultStore(path) as store:
        assert run_sweep(small, store, SerialExecutor(), resume=True).ran == 0


def test_a_store_without_its_episodes_table_is_refused(
    tmp_path: Path, make_plan: Callable[..., Plan], capsys: pytest.CaptureFixture[str]
) -> None:
    path, _ = _swept(tmp_path, make_plan)
    _edit(path, "DROP TABLE episodes")
    with pytest.raises(StoreError, match="has the meta table of an encircle results store but no"):
        ResultStore(path)
    status = main(["sweep", "smoke", "--executor", "serial", "--out", str(path), "--resume"])
    assert status == 2
    assert "but no episodes table; the store was edited or is damaged" in one_error_line(
        capsys.readouterr().err
    )
    # an SQLite file of another program with a table called meta is not called damaged
    other = tmp_path / "other.sqlite"
    _edit(other, "CREATE TABLE meta (k TEXT)")
    with pytest.raises(StoreError, match="is not an encircle results store"):
        ResultStore(other)


def test_load_results_gives_the_real_columns_one_dtype_however_the_store_was_written(
    tmp_path: Path, make_plan: Callable[..., Plan]
) -> None:
    import numpy as np

    small = make_plan(seeds=1, family=("ring",), strategy=("direct-charge",), evader=("random",))
    frames = []
    for batch in (True, False):  # the timing columns may be NULL in one and not the other
        path = tmp_path / f"batch-{batch}.sqlite"
        with ResultStore(path) as store:
            run_sweep(small, store, SerialExecutor(), batch=batch)
        if batch:  # as a batched sweep of a strategy that records no controller times
            _edit(path, "UPDATE episodes SET time_median_us = NULL, time_p99_us = NULL")
        frames.append(load_results(path))
    batched, single = frames
    assert bool(batched["time_median_us"].isna().all())
    for name in ("time_median_us", "time_p99_us", "wall_time_s", "min_hull_margin"):
        assert batched[name].dtype == single[name].dtype == np.float64, name
    assert bool(single["time_median_us"].notna().all())


def test_resume_and_report_name_the_same_bad_value(
    tmp_path: Path, make_plan: Callable[..., Plan]
) -> None:
    """Flags first, row by row, as the report reads them; then column by column."""
    path, small = _swept(tmp_path, make_plan)
    _edit(path, "UPDATE episodes SET captured = 2 WHERE evader = 'random'")
    _edit(path, "UPDATE episodes SET speed_ratio = 'x' WHERE evader = 'widest-gap'")
    with pytest.raises(StoreError) as report:
        load_results(path)
    with ResultStore(path) as store, pytest.raises(StoreError) as resume:
        run_sweep(small, store, SerialExecutor(), resume=True)
    assert str(resume.value) == str(report.value)
