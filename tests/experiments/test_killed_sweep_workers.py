"""A sweep killed by SIGKILL leaves no worker behind, even while it is a zombie.

Found by a review: a caller that reads the sweep's output to its end (``communicate()``)
reaps it only when the workers, which hold the pipes, have exited; the workers waited for
the sweep's process to disappear, and a zombie had not: both waited for ever.
"""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from encircle.experiments.executors import _pid_alive

PLAN = """\
name = "killed"
seeds = 40
seed = 7
[axes]
family = ["uniform", "ring"]
n_pursuers = [5]
speed_ratio = [1.1]
strategy = ["direct-charge", "voronoi"]
evader = ["widest-gap", "random", "straight"]
[scenario]
max_steps = 300
"""


def test_a_zombie_is_not_alive() -> None:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    deadline = time.monotonic() + 30
    while _pid_alive(child.pid) and time.monotonic() < deadline:
        time.sleep(0.05)  # exited but not reaped: a zombie, which counts as gone
    assert not _pid_alive(child.pid)
    assert os.waitpid(child.pid, os.WNOHANG)[0] == child.pid  # it was a zombie until now
    assert _pid_alive(os.getpid())


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux's /proc")
def test_communicate_returns_after_the_sweep_is_killed(tmp_path: Path) -> None:
    plan = tmp_path / "killed.toml"
    plan.write_text(PLAN)
    store = tmp_path / "killed.sqlite"
    cmd = [sys.executable, "-m", "encircle", "sweep", str(plan), "--out", str(store)]
    proc = subprocess.Popen(
        [*cmd, "--executor", "processes", "--workers", "2", "--chunk-size", "16"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 120
    rows = 0
    while proc.poll() is None and time.monotonic() < deadline and rows == 0:
        time.sleep(0.2)
        try:
            with sqlite3.connect(f"file:{store}?mode=ro", uri=True) as db:
                rows = db.execute("SELECT COUNT(*) FROM episodes").fetchone()[0]
        except sqlite3.Error:
            rows = 0
    assert rows > 0 and proc.poll() is None, "the sweep ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    try:
        proc.communicate(timeout=60)  # the workers exit; their copies of the pipes close
    except subprocess.TimeoutExpired:  # pragma: no cover - the failure this test is for
        proc.kill()
        proc.communicate()
        pytest.fail("the killed sweep's workers kept its output pipes open")
    assert proc.returncode == -signal.SIGKILL
