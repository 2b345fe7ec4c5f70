"""The SQLite results store: schema, batches, no duplicates, resume rules, DataFrame."""

from __future__ import annotations

import sqlite3
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import pytest

from encircle import __version__
from encircle.experiments import (
    EpisodeResult,
    Plan,
    ResultStore,
    StoreError,
    load_results,
    play,
)
from encircle.experiments.store import COLUMNS, STORE_SCHEMA


@pytest.fixture
def results(make_plan: Callable[..., Plan]) -> list[EpisodeResult]:
    plan = make_plan(seeds=1, family=("ring",), evader=("random",))
    return [play(spec) for spec in plan.episodes()]


def test_schema_and_meta(tmp_path: Path, make_plan: Callable[..., Plan]) -> None:
    path = tmp_path / "sub" / "r.sqlite"
    plan = make_plan()
    with ResultStore(path) as store:
        assert store.prepare(plan, resume=False) == 0
        meta = store.meta()
        assert meta["schema"] == STORE_SCHEMA
        assert meta["plan"] == "tiny" and meta["plan_fingerprint"] == plan.fingerprint
        assert meta["package_version"] == __version__
        assert store.plan().to_dict() == plan.to_dict()
        # crash safety while a writer has it open: WAL, full sync
        assert store._db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert store._db.execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL
    db = sqlite3.connect(path)
    # closed: back to the rollback journal, one self-contained file
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "delete"
    assert sorted(p.name for p in path.parent.iterdir()) == ["r.sqlite"]
    cols = [r[1] for r in db.execute("PRAGMA table_info(episodes)")]
    assert cols == [name for name, _ in COLUMNS]
    pk = [r[1] for r in db.execute("PRAGMA table_info(episodes)") if r[5]]
    assert pk == ["id"]


def test_write_is_idempotent(tmp_path: Path, results: list[EpisodeResult]) -> None:
    with ResultStore(tmp_path / "r.sqlite") as store:
        assert store.write(results) == len(results)
        # the same ids again, even with other values, add nothing and overwrite nothing
        changed = [replace(r, captured=not r.captured) for r in results]
        assert store.write(changed) == 0
        assert store.write([]) == 0
        assert store.count() == len(results)
        rows = store.rows()
    assert [r["id"] for r in rows] == sorted(r.id for r in results)
    by_id = {r.id: r for r in results}
    for row in rows:
        assert row == by_id[row["id"]].as_dict()


def test_a_failed_batch_leaves_nothing(tmp_path: Path, results: list[EpisodeResult]) -> None:
    bad = replace(results[0], id="bad", captured=[True])  # type: ignore[arg-type]
    with ResultStore(tmp_path / "r.sqlite") as store:
        with pytest.raises(sqlite3.Error):  # cannot bind a list: fails mid-batch
            store.write([*results[1:], bad])
        assert store.count() == 0
        assert store.write(results) == len(results)


def test_resume_rules(
    tmp_path: Path, make_plan: Callable[..., Plan], results: list[EpisodeResult]
) -> None:
    path = tmp_path / "r.sqlite"
    plan = make_plan()
    with ResultStore(path) as store:
        store.prepare(plan, resume=False)
        store.write(results)
        with pytest.raises(StoreError, match=r"already holds 2 episodes.*--resume"):
            store.prepare(plan, resume=False)
        assert store.prepare(plan, resume=True) == 2
        # a grown plan (more seeds) resumes: its ids extend the stored ones
        assert store.prepare(make_plan(seeds=5), resume=True) == 2
        other = Plan.from_dict({**plan.to_dict(), "seed": 99})
        with pytest.raises(StoreError, match="other settings"):
            store.prepare(other, resume=True)


def test_not_a_store(tmp_path: Path) -> None:
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not a database" * 100)
    with pytest.raises(StoreError, match="is not a results store"):
        ResultStore(junk)
    other = tmp_path / "other.sqlite"
    sqlite3.connect(other).execute("CREATE TABLE t (x)")
    with pytest.raises(StoreError, match="not an encircle results store"):
        ResultStore(other)
    with pytest.raises(StoreError, match="does not exist"):
        ResultStore(tmp_path / "missing.sqlite", create=False)
    (tmp_path / "afile").write_text("x")
    with pytest.raises(StoreError, match=r"'.*afile' is a file, not a directory"):
        ResultStore(tmp_path / "afile" / "deeper" / "r.sqlite")
    assert not (tmp_path / "missing.sqlite").exists()


def test_load_results_dataframe(tmp_path: Path, results: list[EpisodeResult]) -> None:
    path = tmp_path / "r.sqlite"
    with ResultStore(path) as store:
        store.write(results)
    df = load_results(path)
    assert list(df.columns) == [name for name, _ in COLUMNS]
    assert len(df) == len(results)
    assert str(df["captured"].dtype) == "boolean"
    assert str(df["capture_step"].dtype) == "Int64"
    row = df.set_index("id").loc[results[0].id]
    assert bool(row["captured"]) == results[0].captured
    assert int(row["capture_step"]) == results[0].capture_step
    assert row["seed"] == results[0].seed  # 63-bit integers survive


def test_a_schema_1_store_is_read_as_is_and_upgraded_by_a_writer(
    tmp_path: Path, make_plan: Callable[..., Plan], results: list[EpisodeResult]
) -> None:
    from encircle.experiments.store import READABLE_SCHEMAS

    path = tmp_path / "old.sqlite"
    old_columns = [(n, t) for n, t in COLUMNS if n != "capture_bound"]  # schema 1, by hand
    db = sqlite3.connect(path)
    db.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT)")
    db.execute(f"CREATE TABLE episodes ({', '.join(f'{n} {t}' for n, t in old_columns)})")
    db.execute("INSERT INTO meta VALUES ('schema', 'encircle.results/1')")
    old = results[0].as_dict()
    names = [n for n, _ in old_columns]
    db.execute(
        f"INSERT INTO episodes ({', '.join(names)}) VALUES ({', '.join('?' * len(names))})",
        [old[n] for n in names],
    )
    db.commit()
    db.close()
    assert READABLE_SCHEMAS == ("encircle.results/1", STORE_SCHEMA)
    # a reader: the row, with capture_bound None; nothing changes in the file
    with ResultStore(path, readonly=True) as store:
        (row,) = store.rows()
        assert store.meta()["schema"] == "encircle.results/1"
    assert row == {**old, "capture_bound": None}
    frame = load_results(path)
    assert frame["capture_bound"].isna().all() and len(frame) == 1
    db = sqlite3.connect(path)
    assert "capture_bound" not in [r[1] for r in db.execute("PRAGMA table_info(episodes)")]
    db.close()
    # a writer adds the column, records schema 2 and keeps the old row
    with ResultStore(path) as store:
        assert store.meta()["schema"] == STORE_SCHEMA
        new = replace(results[1], capture_bound=17)
        assert store.write([new]) == 1
        rows = {r["id"]: r for r in store.rows()}
    assert rows[old["id"]] == {**old, "capture_bound": None}
    assert rows[new.id] == new.as_dict() and rows[new.id]["capture_bound"] == 17


def test_an_unknown_schema_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "future.sqlite"
    db = sqlite3.connect(path)
    db.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT)")
    db.execute("CREATE TABLE episodes (id TEXT PRIMARY KEY)")
    db.execute("INSERT INTO meta VALUES ('schema', 'encircle.results/9')")
    db.commit()
    db.close()
    with pytest.raises(StoreError, match=r"schema 'encircle\.results/9', expected one of"):
        ResultStore(path, readonly=True)
