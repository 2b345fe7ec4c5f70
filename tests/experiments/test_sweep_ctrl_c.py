"""Ctrl-C on a sweep with worker processes stops it now, not when the running chunks end.

The workers ignore ``SIGINT`` (the sweep's process handles it), so a pool that waited for
its running chunks kept an interrupted ``paper-claim`` sweep alive for 50 to 90 s, and then
dropped those chunks' results anyway. The signal here goes to the whole process group, as
a terminal's Ctrl-C does, a few seconds into the first chunks (each is minutes of work).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="process groups and SIGINT")


def _group(pgid: int) -> list[str]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if os.getpgid(int(entry.name)) == pgid:
                    found.append((entry / "cmdline").read_bytes().replace(b"\0", b" ").decode())
            except (OSError, ProcessLookupError):
                continue
    return found


@pytest.mark.parametrize("delay", [0.0, 0.3, 0.6, 3.0])
def test_ctrl_c_ends_a_process_sweep_at_once(tmp_path: Path, delay: float) -> None:
    # 0 to 0.6 s after the header the fork server and the workers are still starting
    # (a Ctrl-C then printed their tracebacks, or exit 2); at 3 s they play chunks
    out = tmp_path / "pc.sqlite"
    cmd = [sys.executable, "-m", "encircle", "sweep", "paper-claim", "--workers", "2"]
    proc = subprocess.Popen(
        [*cmd, "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own group, which the signal then reaches whole
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    assert proc.stdout is not None
    header = proc.stdout.readline()  # printed just before the workers start
    assert header.startswith("sweep 'paper-claim': 52800 episodes"), header
    time.sleep(delay)
    assert proc.poll() is None  # still starting, or playing its first chunks
    os.killpg(proc.pid, signal.SIGINT)
    t0 = time.monotonic()
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:  # pragma: no cover - the defect this test is about
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail("the interrupted sweep did not stop within 60 s")
    waited = time.monotonic() - t0
    assert proc.returncode == 130
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "interrupted:" in lines[0] and "--resume" in lines[0], err
    # no worker left behind (each would be a process of the group; the fork server ends
    # when it sees the sweep's process gone, within moments)
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        pytest.fail(f"processes of the sweep's group outlived it: {_group(proc.pid)}")
    # a chunk of paper-claim's egp-tmpc group takes minutes: the sweep did not wait for it
    assert waited < 30.0, waited
