"""Episodes per second of a sweep on the serial, process and Dask executors, side by side.

Run from the repository root::

    python -m benchmarks.bench_executors                  # 360 episodes, 3 rounds
    python -m benchmarks.bench_executors --seeds 1 --repeats 1 --executors serial processes
    python -m benchmarks.bench_executors --json executors.json

The plan is ``paper-claim`` without the ``lookahead`` evader (the paper's three methods x
ten evaders x the four scenario families, N = 5, paper settings), ``--seeds`` replicates:
120 episodes per seed. Each round runs the whole plan once on every executor, in turn,
into a fresh results store, so that a change of machine load affects all of them alike;
the figures are the median over the rounds, and each executor's ratio to serial is the
median over the rounds of its rate over the serial rate of the same round (the speed of a
shared machine drifts by tens of percent within minutes). The time of a sweep is the wall time of
:func:`~encircle.experiments.run_sweep`, worker start-up and the store's writes included
(what ``encircle sweep`` reports). Also printed: the time to start the executor alone,
and how busy its workers were (sum of the episodes' own wall times over workers x sweep
time). The stored rows are compared between executors: apart from the three timing
columns they must be identical.

Nothing here asserts anything: it prints figures, the machine (cores, CPU) and the load
average before and after, and says whether the process executor reached the target of
1.7 times the serial rate.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks.suite import cpu_model

TARGET = 1.7  #: process executor / serial, the performance issue's target on 2 cores


def _plan(seeds: int) -> Any:
    from encircle.experiments import Plan, load_plan

    claim = load_plan("paper-claim")
    data = claim.to_dict()
    data["name"] = "bench-executors"
    data["seeds"] = seeds
    data["axes"]["evader"] = [e for e in claim.axes.evader if e != "lookahead"]
    data["evader_options"] = {}
    return Plan.from_dict(data, source="bench-executors")


def _executor(name: str, workers: int) -> Any:
    from encircle.experiments import make_executor

    if name == "serial":
        return make_executor("serial")
    return make_executor(name, workers=workers)


def _start_time(name: str, workers: int) -> float:
    """Seconds to start the executor alone (no episode), in a fresh interpreter.

    As ``encircle sweep`` starts it: in this process, a process executor's fork server,
    once started, would serve every later pool and hide its start-up from the rounds.
    """
    from benchmarks.bench_sweep import _start_seconds

    return _start_seconds(name, workers)


def _rows(path: Path) -> list[dict[str, str]]:
    from encircle.experiments import ResultStore
    from encircle.experiments.store import TIMING_COLUMNS

    with ResultStore(path, readonly=True) as store:
        rows = store.rows()
    return [{k: repr(v) for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


def _sweep(
    plan: Any, name: str, workers: int, directory: Path, chunk: int | None
) -> dict[str, Any]:
    from benchmarks.bench_sweep import _cold_fork_server, _CPUMeter
    from benchmarks.suite import clear_memos
    from encircle.experiments import ResultStore, run_sweep

    path = directory / f"{name}-{time.monotonic_ns()}.sqlite"
    plan.check_episodes()  # once, outside the timed part (it is cached on the plan)
    _cold_fork_server()  # each sweep starts its workers as a fresh `encircle sweep` does
    # and the serial sweep, which runs in this process, without the memos of the earlier
    # rounds (each round plays the same starts), as the pools' fresh workers are
    clear_memos()
    executor = _executor(name, workers)
    with ResultStore(path) as store:
        t0 = time.perf_counter()
        with _CPUMeter() as cpu:
            summary = run_sweep(plan, store, executor, chunk_size=chunk)
        seconds = time.perf_counter() - t0
        busy = sum(float(r["wall_time_s"]) for r in store.rows())
    return {
        "executor": name,
        "workers": summary.workers,
        "episodes": summary.ran,
        "seconds": seconds,
        "rate": summary.ran / seconds,
        "busy": busy / (summary.workers * seconds),
        "cpu_ms": 1e3 * cpu.seconds / max(summary.ran, 1),
        "path": path,
    }


def main(argv: list[str] | None = None) -> int:
    """Run the comparison and print it; returns 0."""
    from encircle.experiments.executors import default_workers

    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_executors")
    parser.add_argument("--seeds", type=int, default=3, help="replicates (120 episodes each)")
    parser.add_argument("--repeats", type=int, default=3, help="rounds over the executors")
    parser.add_argument("--workers", type=int, default=None, help="default: every core")
    parser.add_argument(
        "--executors", nargs="+", default=["serial", "processes", "dask"], metavar="NAME"
    )
    parser.add_argument(
        "--chunk-size", type=int, default=None, help="default: the sweep's (256 with batches)"
    )
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args(argv)
    workers = args.workers or default_workers()
    plan = _plan(args.seeds)

    cpu = cpu_model()
    load0 = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"machine: {default_workers()} cores, {cpu}; Python {platform.python_version()}")
    print(f"load average at start: {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}")
    print(
        f"plan: {plan.size} episodes (paper-claim without lookahead, {args.seeds} seeds), "
        f"chunks of at most {args.chunk_size or 'the default'}, {workers} workers"
    )

    starts = {n: _start_time(n, workers) for n in args.executors if n != "serial"}
    runs: dict[str, list[dict[str, Any]]] = {n: [] for n in args.executors}
    with tempfile.TemporaryDirectory(prefix="bench-executors-") as tmp:
        directory = Path(tmp)
        reference: list[dict[str, str]] | None = None
        identical = True
        for round_ in range(args.repeats):
            for name in args.executors:
                run = _sweep(plan, name, workers, directory, args.chunk_size)
                rows = _rows(run.pop("path"))
                if reference is None:
                    reference = rows
                identical &= rows == reference
                runs[name].append(run)
                print(
                    f"  round {round_ + 1} {name:>9}: {run['episodes']} episodes in "
                    f"{run['seconds']:6.2f} s = {run['rate']:6.1f} episodes/s, "
                    f"workers busy {100 * run['busy']:.0f}%, "
                    f"{run['cpu_ms']:.1f} ms of CPU per episode",
                    flush=True,
                )
    load1 = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3

    print()
    print(
        "| executor | workers | start-up s | episodes/s (median) | best | workers busy "
        "| CPU ms/episode (median) | x serial (median of rounds) |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    median = {n: statistics.median(r["rate"] for r in runs[n]) for n in args.executors}
    # the speed of a shared machine drifts: compare each run with the serial run of its round
    ratios: dict[str, float] = {}
    if "serial" in runs:
        for name in args.executors:
            per_round = [
                r["rate"] / s["rate"] for r, s in zip(runs[name], runs["serial"], strict=True)
            ]
            ratios[name] = statistics.median(per_round)
    for name in args.executors:
        rates = [r["rate"] for r in runs[name]]
        busy = statistics.median(r["busy"] for r in runs[name])
        cpu_ms = statistics.median(r["cpu_ms"] for r in runs[name])
        ratio = f"{ratios[name]:.2f}" if name in ratios else "-"
        start = f"{starts[name]:.2f}" if name in starts else "-"
        print(
            f"| {name} | {runs[name][0]['workers']} | {start} | {median[name]:.1f} | "
            f"{max(rates):.1f} | {100 * busy:.0f}% | {cpu_ms:.1f} | {ratio} |"
        )
    print()
    print(f"rows identical across executors (timing columns aside): {identical}")
    print(f"load average at end: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    if "processes" in ratios:
        got = ratios["processes"]
        verdict = "met" if got >= TARGET else f"missed: {got / TARGET:.0%} of the target"
        print(f"target: processes >= {TARGET}x serial on 2 idle cores: {got:.2f}x ({verdict})")
    if args.json is not None:
        args.json.write_text(
            json.dumps(
                {
                    "plan_episodes": plan.size,
                    "workers": workers,
                    "cores": default_workers(),
                    "cpu": cpu,
                    "load_start": load0,
                    "load_end": load1,
                    "start_up_s": starts,
                    "runs": runs,
                    "median_rate": median,
                    "ratio_to_serial": ratios,
                    "identical_rows": identical,
                },
                indent=2,
            ),
            encoding="utf-8",
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
