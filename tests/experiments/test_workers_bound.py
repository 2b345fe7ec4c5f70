"""The bound on ``workers`` (``MAX_WORKERS``) and a pool of no more processes than chunks."""

from __future__ import annotations

import re
from collections.abc import Callable
from concurrent.futures import Future
from pathlib import Path
from typing import Any, ClassVar

import pytest

import encircle.cli
from encircle.errors import ValidationError
from encircle.experiments import Plan, ResultStore, executors, run_sweep
from encircle.experiments.executors import (
    MAX_WORKERS,
    DaskExecutor,
    ProcessExecutor,
    SerialExecutor,
    make_executor,
)


def test_bound_is_256() -> None:
    assert MAX_WORKERS == 256


@pytest.mark.parametrize("workers", [257, 100_000, 10**12])
def test_too_many_workers_is_a_clear_error(workers: int) -> None:
    want = (
        re.escape("workers must be at most 256 (MAX_WORKERS") + ".*" + re.escape(f"got {workers}")
    )
    with pytest.raises(ValidationError, match=want):
        make_executor("processes", workers=workers)
    with pytest.raises(ValidationError, match=want):
        ProcessExecutor(workers)
    with pytest.raises(ValidationError, match=want):
        make_executor("dask", local_cluster=True, workers=workers)
    with pytest.raises(ValidationError, match=want):
        DaskExecutor(local_cluster=True, workers=workers)


def test_the_bound_itself_and_the_lower_errors_are_unchanged() -> None:
    assert ProcessExecutor(MAX_WORKERS).workers == MAX_WORKERS  # not started: no processes
    assert ProcessExecutor(1).workers == 1
    assert 1 <= ProcessExecutor().workers <= MAX_WORKERS
    for bad in (0, -3, True, 2.0, "4"):
        with pytest.raises(
            ValidationError, match=re.escape(f"workers must be an integer >= 1, got {bad!r}")
        ):
            ProcessExecutor(bad)  # type: ignore[arg-type]


def test_cli_workers_bound_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(encircle.cli, "COMMAND_MODULES", ("encircle.cli.experiments",))
    monkeypatch.chdir(tmp_path)
    assert encircle.cli.main(["sweep", "smoke", "--workers", "100000"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("encircle: error: ")
    assert "workers must be at most 256" in err[0] and "got 100000" in err[0]
    assert not (tmp_path / "runs").exists()


class _InlinePool:
    """A stand-in for ProcessPoolExecutor: records max_workers, runs each task at once."""

    created: ClassVar[list[int]] = []
    tasks: ClassVar[int] = 0

    def __init__(self, max_workers: int, **_: Any) -> None:
        _InlinePool.created.append(max_workers)

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future[Any]:
        if fn is executors.run_chunk:
            _InlinePool.tasks += 1
        f: Future[Any] = Future()
        f.set_result(fn(*args))
        return f

    def shutdown(self, wait: bool = True, cancel_futures: bool = False) -> None:
        pass


@pytest.mark.parametrize("batch", [True, False])
def test_pool_starts_no_more_processes_than_chunks(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    make_plan: Callable[..., Plan],
    rows_of: Callable[[Path], list[dict[str, str]]],
    batch: bool,
) -> None:
    monkeypatch.setattr(executors, "ProcessPoolExecutor", _InlinePool)
    _InlinePool.created = []
    _InlinePool.tasks = 0
    plan = make_plan(
        seeds=1, family=("ring",), strategy=("direct-charge",), evader=("widest-gap", "random")
    )
    ex = ProcessExecutor(workers=64)
    with ResultStore(tmp_path / "pool.sqlite") as store:
        summary = run_sweep(plan, store, ex, batch=batch)
    assert summary.ran == plan.size
    assert summary.workers == 64  # the requested workers are reported as before
    assert 1 <= _InlinePool.tasks < 64
    assert _InlinePool.created == [_InlinePool.tasks]  # one process per chunk, not 64
    assert ex.processes == 64  # the cap ends with the sweep
    with ResultStore(tmp_path / "serial.sqlite") as store:
        run_sweep(plan, store, SerialExecutor(), batch=batch)
    assert rows_of(tmp_path / "pool.sqlite") == rows_of(tmp_path / "serial.sqlite")


def test_expect_chunks_caps_processes_and_close_resets() -> None:
    ex = ProcessExecutor(workers=8)
    assert ex.processes == 8
    ex.expect_chunks(3)
    assert ex.processes == 3 and ex.workers == 8
    ex.expect_chunks(0)
    assert ex.processes == 1
    ex.expect_chunks(50)
    assert ex.processes == 8
    ex.close()
    assert ex.processes == 8
    SerialExecutor().expect_chunks(2)  # the default ignores it


def test_a_dask_executor_closes_without_having_started() -> None:
    pytest.importorskip("distributed")
    from encircle.experiments.executors import DaskExecutor

    ex = DaskExecutor(local_cluster=True, workers=1)
    ex.expect_chunks(3)
    ex.close()  # (nothing started: nothing to release, no error)
    ex.close()
    assert not ex.started


class _Counting(SerialExecutor):
    """A serial executor of ``workers`` known before it starts; counts the chunks it gets."""

    def __init__(self, workers: int) -> None:
        super().__init__()
        self.workers = workers
        self.chunk_counts: list[int] = []

    def imap_unordered(self, chunks: Any, **kwargs: Any) -> Any:
        chunks = list(chunks)
        self.chunk_counts.append(len(chunks))
        return super().imap_unordered(chunks, **kwargs)


class _Remote(_Counting):
    """A stand-in for a remote cluster: its workers are counted when it starts."""

    def __init__(self, on_start: int) -> None:
        super().__init__(2)  # (what a remote DaskExecutor has before it connects)
        self.on_start = on_start

    @property
    def workers_known_before_start(self) -> bool:
        return False

    def start(self) -> None:
        super().start()
        self.workers = self.on_start


@pytest.mark.parametrize("batch", [True, False])
def test_a_remote_cluster_is_cut_for_its_own_workers(
    tmp_path: Path,
    make_plan: Callable[..., Plan],
    rows_of: Callable[[Path], list[dict[str, str]]],
    batch: bool,
) -> None:
    """Chunks are cut once the remote cluster's workers are known, sweep after sweep."""
    plan = make_plan(
        seeds=64, family=("ring",), strategy=("direct-charge",), evader=("widest-gap", "random")
    )
    assert ProcessExecutor(workers=8).workers_known_before_start
    assert not DaskExecutor(scheduler="tcp://127.0.0.1:1").workers_known_before_start
    counts = {}
    for w in (2, 8):
        local = _Counting(w)
        with ResultStore(tmp_path / f"local{w}.sqlite") as store:
            run_sweep(plan, store, local, batch=batch)
        counts[w] = local.chunk_counts[0]
    assert counts[8] > counts[2]
    ex = _Remote(on_start=8)
    for k in range(2):  # the same executor again: the same cut
        with ResultStore(tmp_path / f"remote{k}.sqlite") as store:
            run_sweep(plan, store, ex, batch=batch)
    assert ex.chunk_counts == [counts[8], counts[8]]
    assert rows_of(tmp_path / "remote0.sqlite") == rows_of(tmp_path / "local2.sqlite")
