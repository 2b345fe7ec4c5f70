"""A Dask cluster that fails: one line and a non-zero exit, never a hang or a traceback."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

import encircle.cli
from encircle.experiments import (
    DaskExecutor,
    ExecutorError,
    Plan,
    ResultStore,
    make_executor,
    run_sweep,
)


@pytest.fixture
def cli(monkeypatch: pytest.MonkeyPatch) -> Callable[[list[str]], int]:
    monkeypatch.setattr(encircle.cli, "COMMAND_MODULES", ("encircle.cli.experiments",))
    return encircle.cli.main


@pytest.fixture
def workerless() -> Iterator[str]:
    """A real scheduler on 127.0.0.1 (in this process) that no worker ever joins."""
    from distributed import LocalCluster

    cluster = LocalCluster(
        n_workers=0, processes=False, protocol="tcp", host="127.0.0.1", dashboard_address=None
    )
    try:
        yield str(cluster.scheduler_address)
    finally:
        cluster.close()


def _within(seconds: float, call: Callable[[], Any]) -> Any:
    """``call()`` in a thread; fail (instead of hanging the test run) if it takes longer."""
    box: dict[str, Any] = {}

    def run() -> None:
        try:
            box["value"] = call()
        except BaseException as exc:  # handed to the test thread
            box["error"] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f"still waiting after {seconds} s: the sweep hangs"
    if "error" in box:
        raise box["error"]
    return box.get("value")


def test_a_scheduler_without_workers_is_an_error_after_the_timeout(
    tmp_path: Path, workerless: str, make_plan: Callable[..., Plan]
) -> None:
    executor = DaskExecutor(workerless, timeout=0.5)
    path = tmp_path / "r.sqlite"

    def sweep() -> object:
        with ResultStore(path) as store:  # SQLite connections stay in their thread
            return run_sweep(make_plan(seeds=1), store, executor)

    t0 = time.monotonic()
    with pytest.raises(ExecutorError, match="no Dask worker") as info:
        _within(20, sweep)
    assert time.monotonic() - t0 < 10
    message = str(info.value)
    assert len(message.splitlines()) == 1
    assert workerless in message and "0.5 s" in message and "--timeout" in message
    with ResultStore(path, readonly=True) as store:
        assert store.count() == 0


def test_cli_timeout_option(
    tmp_path: Path,
    workerless: str,
    cli: Callable[[list[str]], int],
    capsys: pytest.CaptureFixture[str],
) -> None:
    out = tmp_path / "r.sqlite"
    args = ["sweep", "smoke", "--out", str(out), "--scheduler", workerless, "--timeout", "0.5"]
    assert _within(20, lambda: cli([*args, "--quiet"])) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert err.startswith("encircle: error: ") and "no Dask worker" in err
    for bad, message in (("0", "--timeout must be > 0"), ("soon", "invalid float value")):
        assert cli(["sweep", "smoke", "--scheduler", workerless, "--timeout", bad]) == 2
        assert message in capsys.readouterr().err


def test_timeout_must_be_positive() -> None:
    with pytest.raises(ValueError, match="timeout must be a number > 0, got -1"):
        DaskExecutor("tcp://127.0.0.1:8786", timeout=-1)
    with pytest.raises(ValueError, match="timeout must be a number > 0, got nan"):
        make_executor("dask", scheduler="tcp://127.0.0.1:8786", timeout=float("nan"))
    with pytest.raises(ValueError, match="timeout applies to executor 'dask' only"):
        make_executor("processes", timeout=5.0)
    assert make_executor("dask", local_cluster=True, timeout=5).timeout == 5.0  # type: ignore[attr-defined]


# -- a scheduler killed in the middle of a sweep (real processes) -----------------------


def _count(path: Path) -> int:
    try:
        db = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=5)
        try:
            return int(db.execute("SELECT COUNT(*) FROM episodes").fetchone()[0])
        finally:
            db.close()
    except sqlite3.Error:
        return 0


def _start_scheduler(tmp_path: Path) -> tuple[subprocess.Popen[bytes], str]:
    info = tmp_path / "scheduler.json"
    proc = subprocess.Popen(
        [
            *(sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1"),
            *("--port", "0", "--no-dashboard", "--scheduler-file", str(info)),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if info.exists():
            try:
                return proc, str(json.loads(info.read_text())["address"])
            except (ValueError, KeyError):  # being written
                pass
        time.sleep(0.05)
    proc.kill()
    pytest.fail("the Dask scheduler did not start in 60 s")


@pytest.mark.slow
@pytest.mark.skipif(sys.platform == "win32", reason="needs POSIX signals")
def test_killing_the_scheduler_ends_the_sweep_with_one_line(
    tmp_path: Path, make_plan: Callable[..., Plan]
) -> None:
    plan = make_plan(seeds=6)
    plan_path = tmp_path / "plan.toml"
    plan_path.write_text(plan.to_toml(), encoding="utf-8")
    out = tmp_path / "r.sqlite"
    scheduler, address = _start_scheduler(tmp_path)
    procs: list[subprocess.Popen[Any]] = [scheduler]
    try:
        procs.append(
            subprocess.Popen(
                [
                    *(sys.executable, "-m", "distributed.cli.dask_worker", address),
                    *("--nthreads", "1", "--nworkers", "1", "--no-dashboard"),
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        sweep = subprocess.Popen(
            [
                *(sys.executable, "-m", "encircle.experiments", "sweep", str(plan_path)),
                *("--out", str(out), "--scheduler", address, "--chunk-size", "1", "--quiet"),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        procs.append(sweep)
        deadline = time.monotonic() + 120
        while _count(out) < 2 and sweep.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert sweep.poll() is None and 0 < _count(out) < plan.size, "kill came too late"
        os.kill(scheduler.pid, signal.SIGKILL)
        killed = time.monotonic()
        _, err = sweep.communicate(timeout=120)
        assert time.monotonic() - killed < 60
        assert sweep.returncode == 2
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in err, err
        assert lines[0].startswith("encircle: error: ") and "Dask scheduler" in lines[0]
        assert address in lines[0]
        stored = _count(out)
        assert 0 < stored < plan.size  # what was stored stays: --resume continues it
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait(timeout=60)
