"""Crash safety: a sweep killed with SIGKILL resumes with no lost and no duplicated episode."""

from __future__ import annotations

import contextlib
import os
import signal
import sqlite3
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from encircle.cli.experiments import main
from encircle.experiments import Plan, ResultStore, run_sweep

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="needs POSIX signals")


def _count(path: Path) -> int:
    if not path.exists():
        return 0
    db = sqlite3.connect(path, timeout=30)
    try:
        (n,) = db.execute("SELECT COUNT(*) FROM episodes").fetchone()
    except sqlite3.OperationalError:  # table not created yet
        n = 0
    finally:
        db.close()
    return int(n)


def _sweep_cmd(plan_path: Path, out: Path, *extra: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "encircle.experiments",
        "sweep",
        str(plan_path),
        "--out",
        str(out),
        "--chunk-size",
        "2",
        "--quiet",
        *extra,
    ]


def _live_in_group(pgid: int) -> list[str]:
    """Processes of a process group that are not zombies, from ``ps``."""
    out = subprocess.run(
        ["ps", "-eo", "pid=,pgid=,stat="], capture_output=True, text=True, check=True
    ).stdout
    return [
        line
        for line in out.splitlines()
        if len(line.split()) >= 3
        and line.split()[1] == str(pgid)
        and not line.split()[2].startswith("Z")
    ]


def _kill_when_some_rows(proc: subprocess.Popen[bytes], out: Path, total: int) -> int:
    """Wait until the sweep has committed some rows but not all, then SIGKILL it.

    Only the sweep's own process is killed, as ``kill -9 PID`` would; its worker processes
    (if any) must notice and exit by themselves.
    """
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            pytest.fail(f"the sweep finished (status {proc.returncode}) before it was killed")
        if _count(out) >= 4:
            break
        time.sleep(0.01)
    else:
        pytest.fail("the sweep stored no rows in 120 s")
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    try:
        deadline = time.monotonic() + 20
        while _live_in_group(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _live_in_group(proc.pid) == [], "worker processes outlived the sweep"
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # only this test's own group, if any is left
    stored = _count(out)
    assert 0 < stored < total, f"kill came too late: {stored} of {total} stored"
    return stored


@pytest.mark.slow
@pytest.mark.parametrize("executor", ["serial", "processes"])
def test_sigkill_then_resume_loses_and_duplicates_nothing(
    tmp_path: Path,
    executor: str,
    make_plan: Callable[..., Plan],
    rows_of: Callable[[Path], list[dict[str, str]]],
    capsys: pytest.CaptureFixture[str],
) -> None:
    plan = make_plan(seeds=4)
    plan_path = tmp_path / "plan.toml"
    plan_path.write_text(plan.to_toml(), encoding="utf-8")
    out = tmp_path / "killed.sqlite"
    extra = ["--executor", executor] + (["--workers", "2"] if executor == "processes" else [])

    proc = subprocess.Popen(
        _sweep_cmd(plan_path, out, *extra),
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    stored = _kill_when_some_rows(proc, out, plan.size)

    # without --resume the store is refused, with a one-line error
    assert main(_sweep_cmd(plan_path, out, *extra)[3:]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("encircle: error: ") and len(err.splitlines()) == 1
    assert "--resume" in err and f"holds {stored} episodes" in err

    resumed = subprocess.run(
        [*_sweep_cmd(plan_path, out, *extra), "--resume"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert resumed.returncode == 0, resumed.stderr
    assert f"({stored} from before)" in resumed.stdout
    assert f"ran {plan.size - stored} in" in resumed.stdout
    assert "episodes/s" in resumed.stdout

    db = sqlite3.connect(out)
    ids = [r[0] for r in db.execute("SELECT id FROM episodes")]
    db.close()
    assert len(ids) == len(set(ids)) == plan.size  # none duplicated, none lost
    assert set(ids) == {s.id for s in plan.episodes()}

    fresh = tmp_path / "uninterrupted.sqlite"
    with ResultStore(fresh) as store:
        run_sweep(plan, store)
    assert rows_of(out) == rows_of(fresh)
