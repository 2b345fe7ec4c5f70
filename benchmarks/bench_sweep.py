"""Sweeps on the batched engine: serial, processes and Dask episodes/s side by side.

Run from the repository root::

    python -m benchmarks.bench_sweep                       # 3,600 + 480 episodes
    python -m benchmarks.bench_sweep --seeds 20 --full-seeds 2 --executors serial processes
    python -m benchmarks.bench_sweep --unbatched 10        # also the one-by-one path

Two measurements, each a real :func:`~encircle.experiments.run_sweep` into a fresh results
store (worker start-up and the store's writes included, as ``encircle sweep`` reports):

1. **Executors side by side** (issue 14, "parallel that pays"): ``paper-claim --only
   evader=straight,widest-gap,random`` with ``--seeds`` replicates (36 episodes per seed),
   on every executor in turn (each with batches, the default), printing episodes/s, how
   busy the workers were (sum of the episodes' wall times over workers x sweep time), the
   ratio to serial and whether the stored rows are identical (timing columns aside). The
   target is processes >= 1.7 x serial on 2 idle cores.
2. **paper-claim without lookahead** (the issue's ">= 1,000 episodes/s on 2 cores"):
   ``--full-seeds`` replicates (120 episodes per seed) on the process executor.

Besides the rates, each row counts what a parallel sweep pays on top of the play: the
chunks the sweep was cut into, the executor's start-up in a fresh interpreter (as
``encircle sweep`` starts it; every sweep here starts its own fork server too), the CPU
time per episode of the whole process tree and of the driver alone (psutil), its ratio to
serial, and the tail: how long before the end the least recently busy worker stopped.
On a shared machine the CPU time per episode is the figure to compare (the wall-clock
ratio says how many cores the other sessions left), and even it rises with the load
(caches and cores shared with other sessions): compare rows of one run.

``--unbatched K`` adds, for reference, the same executor comparison's plan with ``K`` seeds
played one by one (``--no-batch``) on the serial executor, and the batched serial rate on
the same episodes.

Nothing here asserts anything: it prints the figures, the machine and its load average
before and after each measurement (read every rate with the load beside it: on a shared
machine another session's work takes cores away from the sweep).
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks.suite import cpu_model

#: Process executor over serial, the issue's target on 2 idle cores.
TARGET_RATIO = 1.7

#: Episodes per second of paper-claim without lookahead on 2 cores, the issue's target.
TARGET_RATE = 1000.0

#: The evaders of the executor comparison (``--only evader=...``).
EVADERS = ("straight", "widest-gap", "random")


def _plan(seeds: int, evaders: tuple[str, ...] | None, name: str) -> Any:
    """paper-claim with ``seeds`` replicates and only ``evaders`` (default: all but lookahead)."""
    from encircle.experiments import Plan, load_plan

    claim = load_plan("paper-claim")
    data = claim.to_dict()
    data["name"] = name
    data["seeds"] = seeds
    keep = (
        evaders if evaders is not None else tuple(e for e in claim.axes.evader if e != "lookahead")
    )
    data["axes"]["evader"] = list(keep)
    data["evader_options"] = {}
    return Plan.from_dict(data, source=name)


def _load() -> str:
    if not hasattr(os, "getloadavg"):
        return "n/a"
    a, b, c = os.getloadavg()
    return f"{a:.2f} {b:.2f} {c:.2f}"


class _CPUMeter:
    """CPU seconds of this process and all its descendants (workers, fork server, Dask).

    A thread samples every process of the tree (psutil) every 0.2 s and keeps each one's
    last user + system time, and when it last grew; a process that exits between two
    samples loses at most its last 0.2 s. Without psutil the figure is this process's own
    CPU time only.
    """

    def __init__(self) -> None:
        import threading

        self._seen: dict[int, float] = {}
        self._active: dict[int, float] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._t0 = time.process_time()
        self._start = time.perf_counter()
        self._end = self._start

    def _sample(self) -> None:
        import importlib

        try:
            psutil: Any = importlib.import_module("psutil")
        except ImportError:  # pragma: no cover - optional
            return
        me = psutil.Process()
        now = time.perf_counter()
        for proc in [me, *me.children(recursive=True)]:
            try:
                t = proc.cpu_times()
            except psutil.Error:
                continue
            cpu = t.user + t.system
            if cpu > self._seen.get(proc.pid, 0.0) + 0.02:  # busier than a poll or a tick
                self._active[proc.pid] = now
            self._seen[proc.pid] = cpu

    def _run(self) -> None:
        while not self._stop.wait(0.2):
            self._sample()

    def __enter__(self) -> _CPUMeter:
        self._sample()
        self._base = dict(self._seen)
        self._active.clear()
        self._start = time.perf_counter()
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._sample()
        self._end = time.perf_counter()
        self._stop.set()
        self._thread.join()

    @property
    def seconds(self) -> float:
        """CPU seconds used by the tree while the meter ran."""
        if not self._seen:
            return time.process_time() - self._t0
        return sum(v - self._base.get(pid, 0.0) for pid, v in self._seen.items())

    @property
    def parent_seconds(self) -> float:
        """CPU seconds of this process (the sweep's driver) while the meter ran."""
        me = os.getpid()
        if me not in self._seen:
            return time.process_time() - self._t0
        return self._seen[me] - self._base.get(me, 0.0)

    def tail_idle(self, busiest: int) -> float:
        """Seconds between the end and the last activity of the least recently busy of the
        ``busiest`` processes that used the most CPU (the workers), 0 with one process."""
        used = {pid: v - self._base.get(pid, 0.0) for pid, v in self._seen.items()}
        used.pop(os.getpid(), None)
        top = sorted(used, key=used.__getitem__, reverse=True)[:busiest]
        if len(top) < 2:
            return 0.0
        return max(0.0, self._end - min(self._active.get(pid, self._start) for pid in top))


_START_SCRIPT = """
import sys, time
from encircle.experiments import make_executor
ex = make_executor(sys.argv[1], workers=int(sys.argv[2]))
t0 = time.perf_counter()
ex.start()
print(time.perf_counter() - t0)
ex.close()
"""


def _start_seconds(executor: str, workers: int) -> float:
    """Seconds to start the executor in a fresh interpreter (encircle imported); 0 for serial.

    In a fresh interpreter, as ``encircle sweep`` starts it: in this process a process
    executor's fork server, once started, would serve every later pool (and the sweeps
    measured here start theirs within their timed part).
    """
    import subprocess
    import sys

    if executor == "serial":
        return 0.0
    done = subprocess.run(
        [sys.executable, "-c", _START_SCRIPT, executor, str(workers)],
        capture_output=True,
        text=True,
        check=True,
    )
    return float(done.stdout.split()[-1])


def _cold_fork_server() -> None:
    """Stop this process's fork server, if one runs, so that the next pool starts its own.

    A sweep in a fresh ``encircle sweep`` process starts a fork server that imports
    encircle; without this, every sweep here after the first would reuse the first one's
    server and leave that start-up out (a private API of :mod:`multiprocessing`, used only
    here: if it is missing the sweeps share the server, as before).
    """
    import multiprocessing.forkserver as forkserver

    server: Any = getattr(forkserver, "_forkserver", None)
    stop = getattr(server, "_stop", None)
    if callable(stop):
        stop()


def _sweep(plan: Any, executor: str, workers: int, directory: Path, batch: bool) -> dict[str, Any]:
    from encircle.experiments import ResultStore, make_executor, run_sweep
    from encircle.experiments.executors import (
        DEFAULT_BATCH_SIZE,
        DEFAULT_CHUNK_SIZE,
        _chunks,
        batch_chunks,
    )

    ex = (
        make_executor("serial")
        if executor == "serial"
        else make_executor(executor, workers=workers)
    )
    specs = list(plan.episodes())
    chunks = (
        list(batch_chunks(specs, DEFAULT_BATCH_SIZE, ex.workers))
        if batch
        else list(_chunks(specs, DEFAULT_CHUNK_SIZE, ex.workers))
    )
    path = directory / f"{plan.name}-{executor}-{'batch' if batch else 'single'}.sqlite"
    start_up = _start_seconds(executor, workers)
    plan.check_episodes()  # once, outside the timed part (it is cached on the plan)
    _cold_fork_server()
    load0 = _load()
    t0 = time.perf_counter()
    with _CPUMeter() as cpu, ResultStore(path) as store:
        summary = run_sweep(plan, store, ex, batch=batch)
        busy = sum(r["wall_time_s"] for r in store.rows())
    seconds = time.perf_counter() - t0
    ran = max(summary.ran, 1)
    return {
        "executor": executor,
        "workers": summary.workers,
        "episodes": summary.ran,
        "chunks": len(chunks),
        "start_up": start_up,
        "seconds": seconds,
        "rate": summary.ran / seconds,
        "busy": busy / (summary.workers * seconds),
        "cpu_ms": 1e3 * cpu.seconds / ran,
        "parent_ms": 1e3 * cpu.parent_seconds / ran,
        "tail_idle": cpu.tail_idle(summary.workers),
        "load_before": load0,
        "load_after": _load(),
        "path": path,
    }


def _rows(path: Path) -> list[dict[str, str]]:
    from encircle.experiments import ResultStore
    from encircle.experiments.store import TIMING_COLUMNS

    with ResultStore(path, readonly=True) as store:
        return [{k: repr(v) for k, v in r.items() if k not in TIMING_COLUMNS} for r in store.rows()]


def _line(run: dict[str, Any], serial: float | None, serial_cpu: float | None = None) -> str:
    ratio = f"{run['rate'] / serial:.2f}" if serial else "-"
    cpu_ratio = f"{run['cpu_ms'] / serial_cpu:.2f}" if serial_cpu else "-"
    start = f"{run['start_up']:.2f}" if run["start_up"] else "-"
    tail = f"{run['tail_idle']:.1f}" if run["workers"] > 1 else "-"
    return (
        f"| {run['executor']} | {run['workers']} | {run['episodes']} | {run['chunks']} | "
        f"{start} | {run['seconds']:.1f} | {run['rate']:.1f} | {100 * run['busy']:.0f}% | "
        f"{run['cpu_ms']:.1f} | {run['parent_ms']:.1f} | {cpu_ratio} | {tail} | {ratio} | "
        f"{run['load_before']} | {run['load_after']} |"
    )


_HEADER = (
    "| executor | workers | episodes | chunks | start-up s | seconds | episodes/s "
    "| workers busy | CPU ms/episode | of which driver | CPU x serial | tail idle s "
    "| x serial | load before | load after |\n"
    "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
)


def main(argv: list[str] | None = None) -> int:
    """Run the measurements and print them; returns 0."""
    from encircle.experiments.executors import default_workers

    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_sweep")
    parser.add_argument(
        "--seeds", type=int, default=100, help="executor comparison: 36 episodes per seed"
    )
    parser.add_argument(
        "--full-seeds", type=int, default=4, help="paper-claim without lookahead: 120 per seed"
    )
    parser.add_argument("--workers", type=int, default=None, help="default: every core")
    parser.add_argument(
        "--executors", nargs="+", default=["serial", "processes", "dask"], metavar="NAME"
    )
    parser.add_argument(
        "--unbatched", type=int, default=0, metavar="K", help="also one by one, K seeds (serial)"
    )
    args = parser.parse_args(argv)
    workers = args.workers or default_workers()
    cpu = cpu_model()
    print(f"machine: {default_workers()} cores, {cpu}; Python {platform.python_version()}")
    from encircle import kernels

    print(f"kernels: {kernels.describe()}; load average at start: {_load()}")

    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        directory = Path(tmp)
        plan = _plan(args.seeds, EVADERS, "bench-sweep")
        print(
            f"\n1. paper-claim --only evader={','.join(EVADERS)}, {args.seeds} seeds: "
            f"{plan.size} episodes, batched, {workers} workers"
        )
        runs = [_sweep(plan, name, workers, directory, True) for name in args.executors]
        serial = next((r["rate"] for r in runs if r["executor"] == "serial"), None)
        serial_cpu = next((r["cpu_ms"] for r in runs if r["executor"] == "serial"), None)
        print(_HEADER)
        for run in runs:
            print(_line(run, serial, serial_cpu))
        rows = [_rows(r.pop("path")) for r in runs]
        print(f"rows identical across executors (timing aside): {all(x == rows[0] for x in rows)}")
        proc = next((r for r in runs if r["executor"] == "processes"), None)
        if proc is not None and serial:
            got = proc["rate"] / serial
            verdict = "met" if got >= TARGET_RATIO else "missed"
            print(f"target processes >= {TARGET_RATIO} x serial: {got:.2f} x ({verdict})")

        if args.full_seeds > 0:
            full = _plan(args.full_seeds, None, "bench-sweep-full")
            print(
                f"\n2. paper-claim without lookahead, {args.full_seeds} seeds: {full.size} "
                f"episodes, processes, {workers} workers"
            )
            run = _sweep(full, "processes", workers, directory, True)
            run.pop("path")
            print(_HEADER)
            print(_line(run, None))
            verdict = "met" if run["rate"] >= TARGET_RATE else "missed"
            print(f"target >= {TARGET_RATE:.0f} episodes/s: {run['rate']:.1f} ({verdict})")

        if args.unbatched > 0:
            small = _plan(args.unbatched, EVADERS, "bench-sweep-small")
            print(
                f"\n3. the executor comparison's plan, {args.unbatched} seeds ({small.size} "
                "episodes), serial: one by one (--no-batch) and batched"
            )
            single = _sweep(small, "serial", 1, directory, False)
            batched = _sweep(small, "serial", 1, directory, True)
            same = _rows(single.pop("path")) == _rows(batched.pop("path"))
            single["executor"], batched["executor"] = "serial --no-batch", "serial (batched)"
            print(_HEADER)
            print(_line(single, single["rate"], single["cpu_ms"]))
            print(_line(batched, single["rate"], single["cpu_ms"]))
            print(f"rows identical (timing aside): {same}")
    print(f"\nload average at end: {_load()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
