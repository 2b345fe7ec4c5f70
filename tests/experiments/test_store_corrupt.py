"""A damaged results store: SQLite corruption and wrongly typed values are StoreErrors."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest
from tests.references import one_error_line

from encircle.cli import main
from encircle.errors import EncircleError, StoreError
from encircle.experiments.store import EpisodeResult, ResultStore, load_results

PAGE = 4096


def _result(k: int) -> EpisodeResult:
    return EpisodeResult(
        id=f"ring/n5/r1.1/inf/egp-tmpc/straight/{k:05d}",
        plan="tiny",
        package_version="0",
        family="ring",
        n_pursuers=5,
        speed_ratio=1.1,
        norm="inf",
        strategy="egp-tmpc",
        evader="straight",
        replicate=k,
        scenario_seed=k,
        seed=1000 + k,
        status="played",
        no_egp=False,
        captured=k % 2 == 0,
        capture_step=40 + k if k % 2 == 0 else None,
        steps=100,
        encirclement_kept=True,
        first_violation=None,
        min_hull_margin=0.5,
        initial_hull_margin=1.5,
        solver_failures=0,
        time_median_us=None,
        time_p99_us=None,
        wall_time_s=0.01,
        capture_bound=30,
    )


def _store(path: Path, rows: int = 300) -> Path:
    with ResultStore(path) as store:
        store.write(_result(k) for k in range(rows))
    return path


def _corrupt(path: Path) -> Path:
    """Zero the third page (as the review did): the file stays an SQLite file, damaged."""
    assert path.stat().st_size > 4 * PAGE
    with path.open("r+b") as f:
        f.seek(2 * PAGE)
        f.write(b"\0" * PAGE)
    db = sqlite3.connect(path)
    try:  # independent check that SQLite itself sees the damage
        found = db.execute("PRAGMA quick_check").fetchall()
        assert found != [("ok",)]
    except sqlite3.DatabaseError:
        pass
    finally:
        db.close()
    return path


def test_clean_store_loads(tmp_path: Path) -> None:
    frame = load_results(_store(tmp_path / "ok.sqlite"))
    assert len(frame) == 300
    assert frame["capture_step"].dropna().tolist() == [40 + k for k in range(0, 300, 2)]


@pytest.mark.parametrize("readonly", [True, False])
def test_corrupt_store_refused_on_open(tmp_path: Path, readonly: bool) -> None:
    path = _corrupt(_store(tmp_path / "cor.sqlite"))
    with pytest.raises(StoreError, match=r"'.*cor\.sqlite' is not a readable results store \("):
        ResultStore(path, readonly=readonly)
    if not readonly:  # the refused writer let go of its lock
        assert not path.with_name("cor.sqlite.lock").exists()


def test_load_results_of_corrupt_store(tmp_path: Path) -> None:
    path = _corrupt(_store(tmp_path / "cor.sqlite"))
    with pytest.raises(EncircleError, match="not a readable results store"):
        load_results(path)


def test_sqlite_error_after_open_is_store_error(tmp_path: Path) -> None:
    """An SQLite error of the file while a store is in use (not only at open)."""
    path = _store(tmp_path / "ok.sqlite", rows=3)
    store = ResultStore(path, readonly=True)

    class Damaged:  # a connection to a file that SQLite finds damaged mid-read
        def execute(self, *args: object) -> None:
            raise sqlite3.DatabaseError("database disk image is malformed")

        def close(self) -> None:
            pass

    real = store._db
    store._db = Damaged()  # type: ignore[assignment]
    try:
        for call in (store.count, store.stored_ids, store.rows, store.meta):
            with pytest.raises(StoreError, match=r"not a readable results store .*malformed"):
                call()
    finally:
        store._db = real
        store.close()


def test_cli_report_and_resume_refuse_corrupt_store(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _corrupt(_store(tmp_path / "cor.sqlite"))
    assert main(["report", str(path), "--no-plot"]) == 2
    assert "is not a readable results store" in one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "cor-report").exists()
    status = main(["sweep", "smoke", "--executor", "serial", "--out", str(path), "--resume"])
    captured = capsys.readouterr()
    assert status == 2
    assert "cor.sqlite' is not a readable results store" in one_error_line(captured.err)
    assert captured.out == ""  # nothing printed before the refusal


@pytest.mark.parametrize(
    ("sql", "column", "value"),
    [
        ("UPDATE episodes SET capture_step = 'abc'", "capture_step", "'abc'"),
        ("UPDATE episodes SET capture_step = 2.5 WHERE replicate = 4", "capture_step", "2.5"),
        ("UPDATE episodes SET min_hull_margin = 'x' WHERE replicate = 7", "min_hull_margin", "'x'"),
        ("UPDATE episodes SET captured = 'yes' WHERE replicate = 9", "captured", "'yes'"),
        ("UPDATE episodes SET strategy = x'00' WHERE replicate = 3", "strategy", "b'\\x00'"),
        ("UPDATE episodes SET capture_bound = 1e400 WHERE replicate = 5", "capture_bound", "inf"),
    ],
)
def test_wrongly_typed_value_is_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], sql: str, column: str, value: str
) -> None:
    path = _store(tmp_path / "drop.sqlite", rows=12)
    db = sqlite3.connect(path)
    db.execute(sql)
    db.commit()
    db.close()
    with pytest.raises(StoreError) as info:
        load_results(path)
    message = str(info.value)
    assert f"has {column} = {value}," in message and "drop.sqlite" in message
    assert main(["report", str(path), "--no-plot"]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert column in line and value in line


def test_whole_numbers_and_nulls_are_clean(tmp_path: Path) -> None:
    """What SQLite's column affinity normalises (3.0 -> 3, 5 -> '5') is not an error."""
    path = _store(tmp_path / "fine.sqlite", rows=6)
    db = sqlite3.connect(path)
    db.execute("UPDATE episodes SET steps = 3.0, strategy = 5 WHERE replicate = 1")
    db.execute("UPDATE episodes SET min_hull_margin = NULL WHERE replicate = 2")
    db.commit()
    db.close()
    frame = load_results(path)
    assert frame.loc[1, "steps"] == 3 and frame.loc[1, "strategy"] == "5"
