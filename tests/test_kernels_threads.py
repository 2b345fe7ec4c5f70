"""Kernels loaded by several threads at once (a Dask worker with several threads).

The first load imports the kernel module; a thread that asked meanwhile must wait for the
import, not be handed the partly initialised module (whose functions are not defined yet).
Run in a fresh interpreter, where no kernel module is loaded.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from encircle import kernels

pytestmark = pytest.mark.skipif(not kernels.available(), reason="Numba is not installed")

_CODE = """
import threading, time
from encircle import kernels
barrier = threading.Barrier(8)
errors = []
def go(i):
    barrier.wait()
    time.sleep(i * 0.004)
    try:
        kernels.load("metrics").hull_pass
        kernels.load("step").advance
    except Exception as exc:
        errors.append(f"{type(exc).__name__}: {exc}")
threads = [threading.Thread(target=go, args=(i,)) for i in range(8)]
for t in threads: t.start()
for t in threads: t.join()
print(len(errors)); print(errors[:1])
"""


def test_threads_loading_a_kernel_at_once_all_get_it() -> None:
    for _ in range(2):
        run = subprocess.run(
            [sys.executable, "-c", _CODE], capture_output=True, text=True, check=False, timeout=120
        )
        assert run.returncode == 0, run.stderr
        assert run.stdout.splitlines()[0] == "0", run.stdout
